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
ROS 2 Jazzy messages built from numpy arrays and integer nanosecond stamps, by field names.

Every builder takes a :class:`MessageTypes` first: the message classes to fill. The node passes
rclpy's, bags pass the ``rosbags`` Jazzy type store's (:func:`rosbags_types`), so kitti2bag,
``xirvio replay`` and ``vio_node`` build their messages with the same functions; the node's
outputs are built from a runtime ``Estimate`` (the fields of :class:`Estimate`) by
:func:`odometry_msg`, :func:`weights_msg` and :func:`transform_msg`, which use the builders.

Conventions (REP-103, REP-105, REP-145):

- Stamps: ``t_ns`` integer UTC nanoseconds, split into ``sec`` and ``nanosec``.
- Poses: ``[4, 4]`` transforms ``T_parent_child`` (they map child points into the parent frame).
- Orientation in ``sensor_msgs/Imu`` is the IMU frame in an east-north-up frame.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import quat_xyzw_from_matrix, se3_inverse, se3_log
from xirvio_ros.messages.typestore import (
    CAMERA_INFO,
    COMPRESSED_IMAGE,
    IMAGE,
    IMU,
    ODOMETRY,
    TF_MESSAGE,
    TYPESTORE,
    VECTOR3_STAMPED,
)


class Estimate(Protocol):
    """
    What the builders read of one estimate: the runtime's ``Estimate`` has these fields.

    Written as a protocol so that this layer depends on ``core`` only.
    """

    t_ns: int
    pose: NDArray[np.float64]  # [4, 4] T_odom_base
    pose_cov: NDArray[np.float64]  # [6, 6]
    twist: NDArray[np.float64]  # [6] in base_link
    twist_cov: NDArray[np.float64]  # [6, 6]
    weights: NDArray[np.float64]  # [C]

    @property
    def quat_xyzw(self) -> NDArray[np.float64]:
        """Return the orientation of :attr:`pose`."""


@dataclass(frozen=True)
class MessageTypes:
    """
    Message classes by short name.

    The sensor and ``TFMessage`` classes are needed only by the builders of bag data (images,
    camera info, IMU, static TF); the node publishes none of them and leaves them None.
    """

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
    Image: Any = None
    CameraInfo: Any = None
    RegionOfInterest: Any = None
    Imu: Any = None
    TFMessage: Any = None
    CompressedImage: Any = None


@functools.cache
def rosbags_types() -> MessageTypes:
    """Return the Jazzy classes of the ``rosbags`` type store."""
    t = TYPESTORE.types
    g = 'geometry_msgs/msg/'
    return MessageTypes(
        t['std_msgs/msg/Header'], t['builtin_interfaces/msg/Time'], t[ODOMETRY],
        t[g + 'PoseWithCovariance'], t[g + 'Pose'], t[g + 'Point'], t[g + 'Quaternion'],
        t[g + 'TwistWithCovariance'], t[g + 'Twist'], t[g + 'Vector3'], t[VECTOR3_STAMPED],
        t[g + 'TransformStamped'], t[g + 'Transform'], Image=t[IMAGE], CameraInfo=t[CAMERA_INFO],
        RegionOfInterest=t['sensor_msgs/msg/RegionOfInterest'], Imu=t[IMU],
        TFMessage=t[TF_MESSAGE], CompressedImage=t[COMPRESSED_IMAGE],
    )  # fmt: skip


#: The one encoding per channel count that the converter writes.
ENCODING_FOR_CHANNELS = {1: 'mono8', 3: 'rgb8'}


