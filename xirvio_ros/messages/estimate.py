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
What the node publishes, built from runtime estimates by message field names.

Every builder takes a :class:`MessageTypes` (the message classes to instantiate), so the same
code fills rclpy messages in ``vio_node`` and ``rosbags`` Jazzy messages in ``xirvio replay``
and in the tests (which round-trip them through CDR). Also here: parameter validation and the
diagnostics summary, pure functions the node calls.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from xirvio_ros.geometry import quat_xyzw_from_matrix
from xirvio_ros.names import MODALITIES
from xirvio_ros.runtime.estimator import Estimate
from xirvio_ros.runtime.worker import RuntimeStats


@dataclass(frozen=True)
class MessageTypes:
    """Message classes by short name."""

    Header: Any
    Time: Any
    Odometry: Any
    PoseWithCovariance: Any
    Pose: Any
    Point: Any
    Quaternion: Any
    TwistWithCovariance: Any
    Twist: Any
    Vector3: Any
    Vector3Stamped: Any
    TransformStamped: Any
    Transform: Any


def rosbags_types() -> MessageTypes:
    """Return the Jazzy classes of the ``rosbags`` type store."""
    from xirvio_ros.messages.build import TYPESTORE

    t = TYPESTORE.types
    g = 'geometry_msgs/msg/'
    return MessageTypes(
        t['std_msgs/msg/Header'], t['builtin_interfaces/msg/Time'], t['nav_msgs/msg/Odometry'],
        t[g + 'PoseWithCovariance'], t[g + 'Pose'], t[g + 'Point'], t[g + 'Quaternion'],
        t[g + 'TwistWithCovariance'], t[g + 'Twist'], t[g + 'Vector3'], t[g + 'Vector3Stamped'],
        t[g + 'TransformStamped'], t[g + 'Transform'],
    )  # fmt: skip


