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


"""The integrator's covariance against Monte-Carlo truth, and its frames of reference."""

import numpy as np
import pytest
from xirvio_ros.core.geometry import make_pose, pose6_from_matrix, se3_inverse, so3_exp, so3_log
from xirvio_ros.runtime.integrator import (
    DEGRADED_INFLATION,
    Integrator,
    STEP_FLOOR_STD,
)


#: The camera optical frame (x right, y down, z forward) in base_link, with a lever arm.
T_BASE_CAM = make_pose(np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]]), [1.2, -0.3, 0.8])
STEP_COV_CAM = np.diag([0.02, 0.02, 0.05, 0.003, 0.01, 0.003]) ** 2


def _l_path_cam() -> list[np.ndarray]:
    """Return camera steps of an L-shaped drive: 10 m ahead, a left turn, 10 m ahead."""
    ahead = make_pose(np.eye(3), [1.0, 0, 0])
    turn = make_pose(so3_exp([0, 0, np.pi / 2]), [0.5, 0.5, 0])
    t_cam_base = se3_inverse(T_BASE_CAM)
    return [t_cam_base @ b @ T_BASE_CAM for b in [ahead] * 10 + [turn] + [ahead] * 10]


def _monte_carlo(steps: list[np.ndarray], cov: np.ndarray, n: int = 20_000) -> np.ndarray:
    """Return the final base poses of ``n`` drives with the noise ``cov`` on every step."""
    rng = np.random.default_rng(0)
    chol = np.linalg.cholesky(cov)
    path = np.tile(np.eye(4), (n, 1, 1))
    for c in steps:
        e = rng.standard_normal((n, 6)) @ chol.T  # (exp(d_rot) R, t + d_t), camera frame
        path = path @ make_pose(so3_exp(e[:, 3:]) @ c[:3, :3], c[:3, 3] + e[:, :3])
    return T_BASE_CAM @ path @ se3_inverse(T_BASE_CAM)


def test_l_path_covariance_matches_monte_carlo():
    steps = _l_path_cam()
    integ = Integrator(T_BASE_CAM)
    for c in steps:
        integ.step(pose6_from_matrix(c), 0.1, STEP_COV_CAM)
    full = STEP_COV_CAM + np.diag(STEP_FLOOR_STD**2)  # what the integrator adds per step
    poses = _monte_carlo(steps, full)
    nominal = integ.pose
    err = np.concatenate(
        [poses[:, :3, 3] - nominal[:3, 3], so3_log(poses[:, :3, :3] @ nominal[:3, :3].T)], axis=1
    )  # (x, y, z in odom, rotation about odom's axes): nav_msgs/Odometry's order
    truth = np.cov(err.T)
    published = integ.pose_cov
    np.testing.assert_allclose(np.diag(published), np.diag(truth), rtol=0.10)


def test_degraded_step_inflates_its_covariance():
    step = pose6_from_matrix(_l_path_cam()[0])
    clean, bad = Integrator(T_BASE_CAM), Integrator(T_BASE_CAM)
    clean.step(step, 0.1, STEP_COV_CAM)
    bad.step(step, 0.1, STEP_COV_CAM, degraded=True)
    np.testing.assert_allclose(bad.pose_cov, DEGRADED_INFLATION * clean.pose_cov, rtol=1e-9)


def test_late_extrinsic_re_expresses_the_whole_path():
    steps = [pose6_from_matrix(c) for c in _l_path_cam()]
    known, late = Integrator(T_BASE_CAM), Integrator()
    for i, s in enumerate(steps):
        if i == 5:
            late.set_extrinsic(T_BASE_CAM)
        known.step(s, 0.1, STEP_COV_CAM)
        late.step(s, 0.1, STEP_COV_CAM)
    np.testing.assert_allclose(late.pose, known.pose, atol=1e-12)
    np.testing.assert_allclose(late.pose_cov, known.pose_cov, atol=1e-12)


def test_drive_scale_term_grows_linearly_with_the_distance():
    sigma_s = 0.05
    integ = Integrator(bias_cov=np.diag([sigma_s**2, 0.0, 0.0, 0.0]))
    tiny = np.diag([1e-8] * 6)
    for _ in range(10):  # 1 m forward (camera z) per step
        _, cov, _, twist_cov = integ.step(
            np.array([0, 0, 1.0, 0, 0, 0]), 0.1, tiny, calibrated=True
        )
    # a scale error common to all steps: (sigma_s * 10 m)^2, not 10 * (sigma_s * 1 m)^2
    assert cov[2, 2] == pytest.approx((sigma_s * 10) ** 2, rel=1e-3)
    assert twist_cov[2, 2] == pytest.approx((sigma_s * 1.0 / 0.1) ** 2, rel=1e-3)
    # without the drive terms (an uncalibrated model's spread + floor), the same steps add up
    plain = Integrator(bias_cov=np.diag([sigma_s**2, 0.0, 0.0, 0.0]))
    for _ in range(10):
        _, cov_plain, _, _ = plain.step(np.array([0, 0, 1.0, 0, 0, 0]), 0.1, tiny)
    assert cov_plain[2, 2] == pytest.approx(10 * (0.01**2 + 1e-8), rel=1e-3)
