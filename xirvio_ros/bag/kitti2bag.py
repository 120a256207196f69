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

from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
import heapq
import itertools
from pathlib import Path
import time
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import Writer
from tqdm import tqdm
from xirvio_ros.bag.writer import add_topic, open_writer, STORAGES
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import quat_xyzw_from_matrix, se3_inverse, se3_log
from xirvio_ros.core.names import (
    BASE_FRAME,
    IMU_FRAME,
    kitti_camera_frame,
    kitti_camera_topics,
    ODOM_FRAME,
    TF_STATIC_TOPIC,
)
from xirvio_ros.core.names import KITTI_IMU_TOPIC as IMU_TOPIC
from xirvio_ros.core.names import KITTI_TRUTH_TOPIC as TRUTH_TOPIC
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.images import read_image_file
from xirvio_ros.files.ownership import not_owned
from xirvio_ros.kitti.sources import CAMERA_NAMES, KittiSource
from xirvio_ros.kitti.timestamps import format_utc_stamp, ROS_MAX_S
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts


#: The bag metadata's custom_data key holding vio_node's ``extrinsic`` for the camera written.
EXTRINSIC_KEY = 'xirvio.extrinsic'
#: The same for vio_node's ``imu_extrinsic`` (the IMU's pose in base_link).
IMU_EXTRINSIC_KEY = 'xirvio.imu_extrinsic'
#: Frames decoded ahead of the writer.
DECODE_AHEAD = 4
#: The rosbags classes every message of the bag is built from.
_TYPES = m.rosbags_types()


def camera_topics(camera: int) -> tuple[str, str]:
    """Return the image and camera-info topics of KITTI camera ``camera``."""
    return kitti_camera_topics(CAMERA_NAMES[camera])


def camera_frame(camera: int) -> str:
    """Return the optical frame id of KITTI camera ``camera``."""
    return kitti_camera_frame(CAMERA_NAMES[camera])


@dataclass(frozen=True)
class BagOptions:
    """
    How to write the bag.

    Attributes
    ----------
        storage: ``mcap`` (Jazzy's default) or ``sqlite3``.
        compress: zstd chunk compression (mcap only).
        resize_hw: Downscale images to (height, width); the projection is scaled with them.

    """

    storage: str = 'mcap'
    compress: bool = False
    resize_hw: tuple[int, int] | None = None

    def check(self) -> None:
        """Raise :class:`XirvioError` on a combination the writer cannot do."""
        if self.storage not in STORAGES:
            raise XirvioError(f'storage {self.storage!r}: expected mcap or sqlite3')
        if self.compress and self.storage != 'mcap':
            raise XirvioError('zstd compression needs --storage mcap (sqlite3 bags have none)')
        if self.resize_hw is not None and min(self.resize_hw) < 8:
            raise XirvioError(f'resize to {self.resize_hw}: images must be at least 8x8')


@dataclass(frozen=True)
class TopicCount:
    """Messages of one topic."""

    topic: str
    msgtype: str
    count: int
    rate_hz: float


@dataclass(frozen=True)
class BagSummary:
    """What :func:`convert` wrote."""

    path: Path
    source: str
    imu_origin: str
    storage: str
    size_hw: tuple[int, int]
    topics: list[TopicCount]
    duration_s: float
    size_bytes: int
    seconds: float
    extrinsic: str = ''
    imu_extrinsic: str = ''

    def lines(self) -> list[str]:
        """Return a human-readable report."""
        frames = self.topics[0].count
        out = [
            f'wrote {self.path} ({self.storage}, {self.size_bytes / 1e6:.1f} MB) '
            f'from {self.source}',
            f'  {frames} frames at {self.size_hw[0]}x{self.size_hw[1]} over {self.duration_s:.2f} '
            f's; converted in {self.seconds:.1f} s ({frames / max(self.seconds, 1e-9):.1f} '
            'frames/s)',
            f'  IMU: {self.imu_origin}',
        ]
        if self.extrinsic:
            out.append(
                f'  vio_node extrinsics: -p "extrinsic:={self.extrinsic}" '
                f'-p "imu_extrinsic:={self.imu_extrinsic}"'
            )
        width = max(len(t.topic) for t in self.topics)
        for t in self.topics:
            rate = f'{t.rate_hz:7.2f} Hz' if t.count > 1 else '   once   '
            out.append(f'  {t.topic:<{width}}  {t.count:>6}  {rate}  {t.msgtype}')
        return out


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


def scaled_projection(
    projection: NDArray[np.float64], from_hw: tuple[int, int], to_hw: tuple[int, int]
) -> NDArray[np.float64]:
    """
    Return the projection of an image resized from ``from_hw`` to ``to_hw``.

    Pixel centres stay pixel centres: ``u' = (u + 0.5) * sx - 0.5``.
    """
    sy, sx = to_hw[0] / from_hw[0], to_hw[1] / from_hw[1]
    scale = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
    return scale @ projection


