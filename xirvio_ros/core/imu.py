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
The IMU maths every part shares: resampling, gyro integrals, strapdown, gravity.

Training, evaluation, the runtime, the model and the synthetic world all take these from here,
so that each sees the same K samples, the same mean rate and the same gravity.

Samples are ``[ax, ay, az, wx, wy, wz]``: specific force (m/s^2, gravity included: a level IMU
at rest reads ``az = +9.81``) and body rate (rad/s), in the IMU frame.

- Resampling: a step from frame time ``t0`` to ``t1`` gets K samples linearly interpolated at
  ``t0 + j (t1 - t0) / (K - 1)``, j = 0..K-1 (both ends included; neighbouring steps share the
  boundary sample).
- Gyro integrals: a step's rotation from its K samples (trapezoid: :func:`gyro_step_mean`,
  :func:`integrated_gyro`), or from raw samples between two times (:func:`gyro_rotation`).
- Strapdown (:func:`strapdown`): position, velocity and orientation from an initial state, one
  sample at a time, in a world frame whose gravity is :data:`GRAVITY_W` (KITTI's: y down).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
import torch
from torch import Tensor
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import so3_exp


#: An IMU gap longer than this marks a step degraded (training and runtime alike).
DEFAULT_MAX_IMU_GAP_NS = 50_000_000
GRAVITY_MPS2 = 9.81
#: Gravity in the world frame of KITTI poses (the first camera frame: y is down).
GRAVITY_W = np.array([0.0, GRAVITY_MPS2, 0.0])


def step_times_ns(t0_ns: int, t1_ns: int, k: int) -> NDArray[np.int64]:
    """Return the K sample times of the step ``[t0, t1]`` (int ns)."""
    j = np.arange(k, dtype=np.int64)
    return t0_ns + (t1_ns - t0_ns) * j // (k - 1)


def resample_step(
    t_ns: NDArray[np.int64], samples: NDArray[np.float64], t0_ns: int, t1_ns: int, k: int
) -> tuple[NDArray[np.float32], int]:
    """
    K samples ``[K, 6]`` on ``[t0, t1]``, and the longest gap (ns) the step spans.

    Parameters
    ----------
    t_ns
        ``[M]`` increasing IMU stamps (finite samples only).
    samples
        ``[M, 6]``.
    t0_ns
        The step's first frame time.
    t1_ns
        The step's second frame time.
    k
        Samples per step.

    Raises
    ------
        XirvioError: when the IMU does not cover ``[t0, t1]``.

    """
    if t_ns.size < 2 or t_ns[0] > t0_ns or t_ns[-1] < t1_ns:
        raise XirvioError(
            f'IMU does not cover the step {t0_ns}..{t1_ns} ns '
            f'(IMU spans {t_ns[0] if t_ns.size else "-"}..{t_ns[-1] if t_ns.size else "-"} ns)'
        )
    times = step_times_ns(t0_ns, t1_ns, k)
    lo = max(int(np.searchsorted(t_ns, t0_ns, side='right')) - 1, 0)
    hi = min(int(np.searchsorted(t_ns, t1_ns, side='left')) + 1, t_ns.size)
    t_sec = (t_ns[lo:hi] - t0_ns).astype(np.float64)
    x = (times - t0_ns).astype(np.float64)
    out = np.stack([np.interp(x, t_sec, samples[lo:hi, c]) for c in range(6)], axis=-1)
    gap = int(np.max(np.diff(t_ns[lo:hi]))) if hi - lo > 1 else 0
    return out.astype(np.float32), gap


def resample_steps(
    t_ns: NDArray[np.int64], samples: NDArray[np.float64], frame_t_ns: NDArray[np.int64], k: int
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """
    ``[N-1, K, 6]`` samples for every step between ``N`` frames, and each step's longest gap.

    Non-finite IMU rows (dropouts) are left out first, so that their neighbours bridge them.
    """
    ok = np.isfinite(samples).all(axis=1)
    t, s = t_ns[ok], samples[ok]
    steps = [
        resample_step(t, s, int(a), int(b), k)
        for a, b in zip(frame_t_ns[:-1], frame_t_ns[1:], strict=True)
    ]
    return np.stack([x for x, _ in steps]), np.array([g for _, g in steps], dtype=np.int64)


def gyro_step_mean(gyro: Tensor) -> Tensor:
    """
    Trapezoid mean rate of each step's K gyro samples: ``[..., K, 3]`` -> ``[..., 3]`` rad/s.

    Times the step's duration this is the step's integrated rotation. TorchScript compiles it
    into the model; numpy callers use :func:`gyro_step_mean_np`.
    """
    k = gyro.shape[-2]
    first = gyro.select(-2, 0)
    last = gyro.select(-2, k - 1)
    return (gyro.sum(dim=-2) - 0.5 * (first + last)) / float(k - 1)


def gyro_step_mean_np(gyro: NDArray[np.floating]) -> NDArray[np.float64]:
    """:func:`gyro_step_mean` of a numpy ``[..., K, 3]`` array, in float64."""
    return gyro_step_mean(torch.from_numpy(np.asarray(gyro, np.float64))).numpy()


def integrated_gyro(imu: NDArray[np.floating], t_ns: NDArray[np.int64]) -> NDArray[np.float64]:
    """
    Return each step's gyro integral, ``[N-1, 3]`` rad in the IMU's axes.

    ``imu`` ``[N-1, K, 6]`` holds the steps' resampled IMU and ``t_ns`` ``[N]`` the frame
    times: the trapezoid mean rate (:func:`gyro_step_mean`) times the step's duration.
    """
    gyro = imu[..., 3:].astype(np.float64)  # [N-1, K, 3], IMU axes
    dt = np.diff(t_ns.astype(np.float64) * 1e-9)[: gyro.shape[0]]
    return gyro_step_mean_np(gyro) * dt[:, None]


def gyro_rotation(
    t_ns: NDArray[np.int64], samples: NDArray[np.float64], t0_ns: int, t1_ns: int
) -> NDArray[np.float64]:
    """
    Return the rotation ``[3, 3]`` of the IMU frame from ``t0`` to ``t1`` by the gyro.

    ``t_ns`` ``[M]`` (increasing) and ``samples`` ``[M, 6]`` must cover ``[t0, t1]``; each
    interval between samples (clipped to ``[t0, t1]``) turns at the mean of its two rates.
    """
    lo = max(int(np.searchsorted(t_ns, t0_ns, side='right')) - 1, 0)
    hi = min(int(np.searchsorted(t_ns, t1_ns, side='left')) + 1, t_ns.size)
    t = np.clip(t_ns[lo:hi], t0_ns, t1_ns)
    w = 0.5 * (samples[lo:hi][1:, 3:] + samples[lo:hi][:-1, 3:])
    rot = np.eye(3)
    for wi, dt in zip(w, np.diff(t) * 1e-9, strict=True):
        rot = rot @ so3_exp(wi * dt)
    return rot


def strapdown(
    t_w_imu: NDArray[np.float64],
    vel_w_mps: NDArray[np.float64],
    samples: NDArray[np.float64],
    dt_s: NDArray[np.float64],
    gravity_w_mps2: NDArray[np.float64] = GRAVITY_W,
) -> NDArray[np.float64]:
    """
    Integrate IMU samples from an initial pose and velocity: ``T_w_imu`` after each sample.

    Parameters
    ----------
    t_w_imu
        ``[4, 4]`` the IMU's initial pose in the world frame.
    vel_w_mps
        ``[3]`` its initial velocity in the world frame.
    samples
        ``[N, 6]`` finite IMU samples; sample ``j`` holds over the interval ``dt_s[j]``.
    dt_s
        ``[N]`` the intervals.
    gravity_w_mps2
        ``[3]`` gravity in the world frame.

    Returns
    -------
    ``[N + 1, 4, 4]``: the initial pose, then the pose after each sample (constant
    acceleration over an interval for the position, then the rotation by the rate).

    """
    rot = np.array(t_w_imu[:3, :3], dtype=np.float64)
    pos = np.array(t_w_imu[:3, 3], dtype=np.float64)
    vel = np.array(vel_w_mps, dtype=np.float64)
    out = np.tile(np.eye(4), (samples.shape[0] + 1, 1, 1))
    out[0] = t_w_imu
    for j, (f, dt) in enumerate(zip(samples, dt_s, strict=True)):
        acc = rot @ f[:3] + gravity_w_mps2
        pos = pos + vel * dt + 0.5 * acc * dt * dt
        vel = vel + acc * dt
        rot = rot @ so3_exp(f[3:] * dt)
        out[j + 1, :3, :3], out[j + 1, :3, 3] = rot, pos
    return out
