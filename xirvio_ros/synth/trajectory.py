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
  or, with ``motion='handheld'``, a walk with a camera in the hand: 0.4-1.4 m/s, turns of radius
  1.2-5 m, turns in place and pauses, the camera bobbing up and down with the steps and swaying
  in pitch and roll (:func:`handheld_path`);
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
#: The procedural paths: ``car`` (KITTI-like driving, the default) and ``handheld`` (walking).
MOTIONS = ('car', 'handheld')
#: A walk's speeds [m/s] and turn radii [m] (the smallest while moving faster than 0.3 m/s).
WALK_SPEED_MPS = (0.4, 1.4)
WALK_RADIUS_M = (1.2, 5.0)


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
    frames: int,
    seed: int = 0,
    camera_hz: float = CAMERA_HZ,
    span_ns: int | None = None,
    motion: str = 'car',
) -> Trajectory:
    """
    Return a procedural path of ``frames`` images at ``camera_hz`` sampled at 100 Hz.

    The path lasts ``span_ns`` (default: up to the last image), rounded up to the 10 ms grid; the
    seed and that length fix it, whatever the camera rate. ``motion`` is ``car`` (a drive: the
    camera sits level, no roll, and pitches with the road grade, up to about 3 %) or
    ``handheld`` (a walk, :func:`handheld_path`).
    """
    if frames < 2:
        raise XirvioError(f'a trajectory needs at least 2 frames, got {frames}')
    if motion not in MOTIONS:
        raise XirvioError(f'motion {motion!r}: expected one of {", ".join(MOTIONS)}')
    frame_t = camera_t_ns(frames, camera_hz)
    n = _grid_samples(int(frame_t[-1]) if span_ns is None else span_ns, SAMPLE_NS)
    rng = np.random.default_rng(seed)
    rot, pos = (_car_path if motion == 'car' else handheld_path)(rng, n, 1.0 / IMU_RATE_HZ)
    return Trajectory(np.arange(n, dtype=np.int64) * SAMPLE_NS, make_pose(rot, pos), frame_t)


