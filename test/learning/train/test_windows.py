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


"""Training windows: steps from poses and IMU, held-out windows, the windows' speeds."""

import numpy as np
import pytest
import torch
from xirvio_ros.core.geometry import matrix_from_pose6, relative_poses
from xirvio_ros.kitti.imu_mat import read_vsvio_imu
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.windows import load_sequence, split_validation, WindowSet


def test_windows_match_poses_and_imu(synth_odometry, tmp_path):
    settings = FlowSettings(out_hw=(16, 32))
    seq = load_sequence(synth_odometry, '00', settings, cache_dir=tmp_path, progress=False)
    assert seq.flows.shape == (11, 2, 16, 32) and seq.imu.shape == (11, 11, 6)
    poses = read_poses(synth_odometry / 'poses' / '00.txt').poses_w_cam
    np.testing.assert_allclose(matrix_from_pose6(seq.targets), relative_poses(poses), atol=1e-5)
    # The .mat is 100 Hz on the frames: step k's 11 samples are rows 10k..10k+10.
    mat = read_vsvio_imu(synth_odometry / 'imus' / '00.mat')
    np.testing.assert_allclose(seq.imu[4], mat[40:51], rtol=1e-6, atol=1e-6)
    windows = WindowSet([seq])
    assert len(windows) == 9
    flows, imu, target = windows.batch(np.array([0, 8]))
    assert flows.shape == (2, 3, 2, 16, 32) and imu.shape == (2, 3, 11, 6)
    torch.testing.assert_close(target[1], torch.from_numpy(seq.targets[8:11]))


def test_validation_windows_share_no_step_with_training(synth_odometry, tmp_path):
    seq = load_sequence(synth_odometry, '00', FlowSettings(out_hw=(16, 32)), cache_dir=tmp_path)
    data = WindowSet([seq, seq])
    train_set, val = split_validation(data, 0.3)
    assert val is not None and len(train_set) + len(val) < len(data)
    cut = round(seq.steps * 0.7)
    assert train_set.index[:, 1].max() + data.steps <= cut <= val.index[:, 1].min()
    assert split_validation(data, 0.0) == (data, None)


def test_window_speeds_are_the_mean_step_lengths(steps_of):
    targets = np.zeros((10, 6))
    targets[:5, 2] = 1.2
    data = WindowSet([steps_of(np.zeros((10, 3)), targets)])
    speeds = data.window_speeds_m()
    assert speeds.shape == (len(data),) and speeds[0] == pytest.approx(1.2)
    assert speeds[4] == pytest.approx(0.4) and speeds[-1] == 0.0


def test_step_flags_mark_degraded_and_blind_steps(tmp_path):
    from xirvio_ros.synth.degrade import Degradation
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    degs = (Degradation('blackout', 3, 3), Degradation('dark', 7, 8, 0.5))
    synthesize(
        SynthConfig(frames=12, height=32, width=64, seed=5, gray=True, degradations=degs),
        tmp_path / 'odo', progress=False,
    )  # fmt: skip
    settings = FlowSettings(out_hw=(16, 32))
    seq = load_sequence(tmp_path / 'odo', '00', settings, cache_dir=tmp_path / 'c', progress=False)
    # Frame 3 black: steps 2 (2 -> 3) and 3 (3 -> 4) are blind; frames 7-8 dark: steps 6-8.
    assert np.flatnonzero(seq.blind_visual).tolist() == [2, 3]
    degraded, blind = WindowSet([seq]).step_flags(np.array([2, 6]))
    assert blind.tolist() == [[True, True, False], [False, False, False]]
    assert degraded.tolist() == [[True, True, False], [True, True, True]]
