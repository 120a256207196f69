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
A rosbag2 to training data in the KITTI odometry layout: :func:`bag_to_kitti`, ``bag2kitti``.

The bag needs an image topic (``sensor_msgs/Image`` or ``CompressedImage``), its camera (the
``sensor_msgs/CameraInfo`` beside it, or given intrinsics), an IMU topic and a reference: a pose
topic or a ``/tf`` child frame (:mod:`~xirvio_ros.bag.references`). One pass reads it:

- images: the frames the runtime would use, picked by :class:`~xirvio_ros.core.frames.
  FrameSelector` at the model's frame interval; distorted images are undistorted to a pinhole
  camera of the same ``K`` and size (``calib.txt`` has no distortion: KITTI's images are
  rectified), so that the trainer sees what the runtime's canonical warp makes of the raw image;
- camera poses ``T_ref_cam(t) = T_ref_body(t) T_body_base T_base_cam`` at the image stamps,
  ``T_base_cam`` from ``/tf_static`` (``base_link`` -> the images' frame) or given, written
  relative to each sequence's first frame as KITTI's poses are;
- the IMU, rotated into ``base_link`` (x forward, y left, z up: KITTI's OXTS convention) by the
  rotation of ``/tf_static`` ``base_link`` -> its frame (or given), as the runtime rotates it,
  and linearly interpolated, as the runtime does, on the VSVIO grid of ``imus/NN.mat``: ten rows
  per frame interval, row ``10 i`` at frame ``i``.

A message that cannot be used is dropped where it enters and counted by reason (the summary
names the topic and the first stamp of each reason): a bad stamp, or one not after the previous
on its topic; an image that does not decode or whose sizes lie (the checks of
:func:`~xirvio_ros.messages.convert.any_image_to_numpy`, before any allocation), or of another
size or channel count than the camera's; a CameraInfo that
:func:`~xirvio_ros.messages.convert.camera_info_intrinsics` refuses; an IMU sample that is not
:func:`~xirvio_ros.runtime.sync.physical_imu`; a reference pose that is not finite or whose
quaternion is not of unit norm. Only the selected images are decoded (the others are not used).

A frame whose image was dropped, without a reference pose (none around it within
``max_gap_ns``, or a dropped pose between the two around it) or outside the IMU's span is
dropped and counted by reason; a run of frames between drops is a sequence of its own (``00``,
``01``, ...), so that no step spans a dropped frame; an image dropped for its stamp (it may
have been a frame) starts a new sequence at the next frame. IMU samples dropped leave a gap that is
interpolated across as any other (the summary counts the steps across one longer than the
runtime's limit). What leaves nothing meaningful is refused, in one line, nothing written: a
topic missing, no camera intrinsics or extrinsics, more than half the messages checked on a
topic bad (:data:`MOST_BAD`; the topic and its reasons named), a camera or reference frame
that changes mid-bag, or no two frames in a row left.

The output is an atomic folder marked as bag2kitti's (``--overwrite`` replaces only such a
folder): ``sequences/NN/{image_0 or image_2, times.txt, calib.txt, calib_imu_to_velo.txt}``,
``poses/NN.txt``, ``imus/NN.mat``. ``calib.txt`` holds ``P0`` .. ``P3`` = ``[K | 0]`` and ``Tr``
= ``T_cam_base`` (``base_link`` stands in for KITTI's velodyne); the IMU being in
``base_link``, ``calib_imu_to_velo.txt`` is the identity, so ``xirvio kitti2bag`` reads the
output back with the same extrinsics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import shutil
import time
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm
from xirvio_ros.bag.reader import BagReader
from xirvio_ros.bag.references import (
    NEXT_TO_DROPPED,
    OUTSIDE,
    POSE_TYPES,
    reference_poses_at,
    ReferenceStream,
)
from xirvio_ros.core.camera import Intrinsics, pinhole
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.frames import FrameSelector
from xirvio_ros.core.geometry import se3_inverse
from xirvio_ros.core.imu import DEFAULT_MAX_IMU_GAP_NS
from xirvio_ros.core.names import BASE_FRAME, camera_info_topic, TF_STATIC_TOPIC, TF_TOPIC
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.images import write_image_file
from xirvio_ros.files.ownership import owned_by
from xirvio_ros.kitti.calib import OdometryCalib, write_odometry_calib, write_rigid
from xirvio_ros.kitti.imu_mat import expected_rows, row_times_ns, write_vsvio_imu
from xirvio_ros.kitti.odometry import IMU_CALIB_NAME
from xirvio_ros.kitti.poses import write_poses
from xirvio_ros.kitti.timestamps import write_times_ns
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import (
    any_image_to_numpy,
    BadMessageError,
    camera_info_intrinsics,
    check_stamp,
    imu_to_numpy,
    matrix_from_transform,
)
from xirvio_ros.runtime.extrinsic import chain, ExtrinsicResolver, static_lookup
from xirvio_ros.runtime.sync import (
    Drops,
    MAX_ACCEL_MPS2,
    MAX_GYRO_RPS,
    OTHER_REASONS,
    physical_imu,
    STAMP_NOT_AFTER,
)


#: The mark of bag2kitti's output folders (``--overwrite`` replaces only these).
TOOL = 'bag2kitti'
#: What the output is, in the reasons ``--overwrite`` gives.
KITTI_OUTPUT = 'a KITTI layout'
DEFAULT_INTERVAL_NS = 100_000_000
#: The longest time [ns] between the two reference poses a frame's pose is interpolated from.
DEFAULT_MAX_GAP_NS = 200_000_000
#: Images held while no CameraInfo has come (a bag whose camera comes later is refused).
MAX_HELD_IMAGES = 100
#: Why a frame is dropped besides its reference (see also :mod:`~xirvio_ros.bag.references`).
NO_IMU = "outside the IMU's span"
ALONE = 'alone between dropped frames (a sequence needs two)'
IMAGE_DROPPED = 'its image was dropped'
#: The reasons an IMU sample is dropped for (besides its stamp's).
IMU_STAMP_NOT_AFTER = 'imu: stamp not after the previous'
IMU_NOT_FINITE = 'imu: sample not finite'
IMU_BEYOND = f'imu: sample beyond {MAX_ACCEL_MPS2:g} m/s^2 or {MAX_GYRO_RPS:g} rad/s'
#: A topic with more than this share of its messages checked dropped is refused.
MOST_BAD = 0.5
_FRAMES = '.frames'


def _hint(reason: str) -> str:
    """Return what the summary adds to a reason for drops."""
    if reason.startswith('between reference poses'):
        return ' (--max-gap-s takes longer gaps)'
    if reason in (IMAGE_DROPPED, NEXT_TO_DROPPED):
        return ' (the messages dropped are above)'
    return ' (the bag has no reference there)' if reason == OUTSIDE else ''


@dataclass(frozen=True)
class Bag2KittiOptions:
    """
    What to read from the bag, and how (None: found in the bag).

    Attributes
    ----------
        interval_ns: The model's frame interval (its metadata's ``frame_interval_s``).
        image_topic, imu_topic, camera_info_topic: The topics (default: the bag's only one of
            the type; the CameraInfo beside the image topic).
        intrinsics: ``(fx, fy, cx, cy)`` of the images, instead of a CameraInfo topic.
        gt_topic: The reference pose topic (default: the bag's only pose topic).
        gt_frame: A ``/tf`` child frame as the reference, instead of a pose topic.
        t_base_cam: ``[4, 4]`` the camera in ``base_link`` (default: ``/tf_static``).
        t_base_imu: ``[4, 4]`` the IMU in ``base_link``; its rotation is used.
        max_gap_ns: The longest time between the reference poses a pose is interpolated from.

    """

    interval_ns: int = DEFAULT_INTERVAL_NS
    image_topic: str | None = None
    imu_topic: str | None = None
    camera_info_topic: str | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    gt_topic: str | None = None
    gt_frame: str | None = None
    t_base_cam: NDArray[np.float64] | None = None
    t_base_imu: NDArray[np.float64] | None = None
    max_gap_ns: int = DEFAULT_MAX_GAP_NS


@dataclass(frozen=True)
class Bag2KittiSummary:
    """What :func:`bag_to_kitti` wrote, and what it dropped and why."""

    path: Path
    bag: Path
    image_topic: str
    interval_ns: int
    seen: int
    selected: int
    dropped: dict[str, int]
    #: ``(name, frames, seconds)`` of each sequence written.
    sequences: list[tuple[str, int, float]]
    camera: str
    reference: str
    imu: str
    extrinsic: str
    seconds: float
    notes: tuple[str, ...] = ()
    #: The messages dropped where they entered, by reason (the frames they cost are in
    #: :attr:`dropped`), and the first of each reason: ``TOPIC at stamp N ns: why``.
    messages_dropped: dict[str, int] = field(default_factory=dict)
    first_dropped: dict[str, str] = field(default_factory=dict)

    @property
    def kept(self) -> int:
        """Return the frames written."""
        return sum(frames for _, frames, _ in self.sequences)

    def lines(self) -> list[str]:
        """Return a human-readable report."""
        count = len(self.sequences)
        out = [
            f'wrote {self.path} (KITTI odometry layout, {count} sequence'
            f'{"s" if count != 1 else ""}) from {self.bag} in {self.seconds:.1f} s',
            f'  frames: {self.seen} on {self.image_topic}, {self.selected} at the frame interval '
            f'of {self.interval_ns * 1e-9:.3f} s, {self.kept} kept',
            *(
                f'  dropped {n} message{"s" if n != 1 else ""}: {why}; the first: '
                f'{self.first_dropped.get(why, "")}'
                for why, n in self.messages_dropped.items()
            ),
            *(f'  dropped {n}: {why}{_hint(why)}' for why, n in self.dropped.items()),
            *(f'  sequence {name}: {n} frames over {s:.2f} s' for name, n, s in self.sequences),
            f'  camera: {self.camera}',
            f'  camera extrinsic: {self.extrinsic}',
            f'  reference: {self.reference}',
            f'  IMU: {self.imu}',
            *(f'  {note}' for note in self.notes),
        ]
        return out


def _pick(topics: dict[str, Any], types: tuple[str, ...], given: str | None, what: str,
          bag: Path, hint: str) -> str:  # fmt: skip
    """Return the topic ``given`` (checked), else the bag's only topic of ``types``."""
    named = ' or '.join(t.replace('/msg/', '/') for t in types)
    if given is not None:
        if given not in topics:
            raise XirvioError(f'{bag}: no topic {given} (topics: {", ".join(sorted(topics))})')
        if topics[given].msgtype not in types:
            raise XirvioError(f'{bag}: {given} is {topics[given].msgtype}, not {named}')
        return given
    found = sorted(t for t, info in topics.items() if info.msgtype in types)
    if len(found) != 1:
        raise XirvioError(
            f'{bag}: {len(found)} {named} topics ({", ".join(found) or "none"}); {hint}'
        )
    return found[0]


@dataclass(frozen=True)
class _Topics:
    image: str
    info: str | None
    imu: str
    reference: str
    reference_type: str
    statics: bool


def _topics(reader: BagReader, options: Bag2KittiOptions) -> _Topics:
    have, bag = reader.topics, reader.path
    image = _pick(have, ts.IMAGE_TYPES, options.image_topic, 'image', bag,
                  'choose one with --image-topic')  # fmt: skip
    info = None
    if options.intrinsics is None:
        info = options.camera_info_topic or camera_info_topic(image)
        if info not in have:
            raise XirvioError(
                f'{bag}: no CameraInfo topic {info} for {image}; pass --camera-info-topic or '
                '--intrinsics FX,FY,CX,CY'
            )
        _pick(have, (ts.CAMERA_INFO,), info, 'camera info', bag, '')
    imu = _pick(have, (ts.IMU,), options.imu_topic, 'IMU', bag, 'choose one with --imu-topic')
    if options.gt_frame is not None:
        if TF_TOPIC not in have:
            raise XirvioError(f'{bag}: no {TF_TOPIC} topic for --gt-frame {options.gt_frame}')
        reference, kind = TF_TOPIC, ts.TF_MESSAGE
    else:
        reference = _pick(
            have, tuple(POSE_TYPES), options.gt_topic, 'reference', bag,
            'a reference pose topic is needed: choose one with --gt-topic, or a TF child '
            'frame with --gt-frame',
        )  # fmt: skip
        kind = have[reference].msgtype
    return _Topics(image, info, imu, reference, kind, TF_STATIC_TOPIC in have)


@dataclass
class _Pass:
    """What the one pass over the bag collects; selected images go to ``frames_dir`` at once."""

    bag: Path
    topics: _Topics
    selector: FrameSelector
    frames_dir: Path
    reference: ReferenceStream
    camera: Intrinsics | None = None
    fixed_k: tuple[float, float, float, float] | None = None
    camera_frame: str | None = None
    channels: int | None = None
    seen: int = 0
    selected_t_ns: list[int] = field(default_factory=list)
    held: list[tuple[int, NDArray[np.uint8]]] = field(default_factory=list)
    imu_frame: str | None = None
    imu_t_ns: list[int] = field(default_factory=list)
    imu_samples: list[NDArray[np.float64]] = field(default_factory=list)
    statics: dict[tuple[str, str], NDArray[np.float64]] = field(default_factory=dict)
    #: Why each selected frame is dropped ('': kept so far), beside :attr:`selected_t_ns`.
    frame_why: list[str] = field(default_factory=list)
    #: The selected frames that start a sequence: the first after an image dropped for its
    #: stamp (it may have been a frame), and whether the next one does.
    breaks: list[int] = field(default_factory=list)
    break_next: bool = False
    #: The messages dropped by reason, the first of each reason in words, the messages checked
    #: and dropped on each topic.
    drops: Drops = field(default_factory=Drops)
    first_dropped: dict[str, tuple[str, str]] = field(default_factory=dict)
    checked: dict[str, int] = field(default_factory=dict)
    bad: dict[str, int] = field(default_factory=dict)
    _maps: tuple[Any, Any] | None = None
    _last_image_ns: int | None = None

    def message(self, topic: str, msg: Any) -> None:
        t = self.topics
        if topic == t.image:
            self.image(msg)
        elif topic == t.imu:
            self.imu(msg)
        elif topic == t.info:
            self.camera_info(msg)
        if topic == t.reference:
            before = len(self.reference.t_ns)
            dropped = self.reference.message(t.reference_type, msg)
            self._count(topic, len(self.reference.t_ns) - before + len(dropped))
            for pose in dropped:
                self._drop(topic, pose.reason, pose.t_ns, pose.detail)
        if topic == TF_STATIC_TOPIC:
            for tf in msg.transforms:
                key = (str(tf.header.frame_id), str(tf.child_frame_id))
                self.statics[key] = matrix_from_transform(tf.transform)

    def _count(self, topic: str, n: int = 1) -> None:
        """Count ``n`` messages of ``topic`` checked."""
        self.checked[topic] = self.checked.get(topic, 0) + n

    def _drop(self, topic: str, reason: str, t_ns: int | None, detail: str) -> None:
        """Count one message of ``topic`` dropped for ``reason``; keep the first in words."""
        self.drops.add(reason, topic, t_ns, detail)
        key = reason if reason in self.drops.counts else OTHER_REASONS
        if key not in self.first_dropped:
            stamp = '' if t_ns is None else f' at stamp {t_ns} ns'
            self.first_dropped[key] = (topic, f'{topic}{stamp}: {detail}')
        self.bad[topic] = self.bad.get(topic, 0) + 1

    def image(self, msg: Any) -> None:
        topic = self.topics.image
        self.seen += 1
        try:
            t_ns = check_stamp(msg.header, 'image')
        except BadMessageError as bad:
            self._count(topic)
            self._drop(topic, bad.reason, None, str(bad))
            self.break_next = True
            return
        if self._last_image_ns is not None and t_ns <= self._last_image_ns:
            self._count(topic)
            self._drop(topic, STAMP_NOT_AFTER, t_ns,
                       f'the previous image is at {self._last_image_ns} ns')  # fmt: skip
            self.break_next = True
            return
        self._last_image_ns = t_ns
        if not self.selector.keep(t_ns):
            return
        self._count(topic)
        index = len(self.selected_t_ns)
        self.selected_t_ns.append(t_ns)
        self.frame_why.append('')
        if self.break_next:
            self.breaks.append(index)
            self.break_next = False
        try:
            pixels = any_image_to_numpy(msg)
            self._check_pixels(pixels, str(msg.header.frame_id))
        except BadMessageError as bad:
            self._lose_image(index, bad)
            return
        if self.camera is None and self.fixed_k is not None:
            self.camera = pinhole(self.fixed_k, pixels.shape[:2]).check('--intrinsics')
        self.held.append((index, pixels))
        if self.camera is not None:
            self._write_held()
        elif len(self.held) > MAX_HELD_IMAGES:
            raise XirvioError(
                f'{self.bag}: no CameraInfo on {self.topics.info} before {MAX_HELD_IMAGES} images '
                f'of {topic}; pass --intrinsics FX,FY,CX,CY'
            )

    def _lose_image(self, index: int, bad: BadMessageError) -> None:
        """Drop selected frame ``index`` for its image (counted as a message dropped)."""
        self.frame_why[index] = IMAGE_DROPPED
        self._drop(self.topics.image, bad.reason, self.selected_t_ns[index], str(bad))

    def _check_pixels(self, pixels: NDArray[np.uint8], frame: str) -> None:
        """Refuse an image of other channels than the first one's, or another camera's size."""
        channels = 1 if pixels.ndim == 2 else 3
        if self.channels is None:
            self.channels, self.camera_frame = channels, frame
        elif channels != self.channels:
            raise BadMessageError(
                f'image: {channels} channels, the earlier images {self.channels}',
                f'{channels} channels, the earlier images {self.channels}; a sequence is all '
                'grey or all colour',
            )
        cam = self.camera
        if cam is not None and pixels.shape[:2] != cam.size_hw:
            size = f'{pixels.shape[1]}x{pixels.shape[0]}'
            raise BadMessageError(
                f'image: {size} px, the camera {cam.width}x{cam.height}',
                f'{size} pixels (width x height), but its camera is {cam.width}x{cam.height}',
            )

    def camera_info(self, msg: Any) -> None:
        topic = str(self.topics.info)
        self._count(topic)
        t_ns = None
        try:
            t_ns = check_stamp(msg.header, 'camera_info')
            cam = camera_info_intrinsics(msg, f'{self.bag}: {topic} at stamp {t_ns} ns')
        except BadMessageError as bad:
            self._drop(topic, bad.reason, t_ns, str(bad))
            return
        if self.camera is None:
            self.camera = cam
            held, self.held = self.held, []
            for index, pixels in held:
                try:
                    self._check_pixels(pixels, str(self.camera_frame))
                except BadMessageError as bad:
                    self._lose_image(index, bad)
                else:
                    self.held.append((index, pixels))
            self._write_held()
        elif cam != self.camera:
            raise XirvioError(
                f'{self.bag}: {topic} at stamp {t_ns} ns: the camera changed ({cam.describe()}, '
                f'earlier {self.camera.describe()}); a sequence has one camera'
            )

    def _write_held(self) -> None:
        for index, pixels in self.held:
            image = self._undistorted(pixels)
            if image.ndim == 3:
                image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
            write_image_file(self.frames_dir / f'{index:06d}.png', image)
        self.held = []

    def _undistorted(self, pixels: NDArray[np.uint8]) -> NDArray[np.uint8]:
        cam = self.camera
        assert cam is not None
        if not cam.distortion:
            return pixels
        if self._maps is None:
            self._maps = undistortion_maps(cam)
        return np.asarray(cv2.remap(pixels, *self._maps, cv2.INTER_LINEAR), np.uint8)

    def imu(self, msg: Any) -> None:
        topic = self.topics.imu
        self._count(topic)
        try:
            t_ns = check_stamp(msg.header, 'imu')
        except BadMessageError as bad:
            self._drop(topic, bad.reason, None, str(bad))
            return
        sample = imu_to_numpy(msg)
        if not physical_imu(sample):
            reason = IMU_BEYOND if np.isfinite(sample).all() else IMU_NOT_FINITE
            self._drop(topic, reason, t_ns, f'sample {sample.tolist()}')
            return
        if self.imu_t_ns and t_ns <= self.imu_t_ns[-1]:
            self._drop(topic, IMU_STAMP_NOT_AFTER, t_ns,
                       f'the previous IMU sample is at {self.imu_t_ns[-1]} ns')  # fmt: skip
            return
        if self.imu_frame is None:
            self.imu_frame = str(msg.header.frame_id)
        self.imu_t_ns.append(t_ns)
        self.imu_samples.append(sample)


def undistortion_maps(cam: Intrinsics) -> tuple[Any, Any]:
    """Return ``cv2.remap``'s maps from ``cam``'s image to a pinhole of the same K and size."""
    k, d, size_wh = cam.k, np.array(cam.distortion), (cam.width, cam.height)
    if getattr(cam, 'fisheye', False):
        return cv2.fisheye.initUndistortRectifyMap(k, d, np.eye(3), k, size_wh, cv2.CV_32FC1)
    return cv2.initUndistortRectifyMap(k, d, None, k, size_wh, cv2.CV_32FC1)


@dataclass(frozen=True)
class _Frames:
    """Where the camera and the IMU sit, resolved after the pass, in words for the summary."""

    t_base_cam: NDArray[np.float64]
    t_body_cam: NDArray[np.float64]
    r_base_imu: NDArray[np.float64]
    extrinsic: str
    imu: str


def _resolve(p: _Pass, options: Bag2KittiOptions) -> _Frames:
    """Return the camera in the reference's body frame and the IMU's rotation in base_link."""
    resolver = ExtrinsicResolver(BASE_FRAME, options.t_base_cam, options.t_base_imu)
    resolver.resolve(static_lookup(p.statics), p.camera_frame, p.imu_frame, 0.0)
    if resolver.t_base_cam is None:
        raise XirvioError(
            f"{p.bag}: no {TF_STATIC_TOPIC} {BASE_FRAME} -> {p.camera_frame!r} (the images' "
            'frame); pass --extrinsic X Y Z QX QY QZ QW, the camera in base_link'
        )
    if resolver.r_base_imu is None:
        raise XirvioError(
            f"{p.bag}: no {TF_STATIC_TOPIC} {BASE_FRAME} -> {p.imu_frame!r} (the IMU's frame); "
            'pass --imu-extrinsic X Y Z QX QY QZ QW, the IMU in base_link'
        )
    body = p.reference.body or BASE_FRAME
    t_body_base = chain(p.statics, body, BASE_FRAME)
    if t_body_base is None:
        raise XirvioError(
            f'{p.bag}: the reference is the pose of {body!r}, but {TF_STATIC_TOPIC} does not '
            f'link it to {BASE_FRAME}'
        )
    return _Frames(
        resolver.t_base_cam,
        t_body_base @ resolver.t_base_cam,
        resolver.r_base_imu,
        resolver.camera_source.replace('parameter', '--extrinsic'),
        resolver.imu_source.replace('imu_extrinsic parameter', '--imu-extrinsic'),
    )


def _segments(ok: NDArray[np.bool_], breaks: list[int]) -> list[tuple[int, int]]:
    """Return the ``[start, stop)`` runs of True in ``ok``, split before each of ``breaks``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    out = []
    for a, b in zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True):
        cuts = [a, *sorted(i for i in breaks if a < i < b), b]
        out += list(zip(cuts[:-1], cuts[1:], strict=True))
    return out


def _drops(
    why: list[str], frame_t: NDArray[np.int64], imu_t: NDArray[np.int64], breaks: list[int]
) -> tuple[NDArray[np.bool_], dict[str, int]]:
    """Return which frames are kept, and the drops counted by reason."""
    reasons = list(why)
    for i, t in enumerate(frame_t.tolist()):
        if not reasons[i] and (imu_t.size < 2 or not imu_t[0] <= t <= imu_t[-1]):
            reasons[i] = NO_IMU
    ok = np.array([not r for r in reasons], dtype=bool)
    for a, b in _segments(ok, breaks):
        if b - a < 2:
            ok[a], reasons[a] = False, ALONE
    counts: dict[str, int] = {}
    for r in reasons:
        if r:
            counts[r] = counts.get(r, 0) + 1
    return ok, counts


def imu_rows(
    imu_t_ns: NDArray[np.int64], samples: NDArray[np.float64], frame_t_ns: NDArray[np.int64]
) -> NDArray[np.float64]:
    """
    Return the VSVIO ``.mat`` rows ``[(N - 1) * 10 + 1, 6]`` of frames ``frame_t_ns`` ``[N]``.

    Linear interpolation of ``samples`` ``[M, 6]`` (stamps ``imu_t_ns``, covering the frames)
    at the rows' stamps (:func:`~xirvio_ros.kitti.imu_mat.row_times_ns`): the samples the
    runtime's resampling takes, and the rows the trainer resamples again.
    """
    rows_t = row_times_ns(frame_t_ns, expected_rows(int(frame_t_ns.size)))
    x = (rows_t - imu_t_ns[0]).astype(np.float64)
    xp = (imu_t_ns - imu_t_ns[0]).astype(np.float64)
    return np.stack([np.interp(x, xp, samples[:, c]) for c in range(6)], axis=-1)


def _gap_steps(imu_t: NDArray[np.int64], frame_t: NDArray[np.int64]) -> int:
    """Return how many steps between ``frame_t`` span an IMU gap longer than the runtime's."""
    big = np.flatnonzero(np.diff(imu_t) > DEFAULT_MAX_IMU_GAP_NS)
    hit = np.zeros(max(frame_t.size - 1, 0), dtype=bool)
    for i in big.tolist():
        hit |= (frame_t[:-1] < imu_t[i + 1]) & (frame_t[1:] > imu_t[i])
    return int(hit.sum())


def _write_sequence(
    root: Path,
    name: str,
    p: _Pass,
    indices: range,
    poses: NDArray[np.float64],
    imu: tuple[NDArray[np.int64], NDArray[np.float64]],
    t_cam_base: NDArray[np.float64],
) -> float:
    """Write sequence ``name`` of the selected frames ``indices``; return its span [s]."""
    assert p.camera is not None
    seq = root / 'sequences' / name
    folder = seq / ('image_0' if p.channels == 1 else 'image_2')
    folder.mkdir(parents=True)
    for k, i in enumerate(indices):
        (p.frames_dir / f'{i:06d}.png').rename(folder / f'{k:06d}.png')
    t_ns = np.array([p.selected_t_ns[i] for i in indices], dtype=np.int64)
    write_times_ns(seq / 'times.txt', (t_ns - t_ns[0]).tolist())
    projection = np.concatenate([p.camera.k, np.zeros((3, 1))], axis=1)
    write_odometry_calib(seq / 'calib.txt', OdometryCalib(np.stack([projection] * 4), t_cam_base))
    write_rigid(seq / IMU_CALIB_NAME, np.eye(4))
    cam = poses[list(indices)]
    (root / 'poses').mkdir(exist_ok=True)
    write_poses(root / 'poses' / f'{name}.txt', se3_inverse(cam[0]) @ cam)
    (root / 'imus').mkdir(exist_ok=True)
    write_vsvio_imu(root / 'imus' / f'{name}.mat', imu_rows(imu[0], imu[1], t_ns))
    return (int(t_ns[-1]) - int(t_ns[0])) * 1e-9


def _read(reader: BagReader, p: _Pass, progress: bool) -> None:
    t = p.topics
    wanted = [x for x in (t.image, t.info, t.imu, t.reference) if x is not None]
    wanted += [TF_STATIC_TOPIC] if t.statics else []
    total = reader.topics[t.image].count
    with tqdm(total=total, unit='frame', desc=TOOL, disable=not progress, leave=False) as bar:
        for topic, _, msg in reader.messages(sorted(set(wanted))):
            p.message(topic, msg)
            if topic == t.image:
                bar.update(1)
    for topic in (t.image, t.info, t.imu, t.reference):
        _refuse_mostly_bad(p, topic)
    if p.camera is None:
        raise XirvioError(
            f'{p.bag}: no CameraInfo on {t.info}; pass --intrinsics FX,FY,CX,CY'
            if p.seen
            else f'{p.bag}: no image on {t.image}'
        )
    if not p.reference.t_ns:
        what = f'{TF_TOPIC} child frame {p.reference.child_frame!r}' if p.reference.child_frame \
            else t.reference  # fmt: skip
        raise XirvioError(f'{p.bag}: no reference pose on {what}')
    if not p.imu_t_ns:
        raise XirvioError(f'{p.bag}: no IMU sample on {t.imu}')


def _refuse_mostly_bad(p: _Pass, topic: str | None) -> None:
    """Refuse the bag when more than :data:`MOST_BAD` of ``topic``'s messages were dropped."""
    if topic is None:
        return
    bad, checked = p.bad.get(topic, 0), p.checked.get(topic, 0)
    if bad == 0 or bad <= MOST_BAD * checked:
        return
    counts = p.drops.counts
    why = '; '.join(
        f'{counts[reason]} {reason}, the first {text.removeprefix(topic + " ")}'
        for reason, (on, text) in p.first_dropped.items()
        if on == topic
    )
    raise XirvioError(
        f'{p.bag}: {bad} of the {checked} messages checked on {topic} are bad (more than '
        f'{MOST_BAD:.0%}): {why}'
    )


def _camera_words(p: _Pass, info: str | None) -> str:
    cam = p.camera
    assert cam is not None
    kind = 'grey' if p.channels == 1 else 'colour'
    where = info or '--intrinsics'
    text = f'{cam.width}x{cam.height} {kind}, fx {cam.fx:.6g} fy {cam.fy:.6g} cx {cam.cx:.6g} ' \
        f'cy {cam.cy:.6g} from {where}'  # fmt: skip
    if cam.distortion:
        text += '; undistorted to a pinhole of the same K (calib.txt has no distortion)'
    return text


def bag_to_kitti(
    bag: str | Path,
    out: str | Path,
    options: Bag2KittiOptions = Bag2KittiOptions(),
    overwrite: bool = False,
    progress: bool = True,
) -> Bag2KittiSummary:
    """
    Write the bag's frames, camera poses, IMU and calibration as a KITTI odometry layout.

    See the module doc for what is written and dropped.

    Raises
    ------
    XirvioError
        On a bag without the topics needed (named), an ``out`` that exists without
        ``overwrite`` (or was not written by bag2kitti), a topic with more than half its
        messages bad (the topic and the reasons named), extrinsics that are neither in
        ``/tf_static`` nor given, and a bag that leaves no sequence of two frames; nothing is
        left behind.

    """
    began = time.perf_counter()
    path, final = Path(bag), Path(out)
    with atomic_dir(
        final, overwrite, inputs=(path,), replaceable=owned_by(TOOL, KITTI_OUTPUT), tool=TOOL
    ) as work, BagReader(path) as reader:  # fmt: skip
        topics = _topics(reader, options)
        frames_dir = work / _FRAMES
        frames_dir.mkdir()
        child = options.gt_frame if topics.reference == TF_TOPIC else None
        reference = ReferenceStream(path, topics.reference, child)
        selector = FrameSelector(options.interval_ns)
        p = _Pass(path, topics, selector, frames_dir, reference, fixed_k=options.intrinsics)
        _read(reader, p, progress)
        summary = _write(work, p, options)
        shutil.rmtree(frames_dir)
    return Bag2KittiSummary(path=final, bag=path, seconds=time.perf_counter() - began, **summary)


def _write(work: Path, p: _Pass, options: Bag2KittiOptions) -> dict[str, Any]:
    """Write every sequence; return the summary's fields about them."""
    frames = _resolve(p, options)
    frame_t = np.array(p.selected_t_ns, dtype=np.int64)
    ref_t, ref_poses = p.reference.arrays()
    holes_ns = np.array(p.reference.holes_ns, dtype=np.int64)
    t_ref_body, why = reference_poses_at(ref_t, ref_poses, frame_t, options.max_gap_ns, holes_ns)
    why = [lost or no_ref for lost, no_ref in zip(p.frame_why, why, strict=True)]
    imu_t = np.array(p.imu_t_ns, dtype=np.int64)
    rot = frames.r_base_imu
    raw = np.array(p.imu_samples)
    samples = np.concatenate([raw[:, :3] @ rot.T, raw[:, 3:] @ rot.T], axis=1)
    ok, dropped = _drops(why, frame_t, imu_t, p.breaks)
    segments = _segments(ok, p.breaks)
    if not segments:
        reasons = '; '.join(f'{n} {r}' for r, n in dropped.items()) or 'no frame'
        raise XirvioError(f'{p.bag}: no two frames in a row to write ({reasons})')
    poses = t_ref_body @ frames.t_body_cam
    t_cam_base = se3_inverse(frames.t_base_cam)
    written, gap_steps = [], 0
    for j, (a, b) in enumerate(segments):
        name = f'{j:02d}'
        span = _write_sequence(work, name, p, range(a, b), poses, (imu_t, samples), t_cam_base)
        written.append((name, b - a, span))
        gap_steps += _gap_steps(imu_t, frame_t[a:b])
    notes = ()
    if gap_steps:
        notes = (
            f'note: {gap_steps} steps span an IMU gap over {DEFAULT_MAX_IMU_GAP_NS * 1e-6:.0f} ms '
            '(the rows are interpolated across it)',
        )
    rate = 1e9 / float(np.median(np.diff(imu_t))) if imu_t.size > 1 else 0.0
    ref = p.reference
    return {
        'image_topic': p.topics.image,
        'interval_ns': options.interval_ns,
        'seen': p.seen,
        'selected': len(p.selected_t_ns),
        'dropped': dropped,
        'sequences': written,
        'camera': _camera_words(p, p.topics.info),
        'reference': f'{ref.topic} ({len(ref.t_ns)} poses of {ref.body!r} in {ref.frame!r})',
        'imu': f'{p.topics.imu}, {imu_t.size} samples at {rate:.0f} Hz, rotated into '
        f'{BASE_FRAME} by {frames.imu}; written at 10 rows per frame interval',
        'extrinsic': frames.extrinsic,
        'notes': notes,
        'messages_dropped': dict(p.drops.counts),
        'first_dropped': {reason: text for reason, (_, text) in p.first_dropped.items()},
    }
