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
rosbag2 messages for ROS 2 Jazzy, built with the ``rosbags`` type store.

Every message is built from numpy arrays and integer nanosecond stamps and serialised to CDR with
the Jazzy type store (``Stores.ROS2_JAZZY``; never ``LATEST``, which is a later distribution).

Conventions (REP-103, REP-105, REP-145):

- Stamps: ``t_ns`` integer UTC nanoseconds, split into ``sec`` and ``nanosec``.
- Poses: ``[4, 4]`` transforms ``T_parent_child`` (they map child points into the parent frame).
- Orientation in ``sensor_msgs/Imu`` is the IMU frame in an east-north-up frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as _QosTime
from rosbags.typesys import get_typestore, Stores
from xirvio_ros.errors import XirvioError
from xirvio_ros.geometry import (
    make_pose,
    matrix_from_quat_xyzw,
    quat_xyzw_from_matrix,
    se3_inverse,
    se3_log,
)
from xirvio_ros.messages.convert import stamp_ns  # noqa: F401  (one definition, used by both)


TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_T = TYPESTORE.types

IMAGE = 'sensor_msgs/msg/Image'
CAMERA_INFO = 'sensor_msgs/msg/CameraInfo'
IMU = 'sensor_msgs/msg/Imu'
ODOMETRY = 'nav_msgs/msg/Odometry'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
VECTOR3_STAMPED = 'geometry_msgs/msg/Vector3Stamped'

_INFINITE = _QosTime(0x7FFFFFFF, 0xFFFFFFFF)
_ZERO = _QosTime(0, 0)


def _qos(depth: int, durability: QosDurability) -> Qos:
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE,
        durability,
        _INFINITE,
        _INFINITE,
        QosLiveliness.AUTOMATIC,
        _INFINITE,
        False,
    )


#: What a stock ``rclpy`` publisher offers (reliable, volatile, depth 10): sensor topics.
QOS_DEFAULT = _qos(10, QosDurability.VOLATILE)
#: What ``tf2_ros.StaticTransformBroadcaster`` offers: ``ros2 bag play`` then serves the static
#: transforms to subscribers that join late.
QOS_TF_STATIC = _qos(1, QosDurability.TRANSIENT_LOCAL)

#: The one encoding per channel count that the converter writes.
ENCODING_FOR_CHANNELS = {1: 'mono8', 3: 'rgb8'}


def serialize(msg: Any, msgtype: str) -> memoryview:
    """CDR bytes of ``msg`` (a message of the Jazzy type store)."""
    return TYPESTORE.serialize_cdr(msg, msgtype)


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """Return the message of type ``msgtype`` in CDR ``data``."""
    return TYPESTORE.deserialize_cdr(data, msgtype)


def header(t_ns: int, frame_id: str) -> Any:
    """Return a ``std_msgs/Header`` at ``t_ns`` (UTC ns, >= 0) in ``frame_id``."""
    if t_ns < 0:
        raise XirvioError(f'stamp {t_ns} ns is before 1970; ROS times cannot be negative')
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return _T['std_msgs/msg/Header'](
        stamp=_T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame_id
    )


def image(t_ns: int, frame_id: str, pixels: NDArray[np.uint8]) -> Any:
    """Return a ``sensor_msgs/Image``: ``[H, W]`` uint8 as mono8, ``[H, W, 3]`` RGB as rgb8."""
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    if pixels.dtype != np.uint8 or channels not in ENCODING_FOR_CHANNELS:
        raise XirvioError(
            f'image of shape {pixels.shape} and type {pixels.dtype}: expected uint8 [H, W] '
            'or [H, W, 3]'
        )
    height, width = pixels.shape[:2]
    return _T[IMAGE](
        header=header(t_ns, frame_id),
        height=height,
        width=width,
        encoding=ENCODING_FOR_CHANNELS[channels],
        is_bigendian=0,
        step=width * channels,
        data=np.ascontiguousarray(pixels).reshape(-1),
    )


