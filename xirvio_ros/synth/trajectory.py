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
Images are taken at a camera rate of 1-60 Hz (default 10 Hz, every ``FRAME_EVERY``-th sample),
frame ``k`` at ``round(k * 1e9 / camera_hz)`` ns (:func:`camera_t_ns`). The dense path depends on
its length only, never on the camera rate, so one drive can be rendered at any rate with the same
IMU. A frame stamp between two samples (15 or 30 Hz) takes its pose from a cubic spline of the
dense positions and a rotation spline of the orientations: the same curves whose derivatives the
IMU reads (:func:`xirvio_ros.synth.imu.imu_motion`), so images, ground truth and IMU agree. Two
sources:

- :func:`procedural_trajectory`: a car-like drive with speeds 0-15 m/s, turns of bounded
  curvature, stops and gentle slopes, smooth to the second derivative (so the IMU is well defined);
- :func:`trajectory_from_poses`: any KITTI pose file (10 Hz), made dense with a cubic spline for
  the positions and a rotation spline for the orientations.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import math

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
#: The default camera rate (every ``FRAME_EVERY``-th sample), and the range of ``camera_hz``.
CAMERA_HZ = IMU_RATE_HZ / FRAME_EVERY
CAMERA_HZ_RANGE = (1.0, 60.0)
#: KITTI pose files are at 10 Hz: one pose every ``FRAME_EVERY`` samples.
POSE_FILE_NS = FRAME_EVERY * SAMPLE_NS


def camera_t_ns(frames: int, camera_hz: float = CAMERA_HZ) -> NDArray[np.int64]:
    """``[frames]`` image stamps from the start: ``round(k * 1e9 / camera_hz)``."""
    lo, hi = CAMERA_HZ_RANGE
    if not lo <= camera_hz <= hi:
        raise XirvioError(f'camera rate {camera_hz:g} Hz: expected {lo:g} to {hi:g} Hz')
    return np.round(np.arange(frames) * (1e9 / camera_hz)).astype(np.int64)


def frames_in(span_ns: int, camera_hz: float = CAMERA_HZ) -> int:
    """Return how many images at ``camera_hz`` a drive of ``span_ns`` holds (the first at 0)."""
    candidates = camera_t_ns(math.floor(span_ns * camera_hz / 1e9) + 2, camera_hz)
    return int((candidates <= span_ns).sum())


def _grid_samples(span_ns: int, step_ns: int) -> int:
    """Return the samples of a grid of ``step_ns`` from 0 that reaches ``span_ns``."""
    return -(-span_ns // step_ns) + 1


@dataclass(frozen=True)
class Trajectory:
    """
    A dense camera trajectory.

    Attributes
    ----------
        t_ns: ``[N]`` int64 sample times from the start (every 10 ms).
        poses_w_cam: ``[N, 4, 4]`` camera poses in the world frame.
        frame_t_ns: ``[F]`` int64 image stamps from the start, inside ``t_ns[0]..t_ns[-1]``.

    """

    t_ns: NDArray[np.int64]
    poses_w_cam: NDArray[np.float64]
    frame_t_ns: NDArray[np.int64]

    def __post_init__(self) -> None:
        """Refuse image stamps outside the samples."""
        t = self.frame_t_ns
        if t.size and (t[0] < self.t_ns[0] or t[-1] > self.t_ns[-1]):
            raise XirvioError(
                f'image stamps {t[0]}..{t[-1]} ns lie outside the samples of the trajectory '
                f'{self.t_ns[0]}..{self.t_ns[-1]} ns'
            )

    @cached_property
    def frame_poses(self) -> NDArray[np.float64]:
        """``[F, 4, 4]`` poses at the image stamps (a sample's own pose where one sits there)."""
        return poses_at(self, self.frame_t_ns)

    @property
    def frames(self) -> int:
        """Return the number of image frames."""
        return int(self.frame_t_ns.size)


def poses_at(traj: Trajectory, t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
    """
    ``[M, 4, 4]`` camera poses at ``t_ns`` inside the samples.

    A stamp on a sample takes that sample's pose exactly; a stamp between samples takes the cubic
    spline of the positions and the rotation spline of the orientations through all samples.
    """
    idx = np.searchsorted(traj.t_ns, t_ns)
    on = (idx < traj.t_ns.size) & (traj.t_ns[np.minimum(idx, traj.t_ns.size - 1)] == t_ns)
    out = traj.poses_w_cam[np.minimum(idx, traj.t_ns.size - 1)].copy()
    if not on.all():
        t_s, between = traj.t_ns * 1e-9, t_ns[~on] * 1e-9
        pos = CubicSpline(t_s, traj.poses_w_cam[:, :3, 3])(between)
        rot = RotationSpline(t_s, Rotation.from_matrix(traj.poses_w_cam[:, :3, :3]))(between)
        out[~on] = make_pose(rot.as_matrix(), pos)
    return out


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


def procedural_trajectory(
    frames: int, seed: int = 0, camera_hz: float = CAMERA_HZ, span_ns: int | None = None
) -> Trajectory:
    """
    Return a car-like drive of ``frames`` images at ``camera_hz`` sampled at 100 Hz.

    The path lasts ``span_ns`` (default: up to the last image), rounded up to the 10 ms grid; the
    seed and that length fix it, whatever the camera rate. The camera sits level (no roll) and
    pitches with the road grade (up to about 3 %).
    """
    if frames < 2:
        raise XirvioError(f'a trajectory needs at least 2 frames, got {frames}')
    frame_t = camera_t_ns(frames, camera_hz)
    n = _grid_samples(int(frame_t[-1]) if span_ns is None else span_ns, SAMPLE_NS)
    rng = np.random.default_rng(seed)
    dt = 1.0 / IMU_RATE_HZ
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
    return Trajectory(np.arange(n, dtype=np.int64) * SAMPLE_NS, make_pose(rot, pos), frame_t)


def poses_covering(frames: int, camera_hz: float = CAMERA_HZ, span_ns: int | None = None) -> int:
    """Return how many poses of a 10 Hz pose file cover ``frames`` images at ``camera_hz``."""
    last = int(camera_t_ns(frames, camera_hz)[-1]) if span_ns is None else span_ns
    return _grid_samples(last, POSE_FILE_NS)


def trajectory_from_poses(
    poses_w_cam: NDArray[np.float64], frame_t_ns: NDArray[np.int64] | None = None
) -> Trajectory:
    """
    Return a dense trajectory through KITTI frame poses ``[F, 4, 4]`` (10 Hz), kept exactly.

    The images sit at ``frame_t_ns`` (default: at the poses).
    """
    frames = poses_w_cam.shape[0]
    if frames < 2:
        raise XirvioError(f'a trajectory needs at least 2 poses, got {frames}')
    t_frames = np.arange(frames) * FRAME_EVERY
    t_dense = np.arange((frames - 1) * FRAME_EVERY + 1)
    pos = CubicSpline(t_frames, poses_w_cam[:, :3, 3])(t_dense)
    rots = RotationSpline(t_frames, Rotation.from_matrix(poses_w_cam[:, :3, :3]))(
        t_dense
    ).as_matrix()
    dense = make_pose(rots, pos)
    dense[::FRAME_EVERY] = poses_w_cam
    t_ns = t_dense.astype(np.int64) * SAMPLE_NS
    return Trajectory(t_ns, dense, t_ns[::FRAME_EVERY] if frame_t_ns is None else frame_t_ns)
