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

``odom`` is ``base_link`` at the first estimated frame. The integrator keeps the camera's own
path ``P = T_cam0_camk`` (``P(k+1) = P(k) C`` for a relative camera pose ``C``, the step
``T_k^-1 T_{k+1}``) and derives the base pose from it with the current extrinsic:
``T_odom_base = T_base_cam P T_cam_base``. A late or changed extrinsic therefore re-expresses the
whole path (never a path integrated half in one frame and half in another): the published pose
may jump once, at the change. The twist, in ``base_link``, is the constant body twist of the
base step over the interval (``se3 log / dt``; linear then angular).

Covariances are over ``(x, y, z, rot x, rot y, rot z)`` as ``nav_msgs/Odometry`` means them: the
position error in the parent frame and a small rotation about the parent frame's axes, i.e. a
perturbed pose is ``(exp(d_rot) R, p + d_p)``. A step's covariance is over the same kind of
perturbation of ``C`` in the camera frame of its first image:

- step, for a calibrated model (its file carries an ``uncertainty`` calibration): the fitted
  per-step covariance (:mod:`xirvio_ros.core.uncertainty`), plus the drive terms (a scale error and
  a rotation bias, constant over a drive, carried as extra states); otherwise the Monte-Carlo
  spread of the draws (:func:`xirvio_ros.modelfile.infer.mean_covariance`) plus a floor
  (``STEP_FLOOR_STD``: 0.01 m and 0.001 rad per step, our choice, so that one noise sample
  never claims certainty). Either is multiplied by ``DEGRADED_INFLATION`` for a degraded step;
- path: first-order propagation ``S' = A S A^T + G S_step G^T`` (and the drive terms':
  :func:`xirvio_ros.core.uncertainty.propagate`) with
  ``A = [[I, -[R_P t_C]x], [0, I]]`` and ``G = diag(R_P, R_P)``, which carries the heading
  uncertainty into the position (the L-shaped-path test checks it against a Monte-Carlo run);
- pose: the path covariance moved to the base frame with
  ``[[R_bc, -R_bc [R_P p_cb]x], [0, R_bc]]`` (``T_base_cam = (R_bc, p_bc)``,
  ``T_cam_base = (R_cb, p_cb)``);