def _header(types: MessageTypes, t_ns: int, frame_id: str) -> Any:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return types.Header(stamp=types.Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def _vec(types: MessageTypes, v: Any) -> Any:
    x, y, z = (float(c) for c in np.asarray(v, dtype=np.float64).reshape(3))
    return types.Vector3(x=x, y=y, z=z)


def _quat(types: MessageTypes, rot: np.ndarray) -> Any:
    x, y, z, w = (float(c) for c in quat_xyzw_from_matrix(rot))
    return types.Quaternion(x=x, y=y, z=z, w=w)


def odometry_msg(types: MessageTypes, est: Estimate, odom_frame: str, base_frame: str) -> Any:
    """
    Build ``nav_msgs/Odometry``: pose in ``odom_frame``, twist in ``base_frame``, covariances.

    The pose covariance is over (x, y, z, rot x, rot y, rot z): the position error in
    ``odom_frame`` and a small rotation about its axes; the twist covariance is in
    ``base_frame`` (see :mod:`~xirvio_ros.runtime.integrator`).
    """
    p = est.pose
    pose = types.Pose(
        position=types.Point(x=float(p[0, 3]), y=float(p[1, 3]), z=float(p[2, 3])),
        orientation=_quat(types, p[:3, :3]),
    )
    twist = types.Twist(linear=_vec(types, est.twist[:3]), angular=_vec(types, est.twist[3:]))
    return types.Odometry(
        header=_header(types, est.t_ns, odom_frame),
        child_frame_id=base_frame,
        pose=types.PoseWithCovariance(
            pose=pose, covariance=np.asarray(est.pose_cov, np.float64).reshape(36).copy()
        ),
        twist=types.TwistWithCovariance(
            twist=twist, covariance=np.asarray(est.twist_cov, np.float64).reshape(36).copy()
        ),
    )


def weights_msg(types: MessageTypes, est: Estimate, base_frame: str) -> Any:
    """``geometry_msgs/Vector3Stamped``: x flow, y imu_rotation, z imu_translation."""
    return types.Vector3Stamped(
        header=_header(types, est.t_ns, base_frame), vector=_vec(types, est.weights)
    )


def transform_msg(types: MessageTypes, est: Estimate, odom_frame: str, base_frame: str) -> Any:
    """``geometry_msgs/TransformStamped`` ``odom_frame`` -> ``base_frame``."""
    p = est.pose
    return types.TransformStamped(
        header=_header(types, est.t_ns, odom_frame),
        child_frame_id=base_frame,
        transform=types.Transform(
            translation=_vec(types, p[:3, 3]), rotation=_quat(types, p[:3, :3])
        ),
    )


#: Parameters that can change at run time, with their valid ranges.
RUNTIME_RANGES = {'iterations': (1, 64), 'mc_samples': (1, 64)}


def validate_parameter(name: str, value: Any) -> str | None:
    """None when ``value`` is acceptable for ``name``, else the reason it is not."""
    if name in RUNTIME_RANGES:
        lo, hi = RUNTIME_RANGES[name]
        if isinstance(value, bool) or not isinstance(value, int):
            return f'{name} must be an integer in [{lo}, {hi}], got {value!r}'
        if not lo <= value <= hi:
            return f'{name} must be in [{lo}, {hi}], got {value}'
        return None
    if name == 'device':
        return None if value in ('auto', 'cpu', 'cuda') else 'device must be auto, cpu or cuda'
    if name == 'max_imu_gap':
        ok = isinstance(value, float | int) and not isinstance(value, bool) and 0 < value <= 1.0
        return None if ok else f'max_imu_gap must be in (0, 1] seconds, got {value!r}'
    if name == 'extrinsic':
        ok = (
            isinstance(value, list | tuple)
            and len(value) in (1, 7)
            and all(isinstance(v, float | int) and math.isfinite(v) for v in value)
        )
        return None if ok else 'extrinsic must be [0.0] (from TF) or [x, y, z, qx, qy, qz, qw]'
    return None


#: A modality whose weight falls below this is reported as collapsed (WARN).
WEIGHT_FLOOR = 0.05
#: No estimate for this long while images arrive, or no input at all: WARN.
STALE_S = 2.0


def diagnostics_summary(
    stats: RuntimeStats, since_estimate_s: float, since_input_s: float
) -> tuple[str, str, dict[str, str]]:
    """``(level, message, values)`` for ``/diagnostics``; level is ``OK`` or ``WARN``."""
    problems = []
    if since_input_s > STALE_S:
        problems.append(f'no input for {since_input_s:.1f} s')
    elif since_estimate_s > STALE_S:
        problems.append(f'no estimate for {since_estimate_s:.1f} s')
    collapsed = [m for m, w in zip(MODALITIES, stats.weights, strict=True) if w < WEIGHT_FLOOR]
    if collapsed:
        problems.append('weight collapsed: ' + ', '.join(collapsed))
    if stats.errors:
        problems.append(f'{stats.errors} processing errors (last: {stats.last_error})')
    if stats.late_images:
        problems.append(
            f'{stats.late_images} late images dropped (stamps went back by less than 1 s)'
        )
    if stats.nonfinite_estimates:
        problems.append(f'{stats.nonfinite_estimates} non-finite estimates (not published)')
    problems += list(stats.warnings)
    values = {
        'image rate [Hz]': f'{stats.image_rate_hz:.1f}',
        'estimate rate [Hz]': f'{stats.estimate_rate_hz:.1f}',
        'latency [ms]': f'{stats.latency_ms:.1f}',
        'flow [ms]': f'{stats.flow_ms:.1f}',
        'inference [ms]': f'{stats.infer_ms:.1f}',
        'dropped frames': str(stats.dropped_frames),
        'skipped inferences': str(stats.skipped_inferences),
        'bridged steps': str(stats.bridged_steps),
        'window restarts': str(stats.window_restarts),
        'non-finite estimates': str(stats.nonfinite_estimates),
        'frame interval [s]': f'{stats.frame_interval_s:.3f}',
        'trained frame interval [s]': f'{stats.trained_frame_interval_s:.3f}',
        'degraded steps': str(stats.degraded_steps),
        'resets': str(stats.resets),
        'late or duplicate messages': str(
            stats.late_images + stats.duplicate_images + stats.late_imu + stats.duplicate_imu
        ),
        'invalid IMU samples': str(stats.invalid_imu),
        'iterations': str(stats.iterations),
        'mc_samples': str(stats.mc_samples),
    }
    values.update(
        {f'weight {m}': f'{w:.3f}' for m, w in zip(MODALITIES, stats.weights, strict=True)}
    )
    if problems:
        return 'WARN', '; '.join(problems), values
    return 'OK', f'{stats.estimate_rate_hz:.1f} Hz, {stats.latency_ms:.0f} ms', values
