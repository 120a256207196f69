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


"""kitti2bag --compressed: a compressed bag replays as the raw one (png) or nearly (jpeg)."""

from pathlib import Path

import numpy as np
import pytest
from xirvio_ros.app.cli import main
from xirvio_ros.bag.reader import bag_topics
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.metrics import path_length_m


@pytest.fixture(scope='module')
def bags(synth_odometry, tmp_path_factory) -> dict[str, Path]:
    out = {}
    for fmt in ('raw', 'png', 'jpeg'):
        bag = tmp_path_factory.mktemp('compressed') / fmt
        extra = [] if fmt == 'raw' else ['--compressed', fmt]
        src = str(synth_odometry / 'sequences' / '00')
        assert main(['kitti2bag', src, '-o', str(bag), '--quiet', *extra]) == 0
        out[fmt] = bag
    return out


def test_the_compressed_bag_has_the_image_transport_topic(bags, capsys):
    topics = bag_topics(bags['png'])
    assert topics['/kitti/camera_color_left/image_raw/compressed'].msgtype == (
        'sensor_msgs/msg/CompressedImage'
    )
    assert '/kitti/camera_color_left/camera_info' in topics  # the raw topic's sibling
    assert '/kitti/camera_color_left/image_raw' not in topics


def test_png_replays_equal_to_raw_and_jpeg_within_a_percent(bags, tiny_model):
    runs = {k: replay(b, tiny_model, seed=0, progress=False) for k, b in bags.items()}
    poses = {k: np.array([e.pose for e in r.estimates]) for k, r in runs.items()}
    assert len(poses['png']) == len(poses['raw']) == len(poses['jpeg']) > 5
    # The same pixels: the same poses up to float noise (2.6e-8 once in a fresh clone, where
    # one replay may run G_T's iterations before the native kernel is built, the other after).
    np.testing.assert_allclose(poses['png'], poses['raw'], rtol=0, atol=1e-6)
    raw_len = path_length_m(poses['raw'])
    assert abs(path_length_m(poses['jpeg']) - raw_len) <= 0.01 * raw_len


def test_the_size_saving_is_printed(synth_odometry, tmp_path, capsys):
    src = str(synth_odometry / 'sequences' / '00')
    assert main(['kitti2bag', src, '-o', str(tmp_path / 'j'), '--compressed', 'jpeg',
                 '--jpeg-quality', '80', '--quiet']) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert 'jpeg images (quality 80)' in out and 'MB of raw pixels (' in out