def _car_path(
    rng: np.random.Generator, n: int, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``[n, 3, 3]`` camera rotations and ``[n, 3]`` positions of a car-like drive."""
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
    return rot, pos


def _turn_sign(rng: np.random.Generator, heading_rad: float) -> float:
    """+1 (left) or -1 (right), more often back towards the walk's first direction."""
    return 1.0 if rng.random() < 0.5 - 0.48 * math.tanh(heading_rad / (math.pi / 4)) else -1.0


def _walk_targets(
    rng: np.random.Generator, n: int, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """
    Piecewise-constant speed [m/s], curvature [1/m] and turn-in-place rate [rad/s] targets.

    Pieces of walking straight, walking a turn (radius in ``WALK_RADIUS_M``, 30-90 deg),
    turning in place (45-120 deg at 0.5-1.2 rad/s, standing 1.5 s before and after) and
    standing; the turns lean back towards the first direction, so the walk goes somewhere.
    """
    speed, kappa, spin = np.zeros(n), np.zeros(n), np.zeros(n)
    heading, i = 0.0, 0
    while i < n:
        kind = rng.random() if i > 0 else 0.0  # a walk starts walking
        if kind < 0.35:  # straight
            length = int(rng.uniform(2.0, 6.0) / dt)
            speed[slice(i, i + length)] = rng.uniform(*WALK_SPEED_MPS)
        elif kind < 0.75:  # a turn while walking
            v, radius = rng.uniform(0.5, WALK_SPEED_MPS[1]), rng.uniform(*WALK_RADIUS_M)
            sign, angle = _turn_sign(rng, heading), np.deg2rad(rng.uniform(30.0, 90.0))
            length = int(np.clip(angle * radius / v, 1.5, 10.0) / dt)
            piece = slice(i, i + length)
            speed[piece], kappa[piece] = v, sign / radius
            heading += sign * v / radius * length * dt
        elif kind < 0.9:  # a turn in place
            rate, sign = rng.uniform(0.5, 1.2), _turn_sign(rng, heading)
            turning = int(np.deg2rad(rng.uniform(45.0, 120.0)) / rate / dt)
            pad = int(1.5 / dt)
            length = turning + 2 * pad
            spin[slice(i + pad, i + pad + turning)] = sign * rate
            heading += sign * rate * turning * dt
        else:  # standing
            length = int(rng.uniform(1.0, 3.0) / dt)
        i += length
    return speed, kappa, spin


def _sway(
    rng: np.random.Generator, n: int, dt: float, amplitude: float, sigma_s: float
) -> NDArray[np.float64]:
    """Return a slow, smooth wander within about ``amplitude`` (held values, smoothed)."""
    hold = int(1.0 / dt)
    held = rng.uniform(-amplitude, amplitude, size=n // hold + 2).repeat(hold)[:n]
    return gaussian_filter1d(held, sigma_s / dt, mode='nearest')


def handheld_path(
    rng: np.random.Generator, n: int, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    ``[n, 3, 3]`` camera rotations and ``[n, 3]`` positions of a walk with a handheld camera.

    Speed, curvature and turn-in-place targets (:func:`_walk_targets`) are smoothed (walking
    accelerations within 1 m/s^2, then a 0.3 s Gaussian; curvature over 0.5 s), so the path
    is smooth to the second derivative and the IMU well defined. A turn in place turns only
    while the walker all but stands (its rate fades as ``exp(-(v / 0.1 m/s)^2)``), so every
    turn at walking speed keeps its radius of 1.2 m or more. With the steps (1.6-2.0 Hz) the
    camera bobs up and down by up to 1.2 cm and sways 1 deg in pitch and 1.5 deg in roll (both
    growing with the speed), and it looks slowly about by a few degrees in pitch and roll.
    """
    target, kappa_t, spin_t = _walk_targets(rng, n, dt)
    speed = np.empty(n)
    speed[0] = target[0]
    for k in range(1, n):
        speed[k] = speed[k - 1] + np.clip(target[k] - speed[k - 1], -1.0 * dt, 1.0 * dt)
    speed = np.clip(gaussian_filter1d(speed, 0.3 / dt, mode='nearest'), 0.0, None)
    kappa = gaussian_filter1d(kappa_t, 0.5 / dt, mode='nearest')
    spin = gaussian_filter1d(spin_t, 0.3 / dt, mode='nearest') * np.exp(-((speed / 0.1) ** 2))
    yaw_rate = speed * kappa + spin
    heading = np.concatenate([[0.0], np.cumsum(yaw_rate[:-1] * dt)])
    step_phase = np.cumsum(2.0 * np.pi * (1.6 + 0.3 * speed) * dt)  # steps: 1.6-2.0 Hz
    gait = speed / WALK_SPEED_MPS[1]
    bob_up = 0.012 * gait * np.sin(step_phase)
    pitch = np.deg2rad(1.0 * gait * np.sin(step_phase + 0.6) + _sway(rng, n, dt, 4.0, 1.0))
    roll = np.deg2rad(1.5 * gait * np.sin(0.5 * step_phase) + _sway(rng, n, dt, 2.0, 1.0))
    # Camera axes: yaw about up (-y), pitch about x (nose up), roll about the optical axis z.
    yaw = Rotation.from_rotvec(np.outer(-heading, [0.0, 1.0, 0.0])).as_matrix()
    rot = (
        yaw
        @ Rotation.from_rotvec(np.outer(pitch, [1.0, 0.0, 0.0])).as_matrix()
        @ Rotation.from_rotvec(np.outer(roll, [0.0, 0.0, 1.0])).as_matrix()
    )
    forward = yaw[:, :, 2]  # the walker's, level: the camera's sway does not steer the walk
    pos = np.concatenate(
        [np.zeros((1, 3)), np.cumsum(forward[:-1] * (speed[:-1] * dt)[:, None], axis=0)]
    )
    pos[:, 1] -= bob_up  # up is -y
    return rot, pos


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
