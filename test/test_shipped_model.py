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
The shipped model on held-out windows: its rotation follows the integrated gyro.

A piece of KITTI 10 (never trained on) with a 140 deg turn: 120 synthetic frames along the real
trajectory with the real IMU, as the learning benchmark renders them.
"""

from pathlib import Path

import numpy as np
import pytest
from xirvio_ros.evaluation import _load_model, evaluate_sequence, gyro_follow, gyro_in_camera
from xirvio_ros.synth.sequence import SynthConfig, synthesize
from xirvio_ros.train.flowcache import FlowSettings
from xirvio_ros.train.windows import load_sequence, SequenceSteps


MODEL = Path(__file__).resolve().parents[1] / 'models' / 'xirvio_synth.ts'


@pytest.fixture(scope='module')
def turn(kitti_data: Path, tmp_path_factory) -> tuple[Path, SequenceSteps]:
    root = tmp_path_factory.mktemp('turn') / 'odometry'
    cfg = SynthConfig(
        frames=120, first_frame=790, height=128, width=256, sequence='10', seed=210,
        trajectory=kitti_data / 'poses' / '10.txt', imu_mat=kitti_data / 'imus' / '10.mat',
    )  # fmt: skip
    synthesize(cfg, root, progress=False)
    seq = load_sequence(
        root, '10', FlowSettings(out_hw=(64, 128)), cache_dir=root.parent / 'flows', progress=False
    )
    return root, seq


def test_rotation_follows_the_integrated_gyro(turn: tuple[Path, SequenceSteps]) -> None:
    root, seq = turn
    model = _load_model(MODEL)
    result = evaluate_sequence(model, seq, 16, seed=0)
    gyro = gyro_in_camera(root, '10', seq)[: result.relative.shape[0]]
    pred = gyro_follow(result.relative, gyro)
    truth = gyro_follow(seq.targets[: gyro.shape[0]].astype(np.float32), gyro)
    # Yaw (the camera's y axis), where the car turns: as the issue asks.
    corr, slope = pred['y']
    assert corr >= 0.99 and abs(slope - 1.0) <= 0.05, pred
    # Pitch and roll rates are a few mrad a step, and there the ground truth itself follows
    # the gyro with a correlation of only 0.86-0.88 (KITTI 05, 07, 10): a model that learned
    # the true rotation cannot reach 0.99. It must follow the gyro at least as closely as the
    # ground truth does, at the gyro's size.
    for axis in ('x', 'z'):
        corr, slope = pred[axis]
        assert corr >= truth[axis][0] - 0.02 and abs(slope - 1.0) <= 0.1, (axis, pred, truth)