- twist: the step covariance (with the drive terms' share of this step) moved to the base
  frame in the same way, divided by ``dt^2``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.geometry import (
    make_pose,
    matrix_from_pose6,
    se3_inverse,
    se3_log,
    skew,
    so3_exp,
)
from xirvio_ros.core.uncertainty import propagate, step_bias_covariance


Array = NDArray[np.float64]
STEP_FLOOR_STD = np.array([0.01, 0.01, 0.01, 0.001, 0.001, 0.001])
#: A degraded step's covariance is multiplied by this (10x the standard deviation; our choice).
DEGRADED_INFLATION = 100.0


def _block(rot: Array, coupling: Array) -> Array:
    out = np.zeros((6, 6))
    out[:3, :3] = rot
    out[:3, 3:] = coupling
    out[3:, 3:] = rot
    return out


class Integrator:
    """Accumulates base-frame odometry from relative camera poses (see the module doc)."""

    def __init__(self, t_base_cam: Array | None = None, bias_cov: Array | None = None) -> None:
        """
        Start at identity; ``t_base_cam`` is the camera's pose in ``base_link``.

        ``bias_cov`` ``[4, 4]``: the drive terms of a calibrated model
        (:attr:`xirvio_ros.core.uncertainty.Calibration.bias_covariance`), used by calibrated
        steps.
        """
        self.bias_cov = bias_cov
        self.set_extrinsic(np.eye(4) if t_base_cam is None else t_base_cam)
        self.reset()

    def set_extrinsic(self, t_base_cam: Array) -> None:
        """Use ``t_base_cam`` from now on, for the whole path (see the module doc)."""
        self.t_base_cam = np.array(t_base_cam, dtype=np.float64)
        self.t_cam_base = se3_inverse(self.t_base_cam)

    def reset(self) -> None:
        """Back to identity, zero covariance, zero velocity."""
        self.cam_path = np.eye(4)
        self.cam_cov = np.zeros((6, 6))
        self.cam_cross = np.zeros((6, 4))  # with the drive terms
        self.twist = np.zeros(6)

    def _to_base(self, rot_cam: Array, cov_cam: Array) -> Array:
        """Move a camera-frame covariance to the base frame (``rot_cam`` of the pose or step)."""
        r_bc = self.t_base_cam[:3, :3]
        p_cb = self.t_cam_base[:3, 3]
        g = _block(r_bc, -r_bc @ skew(rot_cam @ p_cb))
        return g @ cov_cam @ g.T

    @property
    def pose(self) -> Array:
        """``T_odom_base`` ``[4, 4]``."""
        return self.t_base_cam @ self.cam_path @ self.t_cam_base

    @property
    def pose_cov(self) -> Array:
        """``[6, 6]`` covariance of :attr:`pose` (see the module doc)."""
        return self._to_base(self.cam_path[:3, :3], self.cam_cov)

    def step_cov(self, cov_cam: Array | None, degraded: bool, calibrated: bool = False) -> Array:
        """
        Return a camera step's covariance, inflated when degraded.

        Calibrated: ``cov_cam`` itself; otherwise the spread ``cov_cam`` plus the floor.
        """
        if calibrated and cov_cam is not None:
            cov = np.asarray(cov_cam, dtype=np.float64)
        else:
            cov = np.diag(STEP_FLOOR_STD**2)
            if cov_cam is not None:
                cov = cov + np.asarray(cov_cam, dtype=np.float64)
        return cov * DEGRADED_INFLATION if degraded else cov

    def step(
        self,
        rel_cam6: Array,
        dt_s: float,
        cov_cam: Array | None = None,
        degraded: bool = False,
        calibrated: bool = False,
    ) -> tuple[Array, Array, Array, Array]:
        """
        Apply one relative camera pose.

        Parameters
        ----------
        rel_cam6
            ``[tx, ty, tz, rx, ry, rz]`` of the camera step.
        dt_s
            Its duration.
        cov_cam
            ``[6, 6]`` spread of the step (:attr:`xirvio_ros.modelfile.infer.Draws.covariance`), or
            None; with ``calibrated`` the calibrated step covariance.
        degraded
            Inflate the step's covariance by ``DEGRADED_INFLATION``.
        calibrated
            ``cov_cam`` is calibrated: use it as it is, with the drive terms (``bias_cov``).

        Returns
        -------
        The pose ``[4, 4]``, its covariance, the twist ``[6]`` and its covariance.

        """
        return self.step_matrix(
            matrix_from_pose6(rel_cam6),
            dt_s,
            self.step_cov(cov_cam, degraded, calibrated),
            drive=calibrated,
        )

    def step_matrix(
        self, rel_cam: Array, dt_s: float, step_cov: Array, drive: bool = False
    ) -> tuple[Array, Array, Array, Array]:
        """
        Apply the camera step ``rel_cam`` ``[4, 4]`` with its full covariance ``step_cov``.

        ``drive``: the step also carries the drive terms (``bias_cov``; a model's step).
        """
        bias = self.bias_cov if drive else None
        self.cam_cov, self.cam_cross = propagate(
            self.cam_cov, self.cam_cross, self.cam_path[:3, :3], rel_cam[:3, 3], step_cov, bias
        )
        self.cam_path = self.cam_path @ rel_cam
        dt = max(dt_s, 1e-6)
        rel_base = self.t_base_cam @ rel_cam @ self.t_cam_base
        self.twist = se3_log(rel_base) / dt
        own = step_cov + step_bias_covariance(rel_cam[:3, 3], bias)
        twist_cov = self._to_base(rel_cam[:3, :3], own) / dt**2
        return self.pose, self.pose_cov, self.twist.copy(), twist_cov

    def step_base(
        self, rel_base: Array, dt_s: float, base_cov: Array
    ) -> tuple[Array, Array, Array, Array]:
        """
        Apply a step given in the base frame (a bridge over a gap), with its covariance.

        The covariance is rotated into the camera frame (the lever-arm coupling is left out:
        a bridge's covariance is a coarse bound anyway).
        """
        rel_cam = self.t_cam_base @ rel_base @ self.t_base_cam
        r_cb = self.t_cam_base[:3, :3]
        g = _block(r_cb, np.zeros((3, 3)))
        return self.step_matrix(rel_cam, dt_s, g @ base_cov @ g.T)


def bridge_step(
    twist: Array, gyro_rot: Array | None, dt_s: float, speed_std_mps: float, turn_std_rps: float
) -> tuple[Array, Array]:
    """
    Return a base step ``[4, 4]`` over a gap and its covariance, from the last velocity.

    The translation is the last linear velocity times ``dt_s``; the rotation is ``gyro_rot``
    (integrated from the IMU) when given, else the last angular velocity times ``dt_s``. The
    covariance grows with ``dt_s``: ``speed_std_mps`` and ``turn_std_rps`` per second.
    """
    rot = so3_exp(twist[3:] * dt_s) if gyro_rot is None else gyro_rot
    step = make_pose(rot, twist[:3] * dt_s)
    std = np.concatenate([np.full(3, speed_std_mps * dt_s), np.full(3, turn_std_rps * dt_s)])
    return step, np.diag(np.maximum(std, STEP_FLOOR_STD) ** 2)
