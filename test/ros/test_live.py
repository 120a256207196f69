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

"""The demo's live stage: a bag through vio_node over DDS, recorded, written, scored."""

from pathlib import Path

import numpy as np
import pytest


pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')

from xirvio_ros.bag.reader import read_topics  # noqa: E402
from xirvio_ros.core.errors import XirvioError  # noqa: E402
from xirvio_ros.core.names import ODOM_TOPIC as ODOM  # noqa: E402
from xirvio_ros.ros.live import run_node_on_bag  # noqa: E402


pytestmark = pytest.mark.slow

#: Timing-sensitive (a node at 1x): one xdist worker runs all of these, one after another.
#: A node that cannot start is not, and runs beside them.
REALTIME = pytest.mark.xdist_group('realtime')


def _bag_of_30_frames(live_drive: Path, bag: Path, *options: str) -> Path:
    """Convert the first 30 frames of the live drive to ``bag`` (kitti2bag ``options``)."""
    from xirvio_ros.app.cli import main

    src = str(live_drive / 'sequences' / '00')
    args = ['kitti2bag', src, '-o', str(bag), *options, '--frames', '0:30']
    assert main([*args, '--quiet']) == 0
    return bag


@REALTIME
def test_node_run_is_recorded_and_scored(live_drive, live_model: Path, tmp_path: Path) -> None:
    bag = _bag_of_30_frames(live_drive, tmp_path / 'raw')  # no more frames needed
    run = run_node_on_bag(bag, live_model, tmp_path / 'rec', rate=0.5, progress=False)
    # one per frame after the first window; the bag's last frame may lack the IMU after it
    # (best-effort delivery at the end of the bag)
    assert run.images == 30 and run.estimates in (26, 27)
    assert run.metrics is not None and np.isfinite(run.metrics.t_rmse)
    assert np.isfinite(run.ate_m)
    recorded = read_topics(tmp_path / 'rec', [ODOM])[ODOM]
    assert len(recorded) == run.estimates
    assert f'vio_node published {run.estimates} estimates for 30 images' in run.lines()[0]


@REALTIME
def test_a_30_hz_camera_through_the_node(live_model, tmp_path):
    # A camera three times the model's rate: the node uses every third frame, one estimate
    # each, as a 10 Hz camera gives.
    from xirvio_ros.app.cli import main

    root, bag = tmp_path / 'drive30', tmp_path / 'bag30'
    args = ['synth', '--fps', '30', '--seconds', '3', '--layout', 'raw', '--size', '64x128',
            '--seed', '5', '--out', str(root), '--quiet']  # fmt: skip
    assert main(args) == 0
    assert main(['kitti2bag', str(next(root.glob('*/*_sync'))), '-o', str(bag), '--quiet']) == 0
    run = run_node_on_bag(bag, live_model, rate=0.5, progress=False)
    assert run.images == 91 and run.estimates in (27, 28)  # 31 frames used, windows of 4
    assert run.metrics is not None and np.isfinite(run.metrics.t_rmse)


def test_a_node_that_cannot_start_is_one_error(synth_bag: Path, tmp_path: Path) -> None:
    with pytest.raises(XirvioError, match='model file not found'):
        run_node_on_bag(synth_bag, tmp_path / 'none.ts', progress=False)


@REALTIME
def test_a_compressed_bag_through_the_node(live_drive, live_model, tmp_path):
    # image_transport's compressed transport: vio_node -p image_transport:=compressed takes
    # sensor_msgs/CompressedImage on IMAGE/compressed, camera_info beside the raw topic.
    bag = _bag_of_30_frames(live_drive, tmp_path / 'png', '--compressed', 'png')
    run = run_node_on_bag(bag, live_model, tmp_path / 'rec', rate=0.5, progress=False)
    assert run.images == 30 and run.estimates in (26, 27)
    assert run.metrics is not None and np.isfinite(run.metrics.t_rmse)
