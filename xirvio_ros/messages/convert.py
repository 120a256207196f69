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
Message to numpy conversion, written against the message field names only.

The same functions take rclpy messages and ``rosbags`` Jazzy messages (both have ``header``,
``height``, ``width``, ``encoding``, ``is_bigendian``, ``step``, ``data``; ``linear_acceleration``
and ``angular_velocity``; ``translation`` and ``rotation``; ``position`` and ``orientation``).

Images: rgb8, bgr8, rgba8, bgra8, mono8 and mono16 (rows may be padded beyond
``width * channels``: ``step`` is honoured; mono16 may be big-endian). The result is RGB uint8
``[H, W, 3]`` or gray uint8 ``[H, W]`` (mono16 scaled by 1/256). Anything else raises
:class:`XirvioError` naming the encoding.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.camera import DISTORTION_MODELS, Intrinsics
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import make_pose, matrix_from_quat_xyzw, rigid_pose


ENCODINGS = {'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4, 'mono8': 1, 'mono16': 1}


def stamp_ns(header: Any) -> int:
    """Nanoseconds of ``header.stamp``."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def image_to_numpy(msg: Any) -> NDArray[np.uint8]:
    """``sensor_msgs/Image`` -> RGB ``[H, W, 3]`` or gray ``[H, W]`` uint8."""
    enc = str(msg.encoding).lower()
    if enc not in ENCODINGS:
        raise XirvioError(
            f'image encoding {msg.encoding!r} is not supported; use one of {", ".join(ENCODINGS)}'
        )
    h, w, ch = int(msg.height), int(msg.width), ENCODINGS[enc]
    depth = 2 if enc == 'mono16' else 1
    row = w * ch * depth
    step = int(msg.step)
    raw = np.frombuffer(
        bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data, np.uint8
    )
    if h == 0 or w == 0 or step < row or raw.size < step * (h - 1) + row:
        raise XirvioError(
            f'{enc} image of width {w} and height {h} with step {step} needs '
            f'{step * (h - 1) + row} bytes, has {raw.size} (step must be >= width * '
            f'{ch * depth} and the data hold height rows of step bytes)'
        )
    if raw.size < step * h:
        raw = np.concatenate([raw, np.zeros(step * h - raw.size, np.uint8)])
    rows = raw[: step * h].reshape(h, step)[:, :row]  # drop the row padding
    if enc == 'mono16':
        dtype = '>u2' if int(msg.is_bigendian) else '<u2'
        return (np.ascontiguousarray(rows).view(dtype).reshape(h, w) >> 8).astype(np.uint8)
    px = rows.reshape(h, w, ch) if ch > 1 else rows.reshape(h, w)
    if enc == 'bgr8':
        return cv2.cvtColor(px, cv2.COLOR_BGR2RGB)
    if enc == 'rgba8':
        return np.ascontiguousarray(px[..., :3])
    if enc == 'bgra8':
        return cv2.cvtColor(px, cv2.COLOR_BGRA2RGB)
    return np.ascontiguousarray(px)


def imu_to_numpy(msg: Any) -> NDArray[np.float64]:
    """``sensor_msgs/Imu`` -> ``[ax, ay, az, wx, wy, wz]`` (m/s^2, rad/s)."""
    a, g = msg.linear_acceleration, msg.angular_velocity
    return np.array([a.x, a.y, a.z, g.x, g.y, g.z], dtype=np.float64)


def matrix_from_transform(tf: Any, where: str = 'transform') -> NDArray[np.float64]:
    """
    ``[4, 4]`` from a ``geometry_msgs/Transform`` (rclpy or rosbags message).

    The translation must be finite and the quaternion of unit norm (a deviation up to
    :data:`~xirvio_ros.runtime.extrinsic.QUAT_NORM_TOLERANCE` is normalised away).

    Raises
    ------
    XirvioError
        ``WHERE: ...`` naming the bad translation or quaternion.

    """
    q = tf.rotation
    t = tf.translation
    return rigid_pose([t.x, t.y, t.z], [q.x, q.y, q.z, q.w], where)


def check_tf_message(msg: Any, where: str) -> None:
    """
    Refuse a ``tf2_msgs/TFMessage`` holding a transform :func:`matrix_from_transform` refuses.

    Raises
    ------
    XirvioError
        ``WHERE PARENT -> CHILD: ...`` (``where`` names the bag and topic).

    """
    for tf in msg.transforms:
        matrix_from_transform(tf.transform, f'{where} {tf.header.frame_id} -> {tf.child_frame_id}')


def matrix_from_pose(pose: Any) -> NDArray[np.float64]:
    """``[4, 4]`` from a ``geometry_msgs/Pose`` (rclpy or rosbags message)."""
    q = pose.orientation
    p = pose.position
    return make_pose(matrix_from_quat_xyzw([q.x, q.y, q.z, q.w]), [p.x, p.y, p.z])


def camera_info_intrinsics(msg: Any, where: str = 'camera_info') -> Intrinsics:
    """
    Return the camera of a ``sensor_msgs/CameraInfo`` (``K``, ``D``, size), checked.

    The images are the ones ``K`` and ``D`` describe (``image_raw``, or rectified images with
    zero ``D``, as ``xirvio kitti2bag`` writes). ``K`` must be a pinhole matrix (no skew, last
    row ``0 0 1``); binning and a region of interest are refused (not handled).

    Raises
    ------
    XirvioError
        ``WHERE: ...`` saying what is wrong.

    """
    k = np.asarray(msg.k, dtype=np.float64).reshape(-1)
    if k.size != 9 or not np.isfinite(k).all():
        raise XirvioError(f'{where}: K must be 9 finite numbers, got {_numbers(k)}')
    k = k.reshape(3, 3)
    pinhole_ok = (
        abs(k[0, 1]) <= 1e-6 * max(abs(k[0, 0]), 1.0)
        and k[1, 0] == 0.0
        and k[2, 0] == 0.0
        and k[2, 1] == 0.0
        and k[2, 2] == 1.0
    )
    if not pinhole_ok or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise XirvioError(
            f'{where}: K {_numbers(k.reshape(-1))} is not a pinhole matrix [fx 0 cx; 0 fy cy; '
            '0 0 1] with fx, fy > 0 (an all-zero K means an uncalibrated camera: calibrate it, '
            'or give the camera_k parameter)'
        )
    model = str(msg.distortion_model)
    d = np.asarray(msg.d, dtype=np.float64).reshape(-1)
    if d.size and not np.isfinite(d).all():
        raise XirvioError(f'{where}: distortion D must be finite, got {_numbers(d)}')
    if np.any(d != 0.0) and model not in DISTORTION_MODELS:
        raise XirvioError(
            f'{where}: distortion model {model!r} is not supported (expected '
            f'{" or ".join(DISTORTION_MODELS)}, or a zero D)'
        )
    if max(int(msg.binning_x), 1) != 1 or max(int(msg.binning_y), 1) != 1:
        raise XirvioError(f'{where}: binning {msg.binning_x}x{msg.binning_y} is not supported')
    roi = msg.roi
    if int(roi.width) not in (0, int(msg.width)) or int(roi.height) not in (0, int(msg.height)):
        raise XirvioError(
            f'{where}: a region of interest ({roi.width}x{roi.height}) is not supported'
        )
    dist = tuple(float(v) for v in d) if np.any(d != 0.0) else ()
    if dist and len(dist) not in (4, 5, 8):
        dist = (dist + (0.0,) * 8)[: 8 if len(dist) > 5 else 5]
    cam = Intrinsics(
        float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
        int(msg.width), int(msg.height), dist,
    )  # fmt: skip
    return cam.check(where)


def _numbers(values: NDArray[np.float64]) -> str:
    text = '[' + ', '.join(f'{v:.6g}' for v in values[:9]) + (', ...]' if values.size > 9 else ']')
    return text
