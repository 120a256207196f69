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


"""Compressed images (image_transport's ``compressed``): written, read, refused."""

import numpy as np
import pytest
from xirvio_ros.core.names import camera_info_topic
from xirvio_ros.messages.build import compressed_image, rosbags_types
from xirvio_ros.messages.convert import (
    any_image_to_numpy,
    BadMessageError,
    compressed_to_numpy,
    is_compressed,
)


TYPES = rosbags_types()


def _picture(channels: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (48, 64), dtype=np.uint8)
    return base if channels == 1 else np.stack([base, base[::-1], 255 - base], axis=-1)


@pytest.mark.parametrize('channels', [1, 3])
def test_png_round_trips_exactly_and_jpeg_closely(channels):
    pixels = _picture(channels)
    png = compressed_image(TYPES, 5, 'cam', pixels, 'png')
    assert is_compressed(png) and png.format.endswith(
        'png compressed ' + ('mono8', 'bgr8')[channels > 1]
    )
    np.testing.assert_array_equal(compressed_to_numpy(png), pixels)
    smooth = np.tile(np.linspace(0, 255, 64, dtype=np.uint8), (48, 1))
    smooth = smooth if channels == 1 else np.stack([smooth] * 3, axis=-1)
    jpeg = compressed_image(TYPES, 5, 'cam', smooth, 'jpeg', quality=95)
    back = any_image_to_numpy(jpeg)
    assert back.shape == smooth.shape and np.abs(back.astype(int) - smooth).mean() < 2.0


def test_a_raw_image_is_not_compressed():
    from xirvio_ros.messages.build import image

    raw = image(TYPES, 5, 'cam', _picture(3))
    assert not is_compressed(raw)
    np.testing.assert_array_equal(any_image_to_numpy(raw), _picture(3))


@pytest.mark.parametrize(
    ('fmt', 'data', 'reason'),
    [
        ('theora', b'x' * 10, "compressed image: format 'theora' not supported"),
        ('jpeg', b'not a jpeg at all', 'compressed image: does not decode'),
        ('png', b'', 'compressed image: 0 bytes outside'),
    ],
)
def test_a_bad_compressed_image_is_a_reason_to_drop(fmt, data, reason):
    msg = TYPES.CompressedImage(
        header=compressed_image(TYPES, 1, 'c', _picture(1), 'png').header,
        format=fmt,
        data=np.frombuffer(data, np.uint8),
    )
    with pytest.raises(BadMessageError) as info:
        compressed_to_numpy(msg)
    assert info.value.reason.startswith(reason)


def test_camera_info_is_the_raw_topics_sibling():
    assert camera_info_topic('/cam/image_raw/compressed') == '/cam/camera_info'
    assert camera_info_topic('/cam/image_raw') == '/cam/camera_info'
