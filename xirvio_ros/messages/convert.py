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

Every message is checked where it enters (:func:`check_image`, :func:`check_stamp`,
:func:`truth_pose`, :func:`camera_info_intrinsics`) before anything is allocated for it: a
message that cannot be used raises :class:`BadMessageError`, whose ``reason`` is the short
words a caller counts it under (``image: step 7 < width*channels 384``) and whose text says all
(sizes, what was expected). The node and ``xirvio replay`` drop such a message, count it and
go on.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.camera import (
    DISTORTION_MODELS,
    EQUIDISTANT,
    Intrinsics,
    MAX_FOCAL_PX,
    MIN_FOCAL_PX,
    plausible_focal,
)
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import make_pose, matrix_from_quat_xyzw, rigid_pose


ENCODINGS = {'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4, 'mono8': 1, 'mono16': 1}
#: The largest image width and height taken [px] (as :meth:`Intrinsics.check`), checked before
#: anything is allocated for an image.
MAX_IMAGE_SIDE = 100_000


class BadMessageError(XirvioError):
    """
    A message that cannot be used; the text says why in full.

    ``reason`` is the short form it is counted under (``image: data 768 bytes, expected
    step*height 4294967295``): the same problem gives the same words.
    """

    def __init__(self, reason: str, text: str) -> None:
        """Keep ``reason`` beside the message ``text``."""
        super().__init__(text)
        self.reason = reason


def stamp_ns(header: Any) -> int:
    """Nanoseconds of ``header.stamp``."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def check_stamp(header: Any, what: str) -> int:
    """
    Return the nanoseconds of ``header.stamp``, a time a sensor can give.

    Raises
    ------
    BadMessageError
        ``WHAT: stamp negative`` (seconds before 1970) or ``WHAT: stamp nanosec beyond
        999999999`` (no ROS time).

    """
    sec, nanosec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec < 0:
        raise BadMessageError(
            f'{what}: stamp negative', f'stamp {sec} s {nanosec} ns is before 1970 (negative)'
        )
    if not 0 <= nanosec < 1_000_000_000:
        raise BadMessageError(
            f'{what}: stamp nanosec beyond 999999999',
            f'stamp {sec} s {nanosec} ns: nanosec must be 0 to 999999999',
        )
    return sec * 1_000_000_000 + nanosec


def _data_size(data: Any) -> int:
    return int(data.size) if isinstance(data, np.ndarray) else len(data)


def check_image(msg: Any) -> None:
    """
    Refuse a ``sensor_msgs/Image`` that is no image of a supported encoding, reading nothing.

    The encoding is one of :data:`ENCODINGS`; width and height are 1 to
    :data:`MAX_IMAGE_SIDE`; ``step >= width * bytes per pixel`` and ``len(data) == step *
    height``. Only the fields are read: nothing is allocated, whatever they say.

    Raises
    ------
    BadMessageError
        ``image: ...`` as its reason, the sizes in its text.

    """
    enc = str(msg.encoding).lower()
    if enc not in ENCODINGS:
        shown = _short_text(str(msg.encoding))
        raise BadMessageError(
            f'image: encoding {shown!r} not supported',
            f'image encoding {shown!r} is not supported; use one of {", ".join(ENCODINGS)}',
        )
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    bpp = ENCODINGS[enc] * (2 if enc == 'mono16' else 1)
    size = _data_size(msg.data)
    if not (0 < w <= MAX_IMAGE_SIDE and 0 < h <= MAX_IMAGE_SIDE):
        reason = f'image: size {w}x{h} outside 1..{MAX_IMAGE_SIDE} px'
    elif step < w * bpp:
        reason = f'image: step {step} < width*channels {w * bpp}'
    elif size != step * h:
        reason = f'image: data {size} bytes, expected step*height {step * h}'
    else:
        return
    raise BadMessageError(
        reason,
        f'{enc} image of width {w} and height {h} with step {step} needs {step * h} bytes, has '
        f'{size} (step must be >= width * {bpp}, the data hold height rows of step bytes, and '
        f'width and height are 1 to {MAX_IMAGE_SIDE} px)',
    )


def image_to_numpy(msg: Any) -> NDArray[np.uint8]:
    """
    ``sensor_msgs/Image`` -> RGB ``[H, W, 3]`` or gray ``[H, W]`` uint8.

    Raises
    ------
    BadMessageError
        As :func:`check_image`, before any allocation.

    """
    check_image(msg)
    enc = str(msg.encoding).lower()
    h, w, ch = int(msg.height), int(msg.width), ENCODINGS[enc]
    row = w * ch * (2 if enc == 'mono16' else 1)
    step = int(msg.step)
    raw = np.frombuffer(
        bytes(msg.data) if not isinstance(msg.data, np.ndarray) else msg.data, np.uint8
    )
    rows = raw.reshape(h, step)[:, :row]  # drop the row padding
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


#: The compressed formats decoded (image_transport's ``compressed``: ``format`` names one).
COMPRESSED_FORMATS = ('jpeg', 'png')
#: The largest compressed image taken [bytes] (a 100000 x 100000 image stays under it).
MAX_COMPRESSED_BYTES = 256 * 1024 * 1024


def is_compressed(msg: Any) -> bool:
    """Return whether ``msg`` is a ``sensor_msgs/CompressedImage`` (it has a ``format``)."""
    return hasattr(msg, 'format') and not hasattr(msg, 'encoding')


def compressed_to_numpy(msg: Any) -> NDArray[np.uint8]:
    """
    ``sensor_msgs/CompressedImage`` (jpeg or png) -> RGB ``[H, W, 3]`` or gray ``[H, W]`` uint8.

    ``format`` is image_transport's (``"bgr8; jpeg compressed bgr8"``, ``"png"``, ...): it must
    name jpeg or png. 16-bit PNGs keep their high byte, as mono16 images do.

    Raises
    ------
    BadMessageError
        ``compressed image: ...`` for another format, too many bytes, or data that do not decode.

    """
    fmt = str(msg.format).lower()
    if not any(name in fmt for name in COMPRESSED_FORMATS) and 'jpg' not in fmt:
        shown = _short_text(str(msg.format))
        raise BadMessageError(
            f'compressed image: format {shown!r} not supported',
            f'compressed image format {shown!r} is not supported; expected jpeg or png '
            "(image_transport's compressed)",
        )
    size = _data_size(msg.data)
    if not 0 < size <= MAX_COMPRESSED_BYTES:
        raise BadMessageError(
            f'compressed image: {size} bytes outside 1..{MAX_COMPRESSED_BYTES}',
            f'compressed image of {size} bytes: expected 1 to {MAX_COMPRESSED_BYTES} bytes',
        )
    data = msg.data if isinstance(msg.data, np.ndarray) else bytes(msg.data)
    px = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if px is None or px.ndim not in (2, 3) or min(px.shape[:2]) < 1:
        raise BadMessageError(
            'compressed image: does not decode',
            f'compressed image ({_short_text(str(msg.format))}) does not decode as jpeg or png',
        )
    if px.dtype == np.uint16:
        px = (px >> 8).astype(np.uint8)
    if px.ndim == 2 or px.shape[2] == 1:
        return np.ascontiguousarray(px.reshape(px.shape[:2]))
    code = cv2.COLOR_BGRA2RGB if px.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return cv2.cvtColor(px, code)


def any_image_to_numpy(msg: Any) -> NDArray[np.uint8]:
    """:func:`image_to_numpy` of a raw image, :func:`compressed_to_numpy` of a compressed one."""
    return compressed_to_numpy(msg) if is_compressed(msg) else image_to_numpy(msg)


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


def truth_pose(pose: Any, where: str = 'truth') -> NDArray[np.float64]:
    """
    ``[4, 4]`` from a ground-truth ``geometry_msgs/Pose``, checked as a rigid pose.

    The position must be finite metres (at most 1e6 each) and the quaternion of unit norm
    (a deviation up to 1e-3 is normalised away), so no NaN reaches a metric.

    Raises
    ------
    BadMessageError
        ``truth: pose not finite``, ``truth: position beyond 1e6 m`` or ``truth: quaternion
        norm not 1`` as its reason; ``WHERE: ...`` naming the numbers as its text.

    """
    q, p = pose.orientation, pose.position
    values = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=np.float64)
    try:
        return rigid_pose(values[:3], values[3:], where)
    except XirvioError as exc:
        if not np.isfinite(values).all():
            reason = 'truth: pose not finite'
        elif not np.all(np.abs(values[:3]) <= 1e6):
            reason = 'truth: position beyond 1e6 m'
        else:
            reason = 'truth: quaternion norm not 1'
        raise BadMessageError(reason, str(exc)) from exc


def camera_info_intrinsics(msg: Any, where: str = 'camera_info') -> Intrinsics:
    """
    Return the camera of a ``sensor_msgs/CameraInfo`` (``K``, ``D``, size), checked.

    The images are the ones ``K`` and ``D`` describe (``image_raw``, or rectified images with
    zero ``D``, as ``xirvio kitti2bag`` writes). ``K`` must be a pinhole matrix (no skew, last
    row ``0 0 1``) with focal lengths a camera can have (1 to 1e6 px); binning and a region of
    interest are refused (not handled). An ``equidistant`` camera is a fisheye whatever its
    ``D``: ``D`` is its ``k1 k2 k3 k4`` (a fifth zero, as the RealSense driver writes, is
    dropped).

    Raises
    ------
    BadMessageError
        ``WHERE: ...`` saying what is wrong (its reason: ``camera_info: ...``).

    """
    k = np.asarray(msg.k, dtype=np.float64).reshape(-1)
    if k.size != 9 or not np.isfinite(k).all():
        raise BadMessageError(
            'camera_info: K not 9 finite numbers',
            f'{where}: K must be 9 finite numbers, got {_numbers(k)}',
        )
    k = k.reshape(3, 3)
    pinhole_ok = (
        abs(k[0, 1]) <= 1e-6 * max(abs(k[0, 0]), 1.0)
        and k[1, 0] == 0.0
        and k[2, 0] == 0.0
        and k[2, 1] == 0.0
        and k[2, 2] == 1.0
    )
    if not pinhole_ok or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise BadMessageError(
            'camera_info: K not a pinhole matrix',
            f'{where}: K {_numbers(k.reshape(-1))} is not a pinhole matrix [fx 0 cx; 0 fy cy; '
            '0 0 1] with fx, fy > 0 (an all-zero K means an uncalibrated camera: calibrate it, '
            'or give the camera_k parameter)',
        )
    if not (plausible_focal(k[0, 0]) and plausible_focal(k[1, 1])):
        raise BadMessageError(
            f'camera_info: focal length outside {MIN_FOCAL_PX:g}..{MAX_FOCAL_PX:g} px',
            f'{where}: focal lengths fx {k[0, 0]:.6g}, fy {k[1, 1]:.6g} px: expected '
            f'{MIN_FOCAL_PX:g} to {MAX_FOCAL_PX:g} px (is K in pixels of the images?)',
        )
    model = str(msg.distortion_model)
    d = np.asarray(msg.d, dtype=np.float64).reshape(-1)
    if d.size and not np.isfinite(d).all():
        raise BadMessageError(
            'camera_info: D not finite', f'{where}: distortion D must be finite, got {_numbers(d)}'
        )
    fisheye = model == EQUIDISTANT
    if fisheye:
        d = _fisheye_coefficients(d, where)
    elif np.any(d != 0.0) and model not in DISTORTION_MODELS:
        raise BadMessageError(
            'camera_info: distortion model not supported',
            f'{where}: distortion model {_short_text(model)!r} is not supported (expected '
            f'{" or ".join(DISTORTION_MODELS)}, or a zero D)',
        )
    if max(int(msg.binning_x), 1) != 1 or max(int(msg.binning_y), 1) != 1:
        raise BadMessageError(
            'camera_info: binning not supported',
            f'{where}: binning {msg.binning_x}x{msg.binning_y} is not supported',
        )
    roi = msg.roi
    if int(roi.width) not in (0, int(msg.width)) or int(roi.height) not in (0, int(msg.height)):
        raise BadMessageError(
            'camera_info: region of interest not supported',
            f'{where}: a region of interest ({roi.width}x{roi.height}) is not supported',
        )
    dist = tuple(float(v) for v in d) if fisheye or np.any(d != 0.0) else ()
    if dist and len(dist) not in (4, 5, 8):
        dist = (dist + (0.0,) * 8)[: 8 if len(dist) > 5 else 5]
    cam = Intrinsics(
        float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
        int(msg.width), int(msg.height), dist, fisheye,
    )  # fmt: skip
    try:
        return cam.check(where)
    except XirvioError as exc:  # the size, or a principal point outside it
        reason = 'camera_info: size or principal point implausible'
        raise BadMessageError(reason, str(exc)) from exc


def _fisheye_coefficients(d: NDArray[np.float64], where: str) -> NDArray[np.float64]:
    """Return an ``equidistant`` D as its four ``k1 k2 k3 k4`` (refused if not four)."""
    if d.size == 5 and d[4] == 0.0:
        return d[:4]
    if d.size != 4:
        raise BadMessageError(
            'camera_info: equidistant D not 4 numbers',
            f'{where}: distortion model {EQUIDISTANT} needs D = [k1, k2, k3, k4] (OpenCV '
            f'fisheye), got {d.size} numbers {_numbers(d)}',
        )
    return d


def _short_text(text: str, most: int = 40) -> str:
    """Return ``text`` cut to ``most`` characters (a field of a message is any length)."""
    return text if len(text) <= most else text[: most - 3] + '...'


def _numbers(values: NDArray[np.float64]) -> str:
    text = '[' + ', '.join(f'{v:.6g}' for v in values[:9]) + (', ...]' if values.size > 9 else ']')
    return text
