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

"""
Shared fixtures: the real KITTI reference data in ../shared/data (skipped when absent).

Also the DDS settings of every test that starts rclpy, set before any context exists: the
FastDDS profile ``fastdds_localhost.xml`` (UDPv4 on 127.0.0.1 only, builtin transports off),
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` drawn at random for each run
(one per xdist worker), so nothing reaches another address or another run.
"""

from collections.abc import Callable
import hashlib
import os
from pathlib import Path
import random

import pytest


DDS_PROFILE = Path(__file__).resolve().parent / 'fastdds_localhost.xml'


def _domain_id() -> int:
    run = os.environ.get('PYTEST_XDIST_TESTRUNUID') or f'{random.random()}'
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')
    base = int(hashlib.sha256(run.encode()).hexdigest(), 16) % 90
    return 1 + (base + int(worker.lstrip('gw') or 0)) % 100


os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(DDS_PROFILE)
os.environ['FASTDDS_DEFAULT_PROFILES_FILE'] = str(DDS_PROFILE)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(_domain_id())
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.pop('ROS_STATIC_PEERS', None)


SHARED_KITTI = Path(__file__).resolve().parents[1].parent / 'shared' / 'data' / 'kitti'
RAW_DRIVE = SHARED_KITTI / 'raw_sample' / '2011_09_26' / '2011_09_26_drive_0001_sync'


@pytest.fixture(scope='session')
def kitti_data() -> Path:
    if not SHARED_KITTI.is_dir():
        pytest.skip(f'real KITTI reference data not found at {SHARED_KITTI}')
    return SHARED_KITTI


@pytest.fixture(scope='session')
def raw_drive(kitti_data: Path) -> Path:
    if not RAW_DRIVE.is_dir():
        pytest.skip(f'real KITTI raw drive not found at {RAW_DRIVE}')
    return RAW_DRIVE


@pytest.fixture(scope='session')
def synth_odometry(tmp_path_factory) -> Path:
    """Return a small synthetic odometry-layout dataset (sequence 00, 12 frames, 64x128)."""
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    out = tmp_path_factory.mktemp('synth') / 'odo'
    synthesize(
        SynthConfig(frames=12, height=64, width=128, seed=3, gray=True, depth=True),
        out,
        progress=False,
    )
    return out


@pytest.fixture(scope='session')
def synth_raw(tmp_path_factory) -> Path:
    """Return a small synthetic raw-layout drive (12 frames, 64x128); returns the _sync folder."""
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    out = tmp_path_factory.mktemp('synth') / 'raw'
    synthesize(
        SynthConfig(frames=12, height=64, width=128, seed=4, layout='raw'), out, progress=False
    )
    return out / '2011_09_26' / '2011_09_26_drive_0001_sync'


@pytest.fixture(scope='session')
def live_drive(tmp_path_factory) -> Path:
    """Return a 60-frame synthetic drive at 128x256 (odometry layout) for the live tests."""
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    out = tmp_path_factory.mktemp('live') / 'odo'
    synthesize(SynthConfig(frames=60, height=128, width=256, seed=7), out, progress=False)
    return out


def _bag(root: Path, out: Path) -> Path:
    """Convert the synthetic ``root`` with kitti2bag (mcap, camera 2, 100 Hz IMU) to ``out``."""
    from xirvio_ros.bag.kitti2bag import convert
    from xirvio_ros.kitti.sources import open_source, select_frames

    convert(select_frames(open_source(root), None, None), out, progress=False)
    return out


def _tiny_model(root: Path, base: Path) -> Path:
    """Train a tiny dis model 2 steps on ``root`` under ``base``; return its exported .ts."""
    from xirvio_ros.learning.export import export_checkpoint
    from xirvio_ros.learning.train.config import TrainConfig
    from xirvio_ros.learning.train.loop import train

    cfg = TrainConfig(
        data=[root], out=base / 'run', batch=4, iterations=4, max_steps=2,
        progress=False, cache_dir=base / 'cache',
    )  # fmt: skip
    train(cfg)
    export_checkpoint(base / 'run' / 'ckpt.pt', base / 'tiny.ts')
    return base / 'tiny.ts'


