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
KITTI to a ROS 2 Jazzy rosbag2: :func:`convert`, behind ``xirvio kitti2bag``.

Topics (``NAME`` is the camera's name, e.g. ``camera_color_left``):

- ``/kitti/NAME/image_raw`` (``sensor_msgs/Image``, mono8 or rgb8) and
  ``/kitti/NAME/camera_info`` (``sensor_msgs/CameraInfo``, same stamp) per frame;
- ``/kitti/oxts/imu`` (``sensor_msgs/Imu``, frame ``imu_link``) at the source's IMU rate;
- ``/kitti/ground_truth/odom`` (``nav_msgs/Odometry``, ``odom`` -> ``base_link``) when the source
  has ground truth; the twist is the constant body twist since the previous pose (for the
  first pose, towards the next one); covariances are zero;
- ``/tf_static`` (``base_link`` -> camera optical frame, ``base_link`` -> ``imu_link``) once, at
  the first image's stamp, recorded with transient-local QoS.

Messages are written in stamp order (log time = header stamp). The bag is built in a temporary
folder and renamed when complete.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import math
from pathlib import Path
import time
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from xirvio_ros.bag.conversion import (
    BagOptions,
    BagPlan,
    BagSummary,
    check_downscale,
    decoded,
    downscaled,
    Event,
    EXTRINSIC_KEY,
    extrinsic_parameter,
    IMU_EXTRINSIC_KEY,
    IMU_KEY,
    scaled_projection,
    SOURCE_KEY,
    topic_counts,
    truth_twists,
    write_bag,
)
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import quat_xyzw_from_matrix
from xirvio_ros.core.names import (
    BASE_FRAME,
    IMU_FRAME,
    kitti_camera_frame,
    kitti_camera_topics,
    ODOM_FRAME,
)
from xirvio_ros.core.names import KITTI_IMU_TOPIC as IMU_TOPIC
from xirvio_ros.core.names import KITTI_TRUTH_TOPIC as TRUTH_TOPIC
from xirvio_ros.files.images import read_image_file
from xirvio_ros.kitti.sources import CAMERA_NAMES, KittiSource
from xirvio_ros.kitti.timestamps import format_utc_stamp, ROS_MAX_S
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts


#: The rosbags classes every message of the bag is built from.
_TYPES = m.rosbags_types()


def camera_topics(camera: int) -> tuple[str, str]:
    """Return the image and camera-info topics of KITTI camera ``camera``."""
    return kitti_camera_topics(CAMERA_NAMES[camera])


def camera_frame(camera: int) -> str:
    """Return the optical frame id of KITTI camera ``camera``."""
    return kitti_camera_frame(CAMERA_NAMES[camera])


def read_image(path: Path, channels: int) -> NDArray[np.uint8]:
    """
    Decode ``path`` as ``[H, W]`` (channels 1) or RGB ``[H, W, 3]`` (channels 3) uint8.

    Raises
    ------
        XirvioError: on an unreadable file or a channel count other than expected.

    """
    raw = read_image_file(path)
    if raw is None:
        raise XirvioError(f'{path}: not a readable image (corrupt or truncated file?)')
    if raw.dtype != np.uint8:
        raise XirvioError(f'{path}: {raw.dtype} pixels; KITTI images are 8-bit')
    got = 1 if raw.ndim == 2 else raw.shape[2]
    if got != channels:
        kind = 'grayscale' if channels == 1 else 'colour'
        raise XirvioError(
            f'{path}: {got} channels, but this is a {kind} camera ({channels} expected)'
        )
    return raw if channels == 1 else cv2.cvtColor(raw, cv2.COLOR_BGR2RGB)


def _imu_events(source: KittiSource) -> Iterator[Event]:
    imu = source.imu
    quats = None if imu.rot_enu_imu is None else quat_xyzw_from_matrix(imu.rot_enu_imu)
    for i, t in enumerate(imu.t_ns.tolist()):
        quat = None if quats is None else quats[i]
        yield t, 1, IMU_TOPIC, m.imu(_TYPES, t, IMU_FRAME, imu.samples[i], quat)


def _truth_events(source: KittiSource) -> Iterator[Event]:
    truth = source.truth
    if truth is None or truth.t_ns.size == 0:
        return
    twists = truth_twists(truth.t_ns, truth.t_odom_base)
    quats = quat_xyzw_from_matrix(truth.t_odom_base[:, :3, :3])
    for i, t in enumerate(truth.t_ns.tolist()):
        msg = m.odometry(
            _TYPES, t, ODOM_FRAME, BASE_FRAME, truth.t_odom_base[i], twists[i], quat_xyzw=quats[i]
        )
        yield t, 2, TRUTH_TOPIC, msg


def _load(
    channels: int, resize_hw: tuple[int, int] | None
) -> Callable[[Path], tuple[Path, NDArray[np.uint8], tuple[int, int]]]:
    """Return the decoder of one frame: ``(path, pixels, decoded size)``."""

    def load(path: Path) -> tuple[Path, NDArray[np.uint8], tuple[int, int]]:
        pixels = read_image(path, channels)
        return path, downscaled(pixels, resize_hw), (pixels.shape[0], pixels.shape[1])

    return load


def _frame_events(
    source: KittiSource,
    options: BagOptions,
    shape: list[tuple[int, int]],
    fisheye_k: tuple[float, float, float, float] | None = None,
) -> Iterator[Event]:
    f = source.frames
    frame_id = camera_frame(f.camera)
    image_topic, info_topic = camera_topics(f.camera)
    resize_hw, fmt = options.resize_hw, options.image_format
    if fmt is not None:
        image_topic += '/compressed'  # image_transport's name; camera_info stays the raw's
    frames = decoded(f.paths, _load(f.channels, resize_hw))
    for t, (path, pixels, hw) in zip(f.t_ns.tolist(), frames, strict=True):
        if not shape:
            shape.append(hw)
            check_downscale(path, hw, resize_hw)
        if hw != shape[0]:
            raise XirvioError(f'{path}: {hw[0]}x{hw[1]} pixels, the first image has {shape[0]}')
        projection = f.projection
        if resize_hw is not None and resize_hw != hw:
            projection = scaled_projection(projection, hw, resize_hw)
        out_hw = (pixels.shape[0], pixels.shape[1])
        if fmt is None:
            yield t, 0, image_topic, m.image(_TYPES, t, frame_id, pixels)
        else:
            msg = m.compressed_image(_TYPES, t, frame_id, pixels, fmt, options.jpeg_quality)
            yield t, 0, image_topic, msg
        info = m.camera_info(_TYPES, t, frame_id, out_hw, projection, fisheye_k)
        yield t, 0, info_topic, info


def _static_tf(source: KittiSource) -> Any:
    t0 = int(source.frames.t_ns[0])
    cam = camera_frame(source.frames.camera)
    return m.tf_message(
        _TYPES,
        [
            m.transform(_TYPES, t0, BASE_FRAME, cam, source.t_base_cam),
            m.transform(_TYPES, t0, BASE_FRAME, IMU_FRAME, source.t_base_imu),
        ],
    )


def check_finite(source: KittiSource) -> None:
    """
    Refuse a source with a NaN or infinite number anywhere it would be written.

    The KITTI readers already refuse such files (file and line named); this guards sources
    built in code.

    Raises
    ------
        XirvioError: naming the stream and the first bad row.

    """
    parts = {
        'IMU samples': source.imu.samples,
        'IMU orientations': source.imu.rot_enu_imu,
        'ground-truth poses': None if source.truth is None else source.truth.t_odom_base,
        'camera projection': source.frames.projection,
        'camera extrinsic': source.t_base_cam,
        'IMU extrinsic': source.t_base_imu,
    }
    for what, values in parts.items():
        if values is None:
            continue
        ok = np.isfinite(np.asarray(values, dtype=np.float64))
        if not ok.all():
            row = int(np.argwhere(~ok)[0][0])
            raise XirvioError(
                f'{source.description}: {what} hold NaN or infinite values (row {row}); nothing '
                'was written'
            )


def check_stamps(source: KittiSource) -> None:
    """
    Refuse a source with a stamp that a ROS 2 ``builtin_interfaces/Time`` cannot hold.

    Its ``sec`` is an int32: 1970-01-01 00:00:00 to 2038-01-19 03:14:07 UTC. ``--start`` is
    checked when parsed, but the frames after it and the IMU around them may still pass the end.

    Raises
    ------
        XirvioError: naming the stream, the stamp and the range, before anything is written.

    """
    last_ns = (ROS_MAX_S + 1) * 1_000_000_000 - 1
    streams = {
        'image': source.frames.t_ns,
        'IMU sample': source.imu.t_ns,
        'ground-truth pose': None if source.truth is None else source.truth.t_ns,
    }
    for what, stamps in streams.items():
        if stamps is None or stamps.size == 0:
            continue
        for t_ns in (int(stamps.min()), int(stamps.max())):
            if not 0 <= t_ns <= last_ns:
                raise XirvioError(
                    f'{source.description}: the {what} stamped {_utc(t_ns)} lies outside '
                    '1970-01-01 00:00:00 .. 2038-01-19 03:14:07 UTC, the range of a ROS 2 stamp '
                    '(int32 seconds); give an earlier --start (nothing was written)'
                )


def _utc(t_ns: int) -> str:
    """Return ``t_ns`` as a UTC date, or as nanoseconds where no date can show it."""
    try:
        return f'{format_utc_stamp(t_ns)} UTC'
    except (OverflowError, OSError, ValueError):
        return f'{t_ns} ns'


#: The mark of kitti2bag's bags (:func:`xirvio_ros.files.ownership.not_owned`).
TOOL = 'kitti2bag'


def convert(
    source: KittiSource,
    out: str | Path,
    options: BagOptions = BagOptions(),
    overwrite: bool = False,
    progress: bool = True,
    fisheye_k: tuple[float, float, float, float] | None = None,
) -> BagSummary:
    """
    Write ``source`` as a rosbag2 at ``out``.

    ``fisheye_k``: the source's images are a fisheye's (its calibration's ``K`` with these
    ``k1 k2 k3 k4``, OpenCV's fisheye model); the CameraInfo says so (``equidistant``).

    Raises
    ------
        XirvioError: on bad options, an existing ``out`` without ``overwrite``, an ``out`` that
            is, contains or sits inside one of the source's files, a NaN or infinite value, a
            stamp beyond the range of a ROS 2 stamp, or a bad image.

    """
    options.check()
    check_finite(source)
    check_stamps(source)
    if fisheye_k is not None and not (
        len(fisheye_k) == 4 and all(math.isfinite(float(v)) for v in fisheye_k)
    ):
        raise XirvioError(f'fisheye coefficients {list(fisheye_k)}: expected 4 finite k1..k4')
    began = time.perf_counter()
    shape: list[tuple[int, int]] = []
    plan = _plan(source, options.image_format is not None)
    streams = [
        _frame_events(source, options, shape, fisheye_k),
        _imu_events(source),
        _truth_events(source),
    ]
    counts, size = write_bag(
        out, plan, streams, options, tool=TOOL, overwrite=overwrite, inputs=source.inputs,
        progress=progress,
    )  # fmt: skip
    span = (int(source.frames.t_ns[-1]) - int(source.frames.t_ns[0])) * 1e-9
    return BagSummary(
        Path(out),
        source.description,
        plan.custom_data[IMU_KEY],
        options.describe(),
        options.resize_hw or shape[0],
        topic_counts(plan, counts, span),
        span,
        size,
        time.perf_counter() - began,
        plan.custom_data[EXTRINSIC_KEY],
        plan.custom_data[IMU_EXTRINSIC_KEY],
        notes=_compression_note(options, plan.frames, options.resize_hw or shape[0], source, size),
    )


def _compression_note(
    options: BagOptions, frames: int, size_hw: tuple[int, int], source: KittiSource, size: int
) -> tuple[str, ...]:
    """Return the size saving of compressed images, in one line (none for raw images)."""
    if options.image_format is None:
        return ()
    raw = frames * size_hw[0] * size_hw[1] * source.frames.channels
    return (
        f'images: {options.image_format}; the bag is {size / 1e6:.1f} MB for {raw / 1e6:.1f} MB '
        f'of raw pixels ({100 * size / max(raw, 1):.0f} %)',
    )


def _plan(source: KittiSource, compressed: bool = False) -> BagPlan:
    image_topic, info_topic = camera_topics(source.frames.camera)
    image_type = ts.IMAGE
    if compressed:
        image_topic, image_type = image_topic + '/compressed', ts.COMPRESSED_IMAGE
    topics = {image_topic: image_type, info_topic: ts.CAMERA_INFO, IMU_TOPIC: ts.IMU}
    if source.truth is not None:
        topics[TRUTH_TOPIC] = ts.ODOMETRY
    return BagPlan(
        topics,
        image_topic,
        int(source.frames.t_ns.size),
        int(source.frames.t_ns[0]),
        _static_tf(source),
        {
            SOURCE_KEY: source.description,
            IMU_KEY: f'{source.imu.origin}, {source.imu.rate_hz():.0f} Hz',
            EXTRINSIC_KEY: extrinsic_parameter(source.t_base_cam),
            IMU_EXTRINSIC_KEY: extrinsic_parameter(source.t_base_imu),
        },
    )
