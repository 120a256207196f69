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
Integrator: relative camera poses -> odometry of the base frame (REP-105 ``odom``).

``odom`` is ``base_link`` at the first estimated frame. A relative camera pose ``C`` (the newest
step ``T_k^-1 T_{k+1}`` of the camera) becomes the base's ``B = T_base_cam C T_cam_base`` and
``T_odom_base(k+1) = T_odom_base(k) B``. The twist, in ``base_link``, is the constant body twist
of ``B`` over the interval (``se3 log / dt``; linear then angular).

Covariances, over (x, y, z, rot x, rot y, rot z):

- step: the Monte-Carlo covariance of ``[t, rotvec]`` moved to the base frame with the adjoint
  of ``T_base_cam``, plus a floor (``STEP_FLOOR_STD``: 0.01 m and 0.001 rad per step, our choice,
  so that one noise sample or an over-confident spread never claims certainty);
- pose: the sum of the step covariances, each moved into ``odom`` with the adjoint of the pose it
  is applied at (first-order propagation; the pose uncertainty grows with distance);
- twist: step covariance / dt^2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.geometry import matrix_from_pose6, se3_inverse, se3_log, skew


Array = NDArray[np.float64]
STEP_FLOOR_STD = np.array([0.01, 0.01, 0.01, 0.001, 0.001, 0.001])


def adjoint(pose: Array) -> Array:
    """``[6, 6]`` adjoint of a pose for ``[t, r]`` ordered tangent vectors."""
    r, p = pose[:3, :3], pose[:3, 3]
    out = np.zeros((6, 6))
    out[:3, :3] = r
    out[:3, 3:] = skew(p) @ r
    out[3:, 3:] = r
    return out


class Integrator:
    """Accumulates base-frame odometry from relative camera poses."""

    def __init__(self, t_base_cam: Array | None = None) -> None:
        """Start at identity; ``t_base_cam`` is the camera's pose in ``base_link``."""
        self.t_base_cam = np.eye(4) if t_base_cam is None else np.asarray(t_base_cam, float)
        self.t_cam_base = se3_inverse(self.t_base_cam)
        self.ad_base_cam = adjoint(self.t_base_cam)
        self.reset()

    def reset(self) -> None:
        """Back to identity, zero covariance."""
        self.pose = np.eye(4)
        self.pose_cov = np.zeros((6, 6))

    def step(
        self, rel_cam6: Array, dt_s: float, cov_cam: Array | None = None
    ) -> tuple[Array, Array, Array, Array]:
        """Apply one relative camera pose; returns pose, pose cov, twist, twist cov."""
        rel_base = self.t_base_cam @ matrix_from_pose6(rel_cam6) @ self.t_cam_base
        step_cov = np.diag(STEP_FLOOR_STD**2)
        if cov_cam is not None:
            step_cov = step_cov + self.ad_base_cam @ cov_cam @ self.ad_base_cam.T
        ad = adjoint(self.pose)
        self.pose_cov = self.pose_cov + ad @ step_cov @ ad.T
        self.pose = self.pose @ rel_base
        dt = max(dt_s, 1e-6)
        twist = se3_log(rel_base) / dt
        return self.pose.copy(), self.pose_cov.copy(), twist, step_cov / dt**2