@pytest.fixture(scope='session')
def synth_bag(synth_odometry, tmp_path_factory) -> Path:
    """Return the synthetic fixture converted with kitti2bag (camera 2, 100 Hz IMU)."""
    return _bag(synth_odometry, tmp_path_factory.mktemp('bag') / 'synth')


@pytest.fixture(scope='session')
def synth_camera(synth_bag):
    """Return the camera of ``synth_bag``'s images, from its first CameraInfo."""
    from xirvio_ros.bag.reader import read_topics
    from xirvio_ros.messages.convert import camera_info_intrinsics

    topic = '/kitti/camera_color_left/camera_info'
    return camera_info_intrinsics(read_topics(synth_bag, [topic])[topic][0][1])


@pytest.fixture(scope='session')
def tiny_model(synth_odometry, tmp_path_factory) -> Path:
    """Return a tiny dis model trained 2 steps on the synthetic fixture, exported to a .ts file."""
    return _tiny_model(synth_odometry, tmp_path_factory.mktemp('model'))


@pytest.fixture(scope='session')
def live_bag(live_drive, tmp_path_factory) -> Path:
    """Return ``live_drive`` converted by kitti2bag (mcap, camera 2, 100 Hz IMU)."""
    return _bag(live_drive, tmp_path_factory.mktemp('live_bag') / 'bag')


@pytest.fixture(scope='session')
def live_model(live_drive, tmp_path_factory) -> Path:
    """Return a tiny dis model trained 2 steps on ``live_drive``, exported to a .ts file."""
    return _tiny_model(live_drive, tmp_path_factory.mktemp('live_model'))


@pytest.fixture(scope='session')
def calibrated_model(tiny_model, tmp_path_factory) -> Path:
    """
    Return ``tiny_model`` with an uncertainty calibration, as ``xirvio calibrate`` writes it.

    Fitted on the whole of a 40-frame synthetic drive (64x128) the tiny model never saw.
    """
    from xirvio_ros.learning.calibrate import calibrate
    from xirvio_ros.learning.evaluate import load_eval_items, load_model
    from xirvio_ros.learning.export import calibrate_model_file
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    base = tmp_path_factory.mktemp('calibrated')
    synthesize(
        SynthConfig(frames=40, height=64, width=128, seed=5, gray=True), base / 'odo',
        progress=False,
    )  # fmt: skip
    model = load_model(tiny_model)
    items = load_eval_items(model, [base / 'odo'], ['00'], progress=False)
    cal = calibrate(model, items, fraction=1.0)
    calibrate_model_file(tiny_model, cal.to_meta(), base / 'calibrated.ts')
    return base / 'calibrated.ts'


@pytest.fixture
def big_odometry(synth_odometry: Path) -> Callable[[Path, int], None]:
    """Return a maker of odometry sequences of any length, cycling the fixture's images."""

    def make(root: Path, frames: int) -> None:
        import shutil

        import numpy as np
        from xirvio_ros.kitti.imu_mat import write_vsvio_imu
        from xirvio_ros.kitti.poses import write_poses
        from xirvio_ros.kitti.timestamps import write_times_ns

        seq = root / 'sequences' / '00'
        src = synth_odometry / 'sequences' / '00'
        (seq / 'image_2').mkdir(parents=True)
        pngs = sorted((src / 'image_2').glob('*.png'))
        for i in range(frames):
            (seq / 'image_2' / f'{i:06d}.png').symlink_to(pngs[i % len(pngs)])
        for name in ('calib.txt', 'calib_imu_to_velo.txt'):
            shutil.copy(src / name, seq / name)
        write_times_ns(seq / 'times.txt', [i * 100_000_000 for i in range(frames)])
        (root / 'imus').mkdir()
        imu = np.tile([0.0, 0.0, 9.81, 0.0, 0.0, 0.0], ((frames - 1) * 10 + 1, 1))
        write_vsvio_imu(root / 'imus' / '00.mat', imu)
        (root / 'poses').mkdir()
        write_poses(root / 'poses' / '00.txt', np.tile(np.eye(4), (frames, 1, 1)))

    return make