def header(types: MessageTypes, t_ns: int, frame_id: str) -> Any:
    """Return a ``std_msgs/Header`` at ``t_ns`` (UTC ns, >= 0) in ``frame_id``."""
    if t_ns < 0:
        raise XirvioError(f'stamp {t_ns} ns is before 1970; ROS times cannot be negative')
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return types.Header(stamp=types.Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def image(types: MessageTypes, t_ns: int, frame_id: str, pixels: NDArray[np.uint8]) -> Any:
    """Return a ``sensor_msgs/Image``: ``[H, W]`` uint8 as mono8, ``[H, W, 3]`` RGB as rgb8."""
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    if pixels.dtype != np.uint8 or channels not in ENCODING_FOR_CHANNELS:
        raise XirvioError(
            f'image of shape {pixels.shape} and type {pixels.dtype}: expected uint8 [H, W] '
            'or [H, W, 3]'
        )
    height, width = pixels.shape[:2]
    return types.Image(
        header=header(types, t_ns, frame_id),
        height=height,
        width=width,
        encoding=ENCODING_FOR_CHANNELS[channels],
        is_bigendian=0,
        step=width * channels,
        data=np.ascontiguousarray(pixels).reshape(-1),
    )


#: JPEG quality of the compressed images this package writes (image_transport's default: 95).
JPEG_QUALITY = 95


def compressed_image(
    types: MessageTypes,
    t_ns: int,
    frame_id: str,
    pixels: NDArray[np.uint8],
    fmt: str,
    quality: int = JPEG_QUALITY,
) -> Any:
    """
    Return a ``sensor_msgs/CompressedImage`` of ``pixels`` (as :func:`image`) in ``fmt``.

    ``fmt`` is ``jpeg`` or ``png``; ``format`` reads as image_transport's (``rgb8; jpeg
    compressed bgr8``), ``quality`` is the JPEG quality (1 to 100).
    """
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    if (
        pixels.dtype != np.uint8
        or channels not in ENCODING_FOR_CHANNELS
        or fmt
        not in (
            'jpeg',
            'png',
        )
    ):
        raise XirvioError(
            f'compressed image of shape {pixels.shape}, type {pixels.dtype}, format {fmt!r}: '
            'expected uint8 [H, W] or [H, W, 3] as jpeg or png'
        )
    bgr = pixels if channels == 1 else cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == 'jpeg' else []
    done, data = cv2.imencode('.jpg' if fmt == 'jpeg' else '.png', bgr, params)
    if not done:
        raise XirvioError(f'compressed image of shape {pixels.shape}: {fmt} encoding failed')
    enc = ENCODING_FOR_CHANNELS[channels]
    wire = 'mono8' if channels == 1 else 'bgr8'
    return types.CompressedImage(
        header=header(types, t_ns, frame_id),
        format=f'{enc}; {fmt} compressed {wire}',
        data=data.reshape(-1),
    )


def camera_info(
    types: MessageTypes,
    t_ns: int,
    frame_id: str,
    size_hw: tuple[int, int],
    projection: ArrayLike,
    fisheye_k: ArrayLike | None = None,
) -> Any:
    """
    Return a ``sensor_msgs/CameraInfo`` of a rectified monocular camera (or of a fisheye).

    Parameters
    ----------
    types
        The message classes.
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
    fisheye_k
        ``k1 k2 k3 k4``: the images are a fisheye's of that ``K`` (``equidistant``, OpenCV's
        fisheye model) and ``D`` is these four.

    """
    p = np.asarray(projection, dtype=np.float64).reshape(3, 4).copy()
    p[:, 3] = 0.0
    return types.CameraInfo(
        header=header(types, t_ns, frame_id),
        height=size_hw[0],
        width=size_hw[1],
        distortion_model='plumb_bob' if fisheye_k is None else 'equidistant',
        d=np.zeros(5) if fisheye_k is None else np.asarray(fisheye_k, np.float64).reshape(4),
        k=p[:, :3].reshape(-1).copy(),
        r=np.eye(3).reshape(-1),
        p=p.reshape(-1),
        binning_x=0,
        binning_y=0,
        roi=types.RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def _vector3(types: MessageTypes, v: ArrayLike) -> Any:
    x, y, z = (float(c) for c in np.asarray(v, dtype=np.float64).reshape(3))
    return types.Vector3(x=x, y=y, z=z)


def _quaternion(types: MessageTypes, quat_xyzw: ArrayLike) -> Any:
    x, y, z, w = (float(c) for c in np.asarray(quat_xyzw, dtype=np.float64).reshape(4))
    return types.Quaternion(x=x, y=y, z=z, w=w)


def _diag9(std: ArrayLike) -> NDArray[np.float64]:
    return np.diag(np.square(np.asarray(std, dtype=np.float64))).reshape(-1)


def _cov36(cov: ArrayLike | None) -> NDArray[np.float64]:
    """Return a ``[6, 6]`` covariance as 36 numbers of its own (zeros for None)."""
    return np.zeros(36) if cov is None else np.asarray(cov, dtype=np.float64).reshape(36).copy()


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
    types: MessageTypes,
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
    types
        The message classes.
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
    return types.Imu(
        header=header(types, t_ns, frame_id),
        orientation=_quaternion(types, quat),
        orientation_covariance=ori_cov,
        angular_velocity=_vector3(types, s[3:]),
        angular_velocity_covariance=_diag9([std.gyro_rad_s] * 3),
        linear_acceleration=_vector3(types, s[:3]),
        linear_acceleration_covariance=_diag9([std.accel_m_s2] * 3),
    )


def _pose(
    types: MessageTypes, t_parent_child: NDArray[np.float64], quat_xyzw: ArrayLike | None = None
) -> Any:
    return types.Pose(
        position=types.Point(
            x=float(t_parent_child[0, 3]),
            y=float(t_parent_child[1, 3]),
            z=float(t_parent_child[2, 3]),
        ),
        orientation=_quaternion(
            types,
            quat_xyzw_from_matrix(t_parent_child[:3, :3]) if quat_xyzw is None else quat_xyzw,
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
    types: MessageTypes,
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
    types
        The message classes.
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
    return types.Odometry(
        header=header(types, t_ns, frame_id),
        child_frame_id=child_frame_id,
        pose=types.PoseWithCovariance(
            pose=_pose(types, t_odom_base, quat_xyzw), covariance=_cov36(pose_cov)
        ),
        twist=types.TwistWithCovariance(
            twist=types.Twist(linear=_vector3(types, tw[:3]), angular=_vector3(types, tw[3:])),
            covariance=_cov36(twist_cov),
        ),
    )


def transform(
    types: MessageTypes,
    t_ns: int,
    parent: str,
    child: str,
    t_parent_child: NDArray[np.float64],
    quat_xyzw: ArrayLike | None = None,
) -> Any:
    """
    Return a ``geometry_msgs/TransformStamped``: the pose of ``child`` in ``parent``.

    ``quat_xyzw``, when given, is the rotation of ``t_parent_child`` already converted.
    """
    quat = quat_xyzw_from_matrix(t_parent_child[:3, :3]) if quat_xyzw is None else quat_xyzw
    return types.TransformStamped(
        header=header(types, t_ns, parent),
        child_frame_id=child,
        transform=types.Transform(
            translation=_vector3(types, t_parent_child[:3, 3]), rotation=_quaternion(types, quat)
        ),
    )


def tf_message(types: MessageTypes, transforms: list[Any]) -> Any:
    """Return a ``tf2_msgs/TFMessage`` holding ``transforms``."""
    return types.TFMessage(transforms=transforms)


def vector3_stamped(types: MessageTypes, t_ns: int, frame_id: str, xyz: ArrayLike) -> Any:
    """Return a ``geometry_msgs/Vector3Stamped``."""
    return types.Vector3Stamped(header=header(types, t_ns, frame_id), vector=_vector3(types, xyz))


# What the node publishes for one runtime estimate ------------------------------------


def odometry_msg(types: MessageTypes, est: Estimate, odom_frame: str, base_frame: str) -> Any:
    """
    Build ``nav_msgs/Odometry``: pose in ``odom_frame``, twist in ``base_frame``, covariances.

    The pose covariance is over (x, y, z, rot x, rot y, rot z): the position error in
    ``odom_frame`` and a small rotation about its axes; the twist covariance is in
    ``base_frame`` (see :mod:`~xirvio_ros.runtime.integrator`).
    """
    return odometry(
        types, est.t_ns, odom_frame, base_frame, est.pose, est.twist, est.pose_cov, est.twist_cov,
        quat_xyzw=est.quat_xyzw,
    )  # fmt: skip


def weights_msg(types: MessageTypes, est: Estimate, base_frame: str) -> Any:
    """``geometry_msgs/Vector3Stamped``: x flow, y imu_rotation, z imu_translation."""
    return vector3_stamped(types, est.t_ns, base_frame, est.weights)


def transform_msg(types: MessageTypes, est: Estimate, odom_frame: str, base_frame: str) -> Any:
    """``geometry_msgs/TransformStamped`` ``odom_frame`` -> ``base_frame``."""
    return transform(types, est.t_ns, odom_frame, base_frame, est.pose, est.quat_xyzw)
