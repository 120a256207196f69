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
What the dataset converters share: the one writing pass, its summary and vio_node's extrinsics.

``xirvio kitti2bag`` and ``xirvio euroc2bag`` each turn a dataset into streams of messages in
stamp order (:data:`Event`); :func:`write_bag` writes them into a Jazzy bag opened by
:func:`~xirvio_ros.bag.writer.open_writer`: ``/tf_static`` once at the first image's stamp
(transient-local QoS), then every stream merged by stamp (log time = header stamp), with a
progress bar over the images, inside an atomic output folder marked as the tool's
(:func:`~xirvio_ros.files.folders.atomic_dir`; ``--overwrite`` replaces only the same tool's bag).
The metadata's ``custom_data`` holds the source, the IMU and vio_node's ``extrinsic`` and
``imu_extrinsic`` (:data:`EXTRINSIC_KEY`, :data:`IMU_EXTRINSIC_KEY`), which ``xirvio replay``
and the live runs read.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
import heapq
import itertools
from pathlib import Path
from typing import Any, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm
from xirvio_ros.bag.writer import add_topic, open_writer, STORAGES
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import quat_xyzw_from_matrix, se3_inverse, se3_log
from xirvio_ros.core.names import TF_STATIC_TOPIC
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.ownership import owned_by
from xirvio_ros.messages import typestore as ts


#: The bag metadata's custom_data key holding vio_node's ``extrinsic`` for the camera written.
EXTRINSIC_KEY = 'xirvio.extrinsic'
#: The same for vio_node's ``imu_extrinsic`` (the IMU's pose in base_link).
IMU_EXTRINSIC_KEY = 'xirvio.imu_extrinsic'
#: The custom_data keys naming the source and its IMU.
SOURCE_KEY = 'xirvio.source'
IMU_KEY = 'xirvio.imu'
#: Frames decoded ahead of the writer.
DECODE_AHEAD = 4
#: What an output bag is, in the reasons ``--overwrite`` gives.
BAG_OUTPUT = 'a rosbag2 folder'

#: One message to write: (stamp in ns, rank among the messages of one stamp, topic, message).
Event = tuple[int, int, str, Any]

_T = TypeVar('_T')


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
    #: ``jpeg`` or ``png``: images as ``sensor_msgs/CompressedImage`` on ``IMAGE/compressed``
    #: (image_transport's compressed transport); None: raw ``sensor_msgs/Image``.
    image_format: str | None = None
    jpeg_quality: int = 95

    def check(self) -> None:
        """Raise :class:`XirvioError` on a combination the writer cannot do."""
        if self.storage not in STORAGES:
            raise XirvioError(f'storage {self.storage!r}: expected mcap or sqlite3')
        if self.compress and self.storage != 'mcap':
            raise XirvioError('zstd compression needs --storage mcap (sqlite3 bags have none)')
        if self.resize_hw is not None and min(self.resize_hw) < 8:
            raise XirvioError(f'resize to {self.resize_hw}: images must be at least 8x8')
        if self.image_format not in (None, 'jpeg', 'png'):
            raise XirvioError(f'compressed {self.image_format!r}: expected jpeg or png')
        if not 1 <= self.jpeg_quality <= 100:
            raise XirvioError(f'JPEG quality {self.jpeg_quality}: expected 1 to 100')

    def describe(self) -> str:
        """Return the storage in words: ``mcap``, ``mcap + zstd``, ``sqlite3, png images``."""
        images = ''
        if self.image_format == 'png':
            images = ', png images'
        elif self.image_format == 'jpeg':
            images = f', jpeg images (quality {self.jpeg_quality})'
        return self.storage + (' + zstd' if self.compress else '') + images


@dataclass(frozen=True)
class TopicCount:
    """Messages of one topic."""

    topic: str
    msgtype: str
    count: int
    rate_hz: float


@dataclass(frozen=True)
class BagSummary:
    """What a converter wrote (the image topic comes first in ``topics``)."""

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
    #: Further lines about the source (the ground truth's origin), printed after the IMU's.
    notes: tuple[str, ...] = ()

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
            *(f'  {note}' for note in self.notes),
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


def truth_twists(t_ns: NDArray[np.int64], t_odom_base: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[G, 6]`` body twists: since the previous pose, and towards the next for the first."""
    if t_ns.size < 2:
        return np.zeros((t_ns.size, 6))
    dt_s = np.diff(t_ns).astype(np.float64) * 1e-9
    rel = se3_inverse(t_odom_base[:-1]) @ t_odom_base[1:]
    twists = se3_log(rel) / dt_s[:, None]
    return np.concatenate([twists[:1], twists])


def decoded(paths: list[Path], load: Callable[[Path], _T]) -> Iterator[_T]:
    """
    ``load(path)`` of every path in order; one thread decodes ahead of the writer.

    OpenCV releases the GIL while it decodes and resizes, so on two cores the decoding of the
    next frames overlaps the serialising and writing of this one.
    """
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix='bag-decode')
    pending: deque[Future[_T]] = deque()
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


def scaled_projection(
    projection: NDArray[np.float64], from_hw: tuple[int, int], to_hw: tuple[int, int]
) -> NDArray[np.float64]:
    """
    Return the projection (``[3, 4]``, or ``K`` ``[3, 3]``) of an image resized to ``to_hw``.

    Pixel centres stay pixel centres: ``u' = (u + 0.5) * sx - 0.5``. Distortion coefficients
    act on normalised coordinates and stay as they are.
    """
    sy, sx = to_hw[0] / from_hw[0], to_hw[1] / from_hw[1]
    scale = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
    return scale @ projection


def check_downscale(path: Path, hw: tuple[int, int], resize_hw: tuple[int, int] | None) -> None:
    """Refuse a ``--resize`` larger than the image ``path`` (of ``hw`` pixels) on a side."""
    if resize_hw is not None and (resize_hw[0] > hw[0] or resize_hw[1] > hw[1]):
        raise XirvioError(
            f'--resize {resize_hw[0]}x{resize_hw[1]} would upscale {path} '
            f"({hw[0]}x{hw[1]}); it only downscales: give each side at most the image's"
        )


def downscaled(pixels: NDArray[np.uint8], resize_hw: tuple[int, int] | None) -> NDArray[np.uint8]:
    """Return ``pixels`` resized to ``resize_hw`` (area averaging; None: as they are)."""
    if resize_hw is None or resize_hw == pixels.shape[:2]:
        return pixels
    size_wh = (resize_hw[1], resize_hw[0])
    return np.asarray(cv2.resize(pixels, size_wh, interpolation=cv2.INTER_AREA), np.uint8)


@dataclass(frozen=True)
class BagPlan:
    """
    What :func:`write_bag` writes besides the streams.

    Attributes
    ----------
        topics: Topic -> message type of every stream's topic, the image topic first (the
            summary's order); ``/tf_static`` is added.
        image_topic: The topic the progress bar counts.
        frames: The number of images (the bar's total).
        t0_ns: The first image's stamp, at which ``static_tf`` is written.
        static_tf: The ``tf2_msgs/TFMessage`` of ``/tf_static``.
        custom_data: The metadata's ``custom_data``.

    """

    topics: dict[str, str]
    image_topic: str
    frames: int
    t0_ns: int
    static_tf: Any
    custom_data: dict[str, str]


def _bag_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob('*') if p.is_file())


def write_bag(
    final: str | Path,
    plan: BagPlan,
    streams: Iterable[Iterator[Event]],
    options: BagOptions,
    *,
    tool: str,
    overwrite: bool = False,
    inputs: Iterable[str | Path] = (),
    progress: bool = True,
) -> tuple[dict[str, int], int]:
    """
    Write the bag of ``plan`` and ``streams`` (each in stamp order) at ``final``.

    Returns the messages written by topic and the bag's size in bytes.

    Raises
    ------
        XirvioError: from :func:`~xirvio_ros.files.folders.atomic_dir` (an existing ``final``
            without ``overwrite``, one another tool wrote, one inside an input) and from the
            streams; nothing is left behind.

    """
    counts: dict[str, int] = {}
    with atomic_dir(
        Path(final), overwrite, create=False, inputs=tuple(inputs),
        replaceable=owned_by(tool, BAG_OUTPUT), tool=tool,
    ) as work:  # fmt: skip
        writer = open_writer(work, options.storage, options.compress)
        for key, value in plan.custom_data.items():
            writer.set_custom_data(key, value)
        with writer:
            conns = {topic: add_topic(writer, topic, kind) for topic, kind in plan.topics.items()}
            conns[TF_STATIC_TOPIC] = add_topic(
                writer, TF_STATIC_TOPIC, ts.TF_MESSAGE, [ts.QOS_TF_STATIC]
            )
            writer.write(
                conns[TF_STATIC_TOPIC], plan.t0_ns, ts.serialize(plan.static_tf, ts.TF_MESSAGE)
            )
            counts[TF_STATIC_TOPIC] = 1
            merged = heapq.merge(*streams, key=lambda e: (e[0], e[1]))
            bar = tqdm(
                total=plan.frames, unit='frame', desc=tool, disable=not progress, leave=False
            )
            with bar:
                for t_ns, _, topic, msg in merged:
                    writer.write(conns[topic], t_ns, ts.serialize(msg, msg.__msgtype__))
                    counts[topic] = counts.get(topic, 0) + 1
                    if topic == plan.image_topic:
                        bar.update(1)
        size = _bag_bytes(work)
    return counts, size


def topic_counts(plan: BagPlan, counts: dict[str, int], span_s: float) -> list[TopicCount]:
    """Return the summary's rows: every topic written, in the plan's order, ``/tf_static`` last."""
    kinds = {**plan.topics, TF_STATIC_TOPIC: ts.TF_MESSAGE}
    span = max(span_s, 1e-9)
    return [
        TopicCount(t, kinds[t], counts[t], (counts[t] - 1) / span if t != TF_STATIC_TOPIC else 0.0)
        for t in kinds
        if t in counts
    ]
