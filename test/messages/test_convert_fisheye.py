# Copyright 2026 xirvio_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""An ``equidistant`` CameraInfo is a fisheye: its four coefficients, checked where they enter."""

import numpy as np
import pytest
from xirvio_ros.messages import build as m
from xirvio_ros.messages.convert import BadMessageError, camera_info_intrinsics


TYPES = m.rosbags_types()
K = (-0.0078, 0.045, -0.042, 0.0078)
P = [[150.0, 0.0, 159.5, 0.0], [0.0, 150.0, 119.5, 0.0], [0.0, 0.0, 1.0, 0.0]]


def _info(d=K):
    msg = m.camera_info(TYPES, 1, 'cam', (240, 320), P, K)
    msg.d = np.asarray(d, dtype=np.float64)
    return msg


def test_an_equidistant_camera_info_is_a_fisheye():
    cam = camera_info_intrinsics(_info())
    assert cam.fisheye and cam.distortion == K and (cam.fx, cam.width) == (150.0, 320)
    zero = camera_info_intrinsics(_info((0.0,) * 4))  # r = f theta: still a fisheye
    assert zero.fisheye and zero.distortion == (0.0,) * 4
    assert camera_info_intrinsics(_info((*K, 0.0))).distortion == K  # the RealSense driver's D


@pytest.mark.parametrize(
    ('d', 'match'),
    [
        ((0.1, 0.0, 0.0), 'needs D = \\[k1, k2, k3, k4\\].*got 3 numbers'),
        ((*K, 0.1), 'got 5 numbers'),
        ((), 'got 0 numbers'),
        ((0.0, float('nan'), 0.0, 0.0), 'distortion D must be finite'),
    ],
)
def test_bad_fisheye_coefficients_are_refused_naming_the_topic(d, match):
    with pytest.raises(BadMessageError, match=f'^/cam/camera_info: .*{match}') as caught:
        camera_info_intrinsics(_info(d), '/cam/camera_info')
    assert '\n' not in str(caught.value)
