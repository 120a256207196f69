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

"""Fixtures of the bag tests: long odometry sequences made from the small synthetic one."""

from collections.abc import Callable
from pathlib import Path
import shutil

import numpy as np
import pytest
from xirvio_ros.kitti.imu_mat import write_vsvio_imu
from xirvio_ros.kitti.poses import write_poses
from xirvio_ros.kitti.timestamps import write_times_ns


@pytest.fixture
def big_odometry(synth_odometry: Path) -> Callable[[Path, int], None]:
    """Return a maker of odometry sequences of any length, cycling the fixture's images."""

    def make(root: Path, frames: int) -> None:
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
