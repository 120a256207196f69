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

"""One drive through cameras of 10, 15, 20 and 30 Hz: the shipped model's path at each."""

from pathlib import Path

import numpy as np
import pytest
from xirvio_ros.bag.kitti2bag import convert
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.geometry import so3_log
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.kitti.sources import open_source
from xirvio_ros.synth.sequence import SynthConfig, synthesize


SHIPPED = Path(__file__).resolve().parents[2] / 'models' / 'xirvio_synth.ts'
SECONDS = 3.0


def _path(summary) -> np.ndarray:
    steps = [p for e in summary.estimates for _, p in (e.extra or [(e.t_ns, e.pose)])]
    return np.array([np.eye(4)] + steps)


@pytest.fixture(scope='module')
def drives(tmp_path_factory) -> dict:
    """Return the bag and replay of the same drive (seed, world, path) at each camera rate."""
    out = {}
    for hz in (10, 15, 20, 30):
        root = tmp_path_factory.mktemp('rates') / f'{hz}hz'
        cfg = SynthConfig(seconds=SECONDS, camera_hz=hz, height=96, width=192, seed=2,
                          layout='raw')  # fmt: skip
        synthesize(cfg, root, progress=False)
        bag = root.with_name(f'{hz}hz_bag')
        convert(open_source(next(root.glob('*/*_sync'))), bag, progress=False)
        out[hz] = (bag, replay(bag, SHIPPED, seed=0, progress=False))
    return out


def test_the_same_drive_at_any_camera_rate_gives_the_same_path(drives):
    ten = _path(drives[10][1])
    length, turn = path_length_m(ten), np.degrees(np.linalg.norm(so3_log(ten[-1][:3, :3])))
    assert length > 10.0 and len(drives[10][1].estimates) == 10 * SECONDS + 1 - 3
    for hz in (15, 20, 30):
        summary = drives[hz][1]
        path, s = _path(summary), summary.stats
        assert len(summary.estimates) == len(drives[10][1].estimates), hz
        assert s.skipped_frames == summary.images_read - (10 * SECONDS + 1), hz  # 10 Hz used
        assert s.camera_interval_s == pytest.approx(1.0 / hz, rel=0.01)
        assert s.frame_interval_s == pytest.approx(0.1, rel=0.2)
        # 20 and 30 Hz: frames on the 10 Hz grid, the 2 % and 0.5 deg; 15 Hz: steps of
        # 133 and 67 ms in turn that the model was not trained on (+19 % on this 3 s drive,
        # -1.4 % on experiments/camera_rates.py's 15 s one; experiments/README.md).
        limit, turn_limit = (0.25, 1.0) if hz == 15 else (0.02, 0.5)
        assert abs(path_length_m(path) / length - 1.0) < limit, hz
        hz_turn = np.degrees(np.linalg.norm(so3_log(path[-1][:3, :3])))
        assert abs(hz_turn - turn) < turn_limit, hz
        assert not any('slower' in w for w in summary.warnings)
        assert s.degraded_steps == 0, hz  # 15 Hz's 133 ms steps are not dropped frames
        assert any(f'camera rate {hz:.1f} Hz, used 10.0 Hz' in x for x in summary.lines())


def test_without_frame_selection_a_faster_camera_is_wrong(drives):
    bag, picked = drives[30]
    every = replay(bag, SHIPPED, seed=0, progress=False, frame_selection=False)
    assert every.stats.skipped_frames == 0  # each 30 Hz frame a step of the model's 0.1 s
    ratio = path_length_m(_path(every)) / path_length_m(_path(picked))
    assert abs(ratio - 1.0) > 0.2  # (+48 % when written: each step moves as a 0.1 s one)
