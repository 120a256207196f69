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

"""Shared fixtures: the real KITTI reference data in ../shared/data (skipped when absent)."""

from pathlib import Path

import pytest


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