def camera_info(t_ns: int, frame_id: str, size_hw: tuple[int, int], projection: ArrayLike) -> Any:
    """
    Return a ``sensor_msgs/CameraInfo`` of a rectified monocular camera.

    Parameters
    ----------
    t_ns
        Stamp (the image's).
    frame_id
        The camera's optical frame.
    size_hw
        Image height and width.
    projection
        ``[3, 4]`` rectified projection; ``K`` is its left 3x3, ``R`` identity (the
        images are already rectified), distortion zero (plumb_bob). The monocular convention
        ``Tx = Ty = 0`` holds: each camera has its own frame in TF.

    """
    p = np.asarray(projection, dtype=np.float64).reshape(3, 4).copy()
    p[:, 3] = 0.0
    return _T[CAMERA_INFO](
        header=header(t_ns, frame_id),
        height=size_hw[0],
        width=size_hw[1],
        distortion_model='plumb_bob',
        d=np.zeros(5),
        k=p[:, :3].reshape(-1).copy(),
        r=np.eye(3).reshape(-1),
        p=p.reshape(-1),
        binning_x=0,
        binning_y=0,
        roi=_T['sensor_msgs/msg/RegionOfInterest'](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def _vector3(v: ArrayLike) -> Any:
    x, y, z = (float(c) for c in np.asarray(v, dtype=np.float64).reshape(3))
    return _T['geometry_msgs/msg/Vector3'](x=x, y=y, z=z)


def _quaternion(quat_xyzw: ArrayLike) -> Any:
    x, y, z, w = (float(c) for c in np.asarray(quat_xyzw, dtype=np.float64).reshape(4))
    return _T['geometry_msgs/msg/Quaternion'](x=x, y=y, z=z, w=w)


def _diag9(std: ArrayLike) -> NDArray[np.float64]:
    return np.diag(np.square(np.asarray(std, dtype=np.float64))).reshape(-1)


@dataclass(frozen=True)
class ImuStd:
    """
    One-sigma IMU figures written as diagonal covariances (radians, m/s^2, rad/s).

    The defaults are this project's choice for KITTI's OXTS RT3003, of the order its
    documentation gives: roll and pitch 0.03 deg, heading 0.1 deg, accelerometer 0.05 m/s^2,
    gyroscope 0.1 deg/s (noise and bias together over a drive). They describe the data source
    roughly, not a calibration; consumers that need better figures should estimate them.
    """

    orientation_rad: tuple[float, float, float] = (
        float(np.deg2rad(0.03)),
        float(np.deg2rad(0.03)),
        float(np.deg2rad(0.1)),
    )
    accel_m_s2: float = 0.05
    gyro_rad_s: float = float(np.deg2rad(0.1))


def imu(
    t_ns: int,
    frame_id: str,
    sample: ArrayLike,
    quat_enu_imu_xyzw: ArrayLike | None,
    std: ImuStd = ImuStd(),
) -> Any:
    """
    Return a ``sensor_msgs/Imu``.

    Parameters
    ----------
    t_ns
        Stamp.
    frame_id
        The IMU frame (x forward, y left, z up).
    sample
        ``[ax, ay, az, wx, wy, wz]`` in m/s^2 (gravity included) and rad/s.
    quat_enu_imu_xyzw
        Orientation of the IMU in east-north-up, or None when the
        source has none (then ``orientation_covariance[0] = -1``, as the message defines).
    std
        One-sigma figures that become the diagonal covariances.

    """
    s = np.asarray(sample, dtype=np.float64).reshape(6)
    if quat_enu_imu_xyzw is None:
        quat = np.array([0.0, 0.0, 0.0, 1.0])
        ori_cov = np.zeros(9)
        ori_cov[0] = -1.0
    else:
        quat = quat_enu_imu_xyzw
        ori_cov = _diag9(std.orientation_rad)
    return _T[IMU](
        header=header(t_ns, frame_id),
        orientation=_quaternion(quat),
        orientation_covariance=ori_cov,
        angular_velocity=_vector3(s[3:]),
        angular_velocity_covariance=_diag9([std.gyro_rad_s] * 3),
        linear_acceleration=_vector3(s[:3]),
        linear_acceleration_covariance=_diag9([std.accel_m_s2] * 3),
    )


def _pose(t_parent_child: NDArray[np.float64], quat_xyzw: ArrayLike | None = None) -> Any:
    return _T['geometry_msgs/msg/Pose'](
        position=_T['geometry_msgs/msg/Point'](
            x=float(t_parent_child[0, 3]),
            y=float(t_parent_child[1, 3]),
            z=float(t_parent_child[2, 3]),
        ),
        orientation=_quaternion(
            quat_xyzw_from_matrix(t_parent_child[:3, :3]) if quat_xyzw is None else quat_xyzw
        ),
    )


def body_twist(
    t_odom_prev: NDArray[np.float64], t_odom_curr: NDArray[np.float64], dt_s: float
) -> NDArray[np.float64]:
    """``[vx, vy, vz, wx, wy, wz]`` in the body frame: the constant twist from prev to curr."""
    if dt_s <= 0.0:
        raise XirvioError(f'twist over {dt_s} s: the interval must be positive')
    return se3_log(se3_inverse(t_odom_prev) @ t_odom_curr) / dt_s


def odometry(
    t_ns: int,
    frame_id: str,
    child_frame_id: str,
    t_odom_base: NDArray[np.float64],
    twist_base: ArrayLike,
    pose_cov: ArrayLike | None = None,
    twist_cov: ArrayLike | None = None,
    quat_xyzw: ArrayLike | None = None,
) -> Any:
    """
    Return a ``nav_msgs/Odometry``: pose of ``child_frame_id`` in ``frame_id``, twist in the child.

    Parameters
    ----------
    t_ns
        Stamp.
    frame_id
        Odometry frame (``odom``).
    child_frame_id
        Body frame (``base_link``).
    t_odom_base
        ``[4, 4]`` body pose in the odometry frame.
    twist_base
        ``[vx, vy, vz, wx, wy, wz]`` (m/s, rad/s) in the body frame.
    pose_cov
        ``[6, 6]`` over (x, y, z, rot x, rot y, rot z); zeros when None.
    twist_cov
        ``[6, 6]``; zeros when None.
    quat_xyzw
        The orientation of ``t_odom_base`` when already known (saves converting it).

    """
    tw = np.asarray(twist_base, dtype=np.float64).reshape(6)
    pc = np.zeros(36) if pose_cov is None else np.asarray(pose_cov, dtype=np.float64).reshape(36)
    tc = np.zeros(36) if twist_cov is None else np.asarray(twist_cov, dtype=np.float64).reshape(36)
    return _T[ODOMETRY](
        header=header(t_ns, frame_id),
        child_frame_id=child_frame_id,
        pose=_T['geometry_msgs/msg/PoseWithCovariance'](
            pose=_pose(t_odom_base, quat_xyzw), covariance=pc
        ),
        twist=_T['geometry_msgs/msg/TwistWithCovariance'](
            twist=_T['geometry_msgs/msg/Twist'](linear=_vector3(tw[:3]), angular=_vector3(tw[3:])),
            covariance=tc,
        ),
    )


def transform(t_ns: int, parent: str, child: str, t_parent_child: NDArray[np.float64]) -> Any:
    """Return a ``geometry_msgs/TransformStamped``: the pose of ``child`` in ``parent``."""
    return _T['geometry_msgs/msg/TransformStamped'](
        header=header(t_ns, parent),
        child_frame_id=child,
        transform=_T['geometry_msgs/msg/Transform'](
            translation=_vector3(t_parent_child[:3, 3]),
            rotation=_quaternion(quat_xyzw_from_matrix(t_parent_child[:3, :3])),
        ),
    )


def tf_message(transforms: list[Any]) -> Any:
    """Return a ``tf2_msgs/TFMessage`` holding ``transforms``."""
    return _T[TF_MESSAGE](transforms=transforms)


def vector3_stamped(t_ns: int, frame_id: str, xyz: ArrayLike) -> Any:
    """Return a ``geometry_msgs/Vector3Stamped``."""
    return _T[VECTOR3_STAMPED](header=header(t_ns, frame_id), vector=_vector3(xyz))


def matrix_from_transform(tf: Any) -> NDArray[np.float64]:
    """``[4, 4]`` from a ``geometry_msgs/Transform`` (rclpy or rosbags message)."""
    q = tf.rotation
    t = tf.translation
    return make_pose(matrix_from_quat_xyzw([q.x, q.y, q.z, q.w]), [t.x, t.y, t.z])


def matrix_from_pose(pose: Any) -> NDArray[np.float64]:
    """``[4, 4]`` from a ``geometry_msgs/Pose`` (rclpy or rosbags message)."""
    q = pose.orientation
    p = pose.position
    return make_pose(matrix_from_quat_xyzw([q.x, q.y, q.z, q.w]), [p.x, p.y, p.z])
