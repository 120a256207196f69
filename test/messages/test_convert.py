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

"""Image and IMU messages to numpy, for every supported encoding and layout."""

from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import make_pose, matrix_from_quat_xyzw
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import (
    image_to_numpy,
    imu_to_numpy,
    matrix_from_pose,
    matrix_from_transform,
    stamp_ns,
)


RGB = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
GRAY = cv2.cvtColor(RGB, cv2.COLOR_RGB2GRAY)


def _msg(encoding, pixels, pad=0, bigendian=0):
    """Return a Jazzy Image with ``pixels`` as raw rows, each padded by ``pad`` bytes."""
    h = pixels.shape[0]
    rows = pixels.reshape(h, -1).view(np.uint8)
    data = np.concatenate([rows, np.full((h, pad), 0xEE, np.uint8)], axis=1)
    msg = m.image(m.rosbags_types(), 1_000_000_123, 'cam', np.zeros((h, 1), np.uint8))
    msg.encoding, msg.width, msg.step = encoding, pixels.shape[1], data.shape[1]
    msg.is_bigendian, msg.data = bigendian, data.reshape(-1)
    return msg


@pytest.mark.parametrize('pad', [0, 3])
@pytest.mark.parametrize(
    ('encoding', 'pixels', 'expected'),
    [
        ('rgb8', RGB, RGB),
        ('bgr8', RGB[..., ::-1].copy(), RGB),
        ('rgba8', np.dstack([RGB, np.full((5, 7), 9, np.uint8)]), RGB),
        ('bgra8', np.dstack([RGB[..., ::-1], np.full((5, 7), 9, np.uint8)]), RGB),
        ('mono8', GRAY, GRAY),
    ],
)
def test_eight_bit_encodings(encoding, pixels, expected, pad):
    np.testing.assert_array_equal(image_to_numpy(_msg(encoding, pixels, pad)), expected)


@pytest.mark.parametrize('bigendian', [0, 1])
def test_mono16_both_byte_orders(bigendian):
    values = (GRAY.astype(np.uint16) << 8) | 0x7F
    raw = values.astype('>u2' if bigendian else '<u2')
    got = image_to_numpy(_msg('mono16', raw, pad=2, bigendian=bigendian))
    np.testing.assert_array_equal(got, GRAY)


def test_rosbags_image_roundtrip_through_cdr():
    image = m.image(m.rosbags_types(), 7, 'cam', RGB)
    msg = ts.deserialize(bytes(ts.serialize(image, ts.IMAGE)), ts.IMAGE)
    np.testing.assert_array_equal(image_to_numpy(msg), RGB)
    assert stamp_ns(msg.header) == 7


@pytest.mark.parametrize(
    ('encoding', 'match'), [('32FC1', 'not supported'), ('yuv422', 'not supported')]
)
def test_unsupported_encodings(encoding, match):
    with pytest.raises(XirvioError, match=match):
        image_to_numpy(_msg(encoding, GRAY))


def test_short_data_is_an_error():
    msg = _msg('rgb8', RGB)
    msg.data = msg.data[:20]
    with pytest.raises(XirvioError, match='needs'):
        image_to_numpy(msg)


def test_imu_fields():
    msg = m.imu(m.rosbags_types(), 3, 'imu', [1, 2, 3, 4, 5, 6], None)
    np.testing.assert_array_equal(imu_to_numpy(msg), [1, 2, 3, 4, 5, 6])


def test_transform_and_pose_by_field_names():
    q = SimpleNamespace(x=0.0, y=0.0, z=0.6, w=0.8)
    tf = SimpleNamespace(translation=SimpleNamespace(x=1.0, y=2.0, z=3.0), rotation=q)
    pose = SimpleNamespace(position=SimpleNamespace(x=1.0, y=2.0, z=3.0), orientation=q)
    expected = make_pose(matrix_from_quat_xyzw([0.0, 0.0, 0.6, 0.8]), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(matrix_from_transform(tf), expected)
    np.testing.assert_array_equal(matrix_from_pose(pose), expected)
