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

"""The learning benchmark's plan: which KITTI trajectories, which pieces, which seeds."""

import numpy as np
from xirvio_ros.app.bench.learn import plan_learning_data, RECIPE
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.learning.train.recipes import RECIPES
from xirvio_ros.learning.train.splits import EVAL_SEQUENCES, TRAIN_SEQUENCES
from xirvio_ros.synth.degrade import IMU_KINDS


def test_plan_covers_the_paper_split(kitti_data, tmp_path):
    jobs, data = plan_learning_data(kitti_data, tmp_path, chunks=3, chunk_frames=250)
    assert len(data.train) == 3 * len(TRAIN_SEQUENCES) and len(data.test) == len(EVAL_SEQUENCES)
    assert [r.name for r in data.test] == ['05', '07', '10'] and len(data.test_degraded) == 1
    assert len(jobs) == len(data.train) + len(data.test) + len(data.test_degraded)
    seeds = [cfg.seed for cfg, r in jobs if r.parent.name == 'train']
    assert len(set(seeds)) == len(seeds)
    for cfg, root in jobs:
        frames = read_poses(kitti_data / 'poses' / f'{cfg.sequence}.txt').poses_w_cam.shape[0]
        assert cfg.imu_mat == kitti_data / 'imus' / f'{cfg.sequence}.mat'
        assert 0 <= cfg.first_frame and cfg.first_frame + cfg.frames <= frames
        if root.parent.name == 'test':
            assert cfg.frames == frames and cfg.random_degradations == 0
    assert '04' not in {cfg.sequence for cfg, _ in jobs}
    firsts = [cfg.first_frame for cfg, r in jobs if cfg.sequence == '00']
    assert firsts == sorted(firsts) and np.diff(firsts).min() > 0


def test_the_benchmark_trains_the_shipped_recipe():
    assert RECIPE == 'xirvio_ros' and RECIPE in RECIPES


def test_training_pieces_break_the_camera_more_often_than_the_imu(kitti_data, tmp_path):
    jobs, _ = plan_learning_data(kitti_data, tmp_path, chunks=3, chunk_frames=250)
    for cfg, root in jobs:
        kinds = [d.kind for d in cfg.degradations]
        if root.parent.name != 'train':
            assert not kinds  # evaluation pieces draw theirs in the synthesiser, every kind alike
            continue
        assert len(kinds) == 10 and cfg.random_degradations == 0
        assert sum(k in IMU_KINDS for k in kinds) == 1  # IMU_SHARE of 10
        assert all(d.end_frame < cfg.frames and d.start_frame > 0 for d in cfg.degradations)
    assert plan_learning_data(kitti_data, tmp_path)[0][4][0] == jobs[4][0]  # drawn from the seed