class _Connections:
    """The bag's connections, by topic."""

    def __init__(self, writer: Writer, source: KittiSource) -> None:
        image_topic, info_topic = camera_topics(source.frames.camera)
        plan = [(image_topic, ts.IMAGE), (info_topic, ts.CAMERA_INFO), (IMU_TOPIC, ts.IMU)]
        if source.truth is not None:
            plan.append((TRUTH_TOPIC, ts.ODOMETRY))
        self.by_topic: dict[str, Any] = {
            topic: add_topic(writer, topic, msgtype) for topic, msgtype in plan
        }
        self.by_topic[TF_STATIC_TOPIC] = add_topic(
            writer, TF_STATIC_TOPIC, ts.TF_MESSAGE, [ts.QOS_TF_STATIC]
        )
        self.image_topic, self.info_topic = image_topic, info_topic


def _imu_events(source: KittiSource) -> Iterator[tuple[int, int, str, Any]]:
    imu = source.imu
    quats = None if imu.rot_enu_imu is None else quat_xyzw_from_matrix(imu.rot_enu_imu)
    for i, t in enumerate(imu.t_ns.tolist()):
        quat = None if quats is None else quats[i]
        yield t, 1, IMU_TOPIC, m.imu(_TYPES, t, IMU_FRAME, imu.samples[i], quat)


