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
IMU simulation along a synthetic trajectory, and the synthetic camera-IMU rig.

Samples are ``[ax, ay, az, wx, wy, wz]`` at 100 Hz in the IMU frame (x forward, y left, z up):
specific force (gravity included, so a level IMU at rest reads ``az = +9.81``; gravity is
:data:`xirvio_ros.core.imu.GRAVITY_W`) and body angular rate, from a cubic spline of the IMU
position and a rotation spline of its orientation.

Noise model (defaults in :class:`ImuNoise`, roughly a good automotive MEMS unit at 100 Hz): white
noise per sample, plus a bias that starts at a random value and then random-walks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline
from xirvio_ros.core.geometry import make_pose
from xirvio_ros.core.imu import GRAVITY_W
from xirvio_ros.synth.trajectory import poses_at, Trajectory


#: IMU axes in camera axes: IMU x (forward) = camera z, y (left) = -camera x, z (up) = -camera y.
R_CAM_IMU = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
#: The synthetic rig: IMU 1.08 m behind, 0.72 m below and 0.32 m left of the camera (as on KITTI).
T_CAM_IMU = make_pose(R_CAM_IMU, [-0.32, 0.72, -1.08])
#: The synthetic velodyne: axes of the IMU, 0.81 m ahead of, 0.32 m right of and 0.80 m above it.
T_VELO_IMU = make_pose(np.eye(3), [-0.81, 0.32, -0.80])


@dataclass(frozen=True)
class ImuNoise:
    """
    IMU noise model (all standard deviations).

    Attributes
    ----------
        accel_white_mps2: White noise per 100 Hz accelerometer sample.
        gyro_white_radps: White noise per 100 Hz gyro sample.
        accel_bias_walk_mps2_sqrt_s: Accelerometer bias random walk per square-root second.
        gyro_bias_walk_radps_sqrt_s: Gyro bias random walk per square-root second.
        accel_bias_init_mps2: Initial accelerometer bias.
        gyro_bias_init_radps: Initial gyro bias.

    """

    accel_white_mps2: float = 0.02
    gyro_white_radps: float = 0.002
    accel_bias_walk_mps2_sqrt_s: float = 5e-4
    gyro_bias_walk_radps_sqrt_s: float = 2e-5
    accel_bias_init_mps2: float = 0.02
    gyro_bias_init_radps: float = 5e-4


NO_NOISE = ImuNoise(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ImuMotion:
    """
    Exact IMU motion along a trajectory, at its samples.

    Attributes
    ----------
        poses_w_imu: ``[N, 4, 4]`` IMU poses in the world frame.
        vel_w_mps: ``[N, 3]`` IMU velocity in the world frame.
        accel_w_mps2: ``[N, 3]`` IMU acceleration in the world frame (no gravity).
        gyro_imu_radps: ``[N, 3]`` body angular rate in the IMU frame.

    """

    poses_w_imu: NDArray[np.float64]
    vel_w_mps: NDArray[np.float64]
    accel_w_mps2: NDArray[np.float64]
    gyro_imu_radps: NDArray[np.float64]

    def specific_force(self) -> NDArray[np.float64]:
        """``[N, 3]`` accelerometer reading in the IMU frame: ``R_w_imu^T (a_w - g_w)``."""
        rot = self.poses_w_imu[:, :3, :3]
        return np.einsum('nji,nj->ni', rot, self.accel_w_mps2 - GRAVITY_W)


def imu_motion(
    traj: Trajectory,
    t_cam_imu: NDArray[np.float64] = T_CAM_IMU,
    at_t_ns: NDArray[np.int64] | None = None,
) -> ImuMotion:
    """
    Exact pose, velocity, acceleration and angular rate of the IMU mounted at ``t_cam_imu``.

    At the trajectory's samples, or at ``at_t_ns`` inside them (the image stamps of a camera
    whose rate does not divide the IMU's: the poses are then :func:`poses_at` those stamps).
    """
    poses = traj.poses_w_cam @ t_cam_imu
    t_s = traj.t_ns.astype(np.float64) * 1e-9
    spline = CubicSpline(t_s, poses[:, :3, 3])
    rot_spline = RotationSpline(t_s, Rotation.from_matrix(poses[:, :3, :3]))
    if at_t_ns is not None:
        poses, t_s = poses_at(traj, at_t_ns) @ t_cam_imu, at_t_ns.astype(np.float64) * 1e-9
    return ImuMotion(poses, spline(t_s, 1), spline(t_s, 2), rot_spline(t_s, 1))


def simulate_imu(
    motion: ImuMotion, noise: ImuNoise = ImuNoise(), seed: int = 0, rate_hz: float = 100.0
) -> NDArray[np.float64]:
    """``[N, 6]`` noisy IMU samples ``[ax, ay, az, wx, wy, wz]`` from the exact motion."""
    rng = np.random.default_rng(seed)
    n = motion.gyro_imu_radps.shape[0]
    dt = 1.0 / rate_hz

    def channel(white: float, walk: float, init: float) -> NDArray[np.float64]:
        bias = rng.normal(0.0, init, size=(1, 3)) + np.cumsum(
            rng.normal(0.0, walk * np.sqrt(dt), size=(n, 3)), axis=0
        )
        return bias + rng.normal(0.0, white, size=(n, 3))

    accel = motion.specific_force() + channel(
        noise.accel_white_mps2, noise.accel_bias_walk_mps2_sqrt_s, noise.accel_bias_init_mps2
    )
    gyro = motion.gyro_imu_radps + channel(
        noise.gyro_white_radps, noise.gyro_bias_walk_radps_sqrt_s, noise.gyro_bias_init_radps
    )
    return np.concatenate([accel, gyro], axis=1)
