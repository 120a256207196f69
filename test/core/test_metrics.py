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

"""Metrics on trajectories whose errors are known in closed form, and on real KITTI results."""

import math

import numpy as np
import pytest
from xirvio_ros.core.geometry import make_pose, matrix_from_euler_zyx, so3_exp
from xirvio_ros.core.metrics import (
    evaluate,
    LENGTHS_M,
    relative_rmse,
    segment_errors,
    trajectory_distances,
)
from xirvio_ros.kitti.poses import read_poses, write_poses
from xirvio_ros.kitti.scoring import score_files


def _straight(n: int, step_m: float = 1.0) -> np.ndarray:
    return np.stack([make_pose(np.eye(3), [0.0, 0.0, step_m * i]) for i in range(n)])


def test_scale_error_gives_t_rel_of_the_scale():
    gt = _straight(1000)
    est = gt.copy()
    est[:, :3, 3] *= 1.02
    # A segment of L metres spans L + 1 frames of 1 m, the devkit divides by L.
    segs = segment_errors(gt, est)
    for seg in segs:
        assert seg.t_err == pytest.approx(0.02 * (seg.length + 1) / seg.length, rel=1e-9)
    m = evaluate(gt, est)
    expected = 100 * np.mean([0.02 * (s.length + 1) / s.length for s in segs])
    assert m.t_rel == pytest.approx(expected, rel=1e-9) and m.r_rel == pytest.approx(0, abs=1e-9)
    assert m.t_rmse == pytest.approx(0.02, abs=1e-12) and m.r_rmse == 0.0


def test_segments_follow_the_devkit_rules():
    gt = _straight(1000)
    segs = segment_errors(gt, gt)
    # dist[i] = i, so a segment of L metres from f ends at f + L + 1 and needs f + L + 1 < 1000.
    expected = sum(1 for f in range(0, 1000, 10) for L in LENGTHS_M if f + L + 1 < 1000)
    assert len(segs) == expected
    assert trajectory_distances(gt).dtype == np.float32


def test_constant_heading_drift_gives_known_rotation_error():
    omega = 1e-4  # rad of extra rotation about y per frame
    gt = _straight(1000)
    est = np.stack([make_pose(so3_exp([0, omega * i, 0]), gt[i, :3, 3]) for i in range(1000)])
    for seg in segment_errors(gt, est):
        n = seg.length + 1  # frames from first to last
        assert seg.r_err == pytest.approx(n * omega / seg.length, rel=1e-6)
    m = evaluate(gt, est)
    assert m.r_rmse == pytest.approx(math.degrees(omega), rel=1e-6)


def test_rmse_of_relative_euler_angles():
    gt = _straight(50)
    est = gt.copy()
    est[1:] = est[1:] @ make_pose(matrix_from_euler_zyx([0.0, 0.0, 0.01]), [0, 0, 0])
    # Only the relative motion into frame 1 carries the 0.01 rad error (out of 49 pairs);
    # the motion out of frame 1 carries -0.01 rad plus a tiny translation change.
    t_rmse, r_rmse = relative_rmse(gt, est)
    assert r_rmse == pytest.approx(math.degrees(0.01) * math.sqrt(1 / 49), rel=1e-3)


def test_missing_frames_skip_their_segments():
    gt = _straight(1000)
    ok = np.ones(1000, dtype=bool)
    ok[101:130] = False
    full = segment_errors(gt, gt)
    part = segment_errors(gt, gt, ok)
    assert 0 < len(part) < len(full)
    assert all(ok[s.first] for s in part)


def test_real_results_both_formats_agree(kitti_data, tmp_path):
    gt_dir = kitti_data / 'poses'
    res = read_poses(kitti_data / 'results' / 'example_1' / '09.txt')
    write_poses(tmp_path / '09.txt', res.poses_w_cam, frame_index=res.frame_index)
    plain = score_files(gt_dir, kitti_data / 'results' / 'example_1', ['09'])['09']
    indexed = score_files(gt_dir, tmp_path, ['09'])['09']
    for field in ('t_rel', 'r_rel', 't_rmse', 'r_rmse', 'segments'):
        assert getattr(plain, field) == pytest.approx(getattr(indexed, field), rel=1e-6)
    assert 0.5 < plain.t_rel < 20 and 0.05 < plain.r_rel < 5 and plain.segments > 900


def test_real_results_with_skipped_frames(kitti_data):
    scores = score_files(kitti_data / 'poses', kitti_data / 'results' / 'example_0', ['09', '10'])
    assert set(scores) == {'09', '10', 'all'}
    assert scores['all'].segments == scores['09'].segments + scores['10'].segments
    assert all(np.isfinite([m.t_rel, m.r_rel, m.t_rmse, m.r_rmse]).all() for m in scores.values())