def truth_twists(t_ns: NDArray[np.int64], t_odom_base: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[G, 6]`` body twists: since the previous pose, and towards the next for the first."""
    if t_ns.size < 2:
        return np.zeros((t_ns.size, 6))
    dt_s = np.diff(t_ns).astype(np.float64) * 1e-9
    rel = se3_inverse(t_odom_base[:-1]) @ t_odom_base[1:]
    twists = se3_log(rel) / dt_s[:, None]
    return np.concatenate([twists[:1], twists])


def _truth_events(source: KittiSource) -> Iterator[tuple[int, int, str, Any]]:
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


def _decoded(
    paths: list[Path], channels: int, resize_hw: tuple[int, int] | None
) -> Iterator[tuple[Path, NDArray[np.uint8], tuple[int, int]]]:
    """
    ``(path, pixels, decoded size)`` in order; one thread decodes ahead of the writer.

    OpenCV releases the GIL while it decodes and resizes, so on two cores the decoding of the
    next frames overlaps the serialising and writing of this one.
    """

    def load(path: Path) -> tuple[Path, NDArray[np.uint8], tuple[int, int]]:
        pixels = read_image(path, channels)
        hw = (pixels.shape[0], pixels.shape[1])
        if resize_hw is not None and resize_hw != hw:
            size_wh = (resize_hw[1], resize_hw[0])
            pixels = cv2.resize(pixels, size_wh, interpolation=cv2.INTER_AREA)
        return path, pixels, hw

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix='kitti2bag-decode')
    pending: deque[Future[tuple[Path, NDArray[np.uint8], tuple[int, int]]]] = deque()
    todo = iter(paths)
    try:
        for path in itertools.islice(todo, DECODE_AHEAD):
            pending.append(pool.submit(load, path))
        while pending:
            result = pending.popleft().result()
            for path in itertools.islice(todo, 1):
                pending.append(pool.submit(load, path))
            yield result
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _frame_events(
    source: KittiSource, resize_hw: tuple[int, int] | None, shape: list[tuple[int, int]]
) -> Iterator[tuple[int, int, str, Any]]:
    f = source.frames
    frame_id = camera_frame(f.camera)
    image_topic, info_topic = camera_topics(f.camera)
    decoded = _decoded(f.paths, f.channels, resize_hw)
    for t, (path, pixels, hw) in zip(f.t_ns.tolist(), decoded, strict=True):
        if not shape:
            shape.append(hw)
            if resize_hw is not None and (resize_hw[0] > hw[0] or resize_hw[1] > hw[1]):
                raise XirvioError(
                    f'--resize {resize_hw[0]}x{resize_hw[1]} would upscale {path} '
                    f"({hw[0]}x{hw[1]}); it only downscales: give each side at most the image's"
                )
        if hw != shape[0]:
            raise XirvioError(f'{path}: {hw[0]}x{hw[1]} pixels, the first image has {shape[0]}')
        projection = f.projection
        if resize_hw is not None and resize_hw != hw:
            projection = scaled_projection(projection, hw, resize_hw)
        out_hw = (pixels.shape[0], pixels.shape[1])
        yield t, 0, image_topic, m.image(_TYPES, t, frame_id, pixels)
        yield t, 0, info_topic, m.camera_info(_TYPES, t, frame_id, out_hw, projection)


def extrinsic_parameter(t_base_cam: NDArray[np.float64]) -> str:
    """
    Return vio_node's ``extrinsic`` value ``[x, y, z, qx, qy, qz, qw]`` for a camera pose.

    Every number carries a decimal point, so ``-p "extrinsic:=..."`` parses as a double array.
    """
    pose = np.asarray(t_base_cam, dtype=np.float64)
    values = [*pose[:3, 3], *quat_xyzw_from_matrix(pose[:3, :3])]
    text = []
    for v in values:
        digits = f'{float(v):.9f}'.rstrip('0')
        text.append(digits + '0' if digits.endswith('.') else digits)
    return '[' + ', '.join(text) + ']'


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


def earlier_bag(path: Path) -> str | None:
    """Return why ``path`` is not a bag that ``--overwrite`` may replace (None: it is one)."""
    return not_owned(path, TOOL, 'a rosbag2 folder')


def _bag_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob('*') if p.is_file())


def convert(
    source: KittiSource,
    out: str | Path,
    options: BagOptions = BagOptions(),
    overwrite: bool = False,
    progress: bool = True,
) -> BagSummary:
    """
    Write ``source`` as a rosbag2 at ``out``.

    Raises
    ------
        XirvioError: on bad options, an existing ``out`` without ``overwrite``, an ``out`` that
            is, contains or sits inside one of the source's files, a NaN or infinite value, a
            stamp beyond the range of a ROS 2 stamp, or a bad image.

    """
    options.check()
    check_finite(source)
    check_stamps(source)
    began = time.perf_counter()
    counts: dict[str, int] = {}
    shape: list[tuple[int, int]] = []
    final = Path(out)
    with atomic_dir(
        final, overwrite, create=False, inputs=source.inputs, replaceable=earlier_bag, tool=TOOL
    ) as work:
        writer = open_writer(work, options.storage, options.compress)
        writer.set_custom_data('xirvio.source', source.description)
        writer.set_custom_data('xirvio.imu', f'{source.imu.origin}, {source.imu.rate_hz():.0f} Hz')
        writer.set_custom_data(EXTRINSIC_KEY, extrinsic_parameter(source.t_base_cam))
        writer.set_custom_data(IMU_EXTRINSIC_KEY, extrinsic_parameter(source.t_base_imu))
        with writer:
            conns = _Connections(writer, source)
            t0 = int(source.frames.t_ns[0])
            tf_msg = ts.serialize(_static_tf(source), ts.TF_MESSAGE)
            writer.write(conns.by_topic[TF_STATIC_TOPIC], t0, tf_msg)
            counts[TF_STATIC_TOPIC] = 1
            streams = heapq.merge(
                _frame_events(source, options.resize_hw, shape),
                _imu_events(source),
                _truth_events(source),
                key=lambda e: (e[0], e[1]),
            )
            bar = tqdm(
                total=source.frames.t_ns.size,
                unit='frame',
                desc='kitti2bag',
                disable=not progress,
                leave=False,
            )
            with bar:
                for t_ns, _, topic, msg in streams:
                    writer.write(conns.by_topic[topic], t_ns, ts.serialize(msg, msg.__msgtype__))
                    counts[topic] = counts.get(topic, 0) + 1
                    if topic == conns.image_topic:
                        bar.update(1)
        size = _bag_bytes(work)
    return _summary(source, final, options, shape, counts, size, time.perf_counter() - began)


def _summary(
    source: KittiSource,
    path: Path,
    options: BagOptions,
    shape: list[tuple[int, int]],
    counts: dict[str, int],
    size: int,
    seconds: float,
) -> BagSummary:
    image_topic, info_topic = camera_topics(source.frames.camera)
    span = (int(source.frames.t_ns[-1]) - int(source.frames.t_ns[0])) * 1e-9
    types = {
        image_topic: ts.IMAGE,
        info_topic: ts.CAMERA_INFO,
        IMU_TOPIC: ts.IMU,
        TRUTH_TOPIC: ts.ODOMETRY,
        TF_STATIC_TOPIC: ts.TF_MESSAGE,
    }
    topics = [
        TopicCount(t, types[t], counts[t], (counts[t] - 1) / span if t != TF_STATIC_TOPIC else 0)
        for t in types
        if t in counts
    ]
    storage = options.storage + (' + zstd' if options.compress else '')
    return BagSummary(
        path,
        source.description,
        f'{source.imu.origin}, {source.imu.rate_hz():.0f} Hz',
        storage,
        options.resize_hw or shape[0],
        topics,
        span,
        size,
        seconds,
        extrinsic_parameter(source.t_base_cam),
        extrinsic_parameter(source.t_base_imu),
    )
