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
Camera trajectories for the synthetic world, sampled at the IMU rate (100 Hz).

World frame: KITTI's, the first camera's frame (x right, y down, z forward); "up" is ``-y``.
Images are taken every ``FRAME_EVERY``-th sample (10 Hz). Two sources:

- :func:`procedural_trajectory`: a car-like drive with speeds 0-15 m/s, turns of bounded
  curvature, stops and gentle slopes, smooth to the second derivative (so the IMU is well defined);
- :func:`trajectory_from_poses`: any KITTI pose file (10 Hz), made dense with a cubic spline for
  the positions and a rotation spline for the orientations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation, RotationSpline
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import make_pose


IMU_RATE_HZ = 100
FRAME_EVERY = 10
SAMPLE_NS = 1_000_000_000 // IMU_RATE_HZ


@dataclass(frozen=True)
class Trajectory:
    """
    A dense camera trajectory.

    Attributes
    ----------
        t_ns: ``[N]`` int64 sample times from the start (every 10 ms).
        poses_w_cam: ``[N, 4, 4]`` camera poses in the world frame.

    """

    t_ns: NDArray[np.int64]
    poses_w_cam: NDArray[np.float64]

    @property
    def frame_poses(self) -> NDArray[np.float64]:
        """``[F, 4, 4]`` poses of the image frames (every ``FRAME_EVERY``-th sample)."""
        return self.poses_w_cam[::FRAME_EVERY]

    @property
    def frame_t_ns(self) -> NDArray[np.int64]:
        """``[F]`` image times from the start."""
        return self.t_ns[::FRAME_EVERY]

    @property
    def frames(self) -> int:
        """Return the number of image frames."""
        return int(self.frame_t_ns.size)


def _samples(frames: int) -> int:
    return (frames - 1) * FRAME_EVERY + 1


def _speed_profile(rng: np.random.Generator, n: int, dt: float) -> NDArray[np.float64]:
    """Speeds (m/s) that cruise, change, and stop, with |accel| bounded near 2.5 m/s^2."""
    target = np.empty(n)
    i = 0
    while i < n:
        length = int(rng.uniform(3.0, 9.0) / dt)
        stop = i > 0 and rng.random() < 0.12  # never start with a stop
        target[slice(i, i + length)] = 0.0 if stop else rng.uniform(3.0, 14.0)
        i += length
    target[: int(1.0 / dt)] = target[int(1.0 / dt)] if n > int(1.0 / dt) else target[0]
    speed = np.empty(n)
    speed[0] = target[0]
    for k in range(1, n):
        speed[k] = speed[k - 1] + np.clip(target[k] - speed[k - 1], -2.5 * dt, 2.0 * dt)
    return np.clip(gaussian_filter1d(speed, 0.4 / dt, mode='nearest'), 0.0, 15.0)


def _curvature_profile(rng: np.random.Generator, n: int, dt: float) -> NDArray[np.float64]:
    """Curvature (1/m): straights and turns with radius at least 12 m, smoothly blended."""
    kappa = np.empty(n)
    i = 0
    while i < n:
        length = int(rng.uniform(2.0, 7.0) / dt)
        kappa[slice(i, i + length)] = (
            0.0 if rng.random() < 0.5 else rng.uniform(-1.0, 1.0) / rng.uniform(12.0, 60.0)
        )
        i += length
    return gaussian_filter1d(kappa, 0.8 / dt, mode='nearest')


def procedural_trajectory(frames: int, seed: int = 0) -> Trajectory:
    """
    Return a car-like drive of ``frames`` images (10 Hz) sampled at 100 Hz.

    The camera sits level (no roll) and pitches with the road grade (up to about 3 %).
    """
    if frames < 2:
        raise XirvioError(f'a trajectory needs at least 2 frames, got {frames}')
    rng = np.random.default_rng(seed)
    n, dt = _samples(frames), 1.0 / IMU_RATE_HZ
    speed = _speed_profile(rng, n, dt)
    kappa = _curvature_profile(rng, n, dt)
    grade = gaussian_filter1d(
        rng.uniform(-0.03, 0.03, size=n // 400 + 2).repeat(400)[:n], 1.5 / dt, mode='nearest'
    )
    heading = np.concatenate([[0.0], np.cumsum(speed[:-1] * kappa[:-1] * dt)])
    pitch_up = np.arctan(grade)
    # Camera axes: yaw about up (-y), then pitch about x (nose up = forward towards -y).
    rot = (
        Rotation.from_rotvec(np.outer(-heading, [0.0, 1.0, 0.0])).as_matrix()
        @ Rotation.from_rotvec(np.outer(pitch_up, [1.0, 0.0, 0.0])).as_matrix()
    )
    forward = rot[:, :, 2]
    pos = np.concatenate(
        [np.zeros((1, 3)), np.cumsum(forward[:-1] * (speed[:-1] * dt)[:, None], axis=0)]
    )
    return Trajectory(np.arange(n, dtype=np.int64) * SAMPLE_NS, make_pose(rot, pos))


def trajectory_from_poses(poses_w_cam: NDArray[np.float64]) -> Trajectory:
    """Return a dense trajectory through KITTI frame poses ``[F, 4, 4]`` (10 Hz), kept exactly."""
    frames = poses_w_cam.shape[0]
    if frames < 2:
        raise XirvioError(f'a trajectory needs at least 2 poses, got {frames}')
    t_frames = np.arange(frames) * FRAME_EVERY
    t_dense = np.arange(_samples(frames))
    pos = CubicSpline(t_frames, poses_w_cam[:, :3, 3])(t_dense)
    rots = RotationSpline(t_frames, Rotation.from_matrix(poses_w_cam[:, :3, :3]))(
        t_dense
    ).as_matrix()
    dense = make_pose(rots, pos)
    dense[::FRAME_EVERY] = poses_w_cam
    return Trajectory(t_dense.astype(np.int64) * SAMPLE_NS, dense)
