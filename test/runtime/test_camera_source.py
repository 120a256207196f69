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

"""The node's camera intrinsics: CameraInfo or a parameter, the wait, the size check."""

import numpy as np
import pytest
from xirvio_ros.core.camera import kitti_camera, pinhole
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.messages import build as m
from xirvio_ros.messages.convert import camera_info_intrinsics
from xirvio_ros.runtime.camera_source import camera_k_parameter, CameraSource, HOLD_MAX
from xirvio_ros.runtime.status import camera_notes


def _info(k=None, width=1241, height=376, d=None, model='plumb_bob'):
    proj = np.hstack([kitti_camera().k, np.zeros((3, 1))])
    msg = m.camera_info(m.rosbags_types(), 5, 'cam', (height, width), proj)
    if k is not None:
        msg.k = np.asarray(k, dtype=np.float64)
    if d is not None:
        msg.d = np.asarray(d, dtype=np.float64)
    msg.distortion_model = model
    return msg


def test_camera_info_gives_k_d_and_size():
    cam = camera_info_intrinsics(_info(d=[0.1, -0.02, 0.0, 0.0, 0.0]))
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (718.856, 718.856, 607.1928, 185.2157)
    assert (cam.width, cam.height) == (1241, 376) and cam.distortion == (0.1, -0.02, 0, 0, 0)
    assert camera_info_intrinsics(_info()).distortion == ()  # zero D: a pinhole


@pytest.mark.parametrize(
    ('msg', 'match'),
    [
        (_info(k=np.zeros(9)), 'not a pinhole matrix.*uncalibrated'),
        (_info(k=[700, 5, 600, 0, 700, 180, 0, 0, 1]), 'not a pinhole matrix'),
        (_info(k=[700, 0, 600, 0, 700, 180, 0, 0, 2]), 'not a pinhole matrix'),
        (_info(k=[np.nan, 0, 600, 0, 700, 180, 0, 0, 1]), 'finite'),
        (_info(d=[0.1, 0, 0, 0], model='fov'), "'fov' is not supported"),  # equidistant is
        (_info(width=0), 'image size'),
    ],
)
def test_a_bad_camera_info_is_one_line_naming_the_topic(msg, match):
    with pytest.raises(XirvioError, match=match) as err:
        camera_info_intrinsics(msg, '/cam/camera_info')
    assert str(err.value).startswith('/cam/camera_info: ')


def test_images_wait_for_the_first_camera_info_and_lose_nothing():
    src = CameraSource(True, topic='/cam/camera_info', warn_after_s=5.0)
    assert src.uses_topic and src.for_image(376, 1241, 0.0, 'a') == (False, None)
    assert src.for_image(376, 1241, 3.0, 'b') == (False, None)
    assert src.wait_warning(4.0) is None
    warning = src.wait_warning(6.0)
    assert warning is not None and '2 images held back' in warning and 'camera_k' in warning
    assert src.wait_warning(7.0) is None  # once
    values: dict[str, str] = {}
    assert any('waiting for sensor_msgs/CameraInfo' in n for n in camera_notes(src, 6.0, values))
    assert values['images held back for camera_info'] == '2'
    cam = kitti_camera()
    assert src.on_info(cam) == cam and src.release_held() == ['a', 'b']
    assert src.on_info(cam) is None  # the same camera again: nothing to rebuild
    assert src.for_image(376, 1241, 8.0) == (True, None) and src.waited_s(8.0) == 0.0
    assert not camera_notes(src, 8.0, {})


def test_at_most_hold_max_images_are_kept():
    src = CameraSource(True)
    for i in range(HOLD_MAX + 5):
        src.for_image(10, 10, 0.0, i)
    src.on_info(pinhole((10.0, 10.0, 4.5, 4.5), (10, 10)))
    assert src.release_held() == list(range(5, HOLD_MAX + 5)) and src.held_back == HOLD_MAX + 5


def test_an_image_of_another_size_is_refused_with_the_reason():
    src = CameraSource(True, topic='/cam/camera_info')
    src.on_info(kitti_camera())
    assert src.for_image(188, 620, 0.0) == (False, None) and src.refused == 1
    assert '620x188 but /cam/camera_info says 1241x376' in src.error
    assert any('620x188' in n for n in camera_notes(src, 0.0, {}))
    changed = pinhole((359.4, 359.4, 303.4, 92.4), (188, 620))
    assert src.on_info(changed) == changed and src.error == ''  # a new CameraInfo: rebuilt
    assert src.for_image(188, 620, 1.0) == (True, None)


def test_camera_k_takes_the_size_from_the_images():
    src = CameraSource(True, fixed_k=(300.0, 300.0, 160.0, 120.0))
    assert not src.uses_topic and src.described == 'camera_k parameter'
    ok, cam = src.for_image(240, 320, 0.0)
    assert ok and cam == pinhole((300.0, 300.0, 160.0, 120.0), (240, 320))
    assert src.for_image(240, 320, 0.0) == (True, None)


def test_a_model_without_canonical_camera_needs_nothing():
    src = CameraSource(False)
    assert not src.uses_topic and src.for_image(5, 5, 0.0) == (True, None)
    assert 'not needed' in src.described


@pytest.mark.parametrize(
    ('value', 'want'),
    [([0.0], None), ([300, 300.0, 160, 120], (300.0, 300.0, 160.0, 120.0))],
)
def test_camera_k_parameter(value, want):
    assert camera_k_parameter(value) == want


@pytest.mark.parametrize('value', [[300.0, 300.0, 160.0], [0.0, 300.0, 1.0, 1.0], [np.inf] * 4])
def test_a_bad_camera_k_parameter_is_refused(value):
    with pytest.raises(XirvioError, match=r'camera_k .* expected \[fx, fy, cx, cy\]'):
        camera_k_parameter(value)


def test_camera_source_refuses_a_bad_fixed_k():
    with pytest.raises(XirvioError, match='camera_k'):
        CameraSource(True, fixed_k=(-1.0, 300.0, 1.0, 1.0))
