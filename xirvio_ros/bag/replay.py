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
``xirvio replay``: a bag through the node's runtime, without ROS, scored against its truth.

Any bag with one ``sensor_msgs/Image`` and one ``sensor_msgs/Imu`` topic works (or name them).
Messages are read in log-time order and fed to :class:`~xirvio_ros.runtime.worker.VioRuntime`
unthreaded (every frame is processed; as fast as the CPU allows; at the end, images still
waiting for IMU are released, degraded). Frames of reference, resolved once by an
:class:`~xirvio_ros.runtime.extrinsic.ExtrinsicResolver` from the bag's whole ``/tf_static``:

- camera: ``t_base_cam`` if given, else ``/tf_static`` ``base_link`` -> the first image's frame
  (chains of static transforms are followed), else the identity, with a warning;
- IMU: ``r_base_imu`` if given, else the rotation of ``/tf_static`` ``base_link`` -> the first
  IMU message's frame, else the identity, with a warning. The samples are rotated into the
  model's convention (x forward, y left, z up).

Camera: a model with a canonical camera warps every image from the bag's camera into it (see
:mod:`xirvio_ros.core.camera`): the intrinsics come from ``intrinsics`` (``fx, fy, cx, cy``; the
size from the images) if given, else from the ``sensor_msgs/CameraInfo`` topic beside the image
topic (``.../image_raw`` -> ``.../camera_info``, as image_transport pairs them) or
``camera_info_topic``; a change mid-bag rebuilds the warp between frames. Images wait for the
first CameraInfo, as for the frames below. A model from before the canonical camera needs none.

The bag is opened once and read in one pass. Until the frames can be resolved (every
``/tf_static`` message the bag counts read, and an image's and an IMU message's frame id where
they are needed), images and IMU samples are held back, as ``vio_node`` holds images back for
TF; then the runtime starts and gets them in the order read. In kitti2bag's bags and in bags
recorded live (``/tf_static`` is transient-local) that is the first few messages; a bag whose
``/tf_static`` comes late is held in memory up to it.

Every message is checked where it enters, as ``vio_node`` checks it: an image whose sizes, step
or encoding its data cannot hold, a stamp before 1970, an image stamp not after the previous
one, a CameraInfo that is no camera (focal lengths outside 1 to 1e6 px among them) and a
ground-truth pose that is not finite or whose quaternion is not of unit norm are dropped and
counted by reason (the summary lists them); the pass goes on. A bag that gives fewer estimates
than its images allow says why in its summary (:meth:`ReplaySummary.shortfall
<xirvio_ros.bag.summary.ReplaySummary.shortfall>`).

The output bag holds ``/xirvio/odom`` (``nav_msgs/Odometry``), ``/xirvio/policy_weights``
(``geometry_msgs/Vector3Stamped``: x flow, y imu_rotation, z imu_translation), ``/tf``
(``odom`` -> ``base_link``), built by the same functions as ``vio_node`` uses, and the input's
ground truth and ``/tf_static`` copied when it has them.

Scoring pairs each estimate (and the first frame, the odometry's origin) with the ground-truth
message of the same stamp (within 20 ms) on ``truth_topic`` (``nav_msgs/Odometry``,
``geometry_msgs/PoseStamped`` or ``PoseWithCovarianceStamped``; default kitti2bag's; a warning
when the bag lacks it) and computes t_rel and r_rel (KITTI, segments of 100 to 800 m: for a
shorter drive the summary says so instead), t_rmse, r_rmse, and the ATE (RMSE of the position,
both paths starting at the first scored frame, no alignment). The real-time factor is the
image stamps' span over the wall time of the pass (loading the model not included).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm
from xirvio_ros.bag.reader import BagReader, BagTopic
from xirvio_ros.bag.summary import consistency, ReplaySummary
from xirvio_ros.bag.writer import add_topic, open_writer
from xirvio_ros.core.camera import Intrinsics, pinhole
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import make_pose
from xirvio_ros.core.metrics import score_trajectory
from xirvio_ros.core.names import (
    BASE_FRAME,
    camera_info_topic,
    ODOM_FRAME,
    ODOM_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    WEIGHTS_TOPIC,
)
from xirvio_ros.core.names import KITTI_TRUTH_TOPIC as DEFAULT_TRUTH_TOPIC
from xirvio_ros.core.options import Adaptive
from xirvio_ros.files.checks import check_output
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.ownership import owned_by
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import (
    BadMessageError,
    camera_info_intrinsics,
    check_image,
    check_stamp,
    compressed_to_numpy,
    image_to_numpy,
    imu_to_numpy,
    is_compressed,
    matrix_from_transform,
    stamp_ns,
    truth_pose,
)
from xirvio_ros.runtime.engine import Engine
from xirvio_ros.runtime.estimator import Estimate
from xirvio_ros.runtime.extrinsic import ExtrinsicResolver, static_lookup
from xirvio_ros.runtime.sync import Drops
from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime


TRUTH_TYPES = {
    ts.ODOMETRY: lambda msg: msg.pose.pose,
    'geometry_msgs/msg/PoseWithCovarianceStamped': lambda msg: msg.pose.pose,
    'geometry_msgs/msg/PoseStamped': lambda msg: msg.pose,
}

#: A message read: (log time, topic, message).
_Read = tuple[int, str, Any]


def _only(
    topics: dict[str, Any], msgtype: str | tuple[str, ...], given: str | None, what: str, bag: Path
) -> str:
    types = (msgtype,) if isinstance(msgtype, str) else msgtype
    named = ' or '.join(types)
    if given is not None:
        if given not in topics:
            raise XirvioError(f'{bag}: no topic {given}')
        if topics[given].msgtype not in types:
            raise XirvioError(f'{bag}: {given} is {topics[given].msgtype}, not {named}')
        return given
    found = [t for t, info in topics.items() if info.msgtype in types]
    if len(found) != 1:
        raise XirvioError(
            f'{bag}: {len(found)} {named} topics ({", ".join(found) or "none"}); '
            f'choose the {what} topic'
        )
    return found[0]


def _add_transforms(transforms: dict[tuple[str, str], NDArray[np.float64]], msg: Any) -> None:
    for tf in msg.transforms:
        transforms[(tf.header.frame_id, tf.child_frame_id)] = matrix_from_transform(tf.transform)


def static_transforms(bag: str | Path) -> dict[tuple[str, str], NDArray[np.float64]]:
    """Return every ``(parent, child) -> T_parent_child`` of the bag's ``/tf_static``."""
    out: dict[tuple[str, str], NDArray[np.float64]] = {}
    with BagReader(bag) as reader:
        if TF_STATIC_TOPIC in reader.topics:
            for _, _, msg in reader.messages([TF_STATIC_TOPIC]):
                _add_transforms(out, msg)
    return out


class _Pass:
    """
    The one pass over the bag: the frames first, then the runtime (module doc).

    ``start(t_base_cam, r_base_imu)`` loads the runtime; image, IMU and camera messages read
    before the frames (and, for a model that needs it, the camera) are resolved wait in
    ``held`` and reach it in the order read. ``fixed_k``: the images' ``(fx, fy, cx, cy)``
    given by the user (the size from the first image), instead of CameraInfo messages.
    Messages that cannot be used are dropped where they enter, counted in ``drops`` (the
    runtime counts into it too).
    """

    def __init__(
        self,
        resolver: ExtrinsicResolver,
        statics_expected: int,
        start: Callable[
            [NDArray[np.float64] | None, NDArray[np.float64] | None, Drops], VioRuntime
        ],
        bar: Any,
        needs_camera: bool = False,
        fixed_k: tuple[float, float, float, float] | None = None,
        bag: Path = Path('bag'),
        topic: str = 'image',
    ) -> None:
        self.bag, self.topic = bag, topic  # named where a message is dropped
        self.camera_known = not needs_camera
        self.fixed_k = fixed_k if needs_camera else None
        self.resolver = resolver
        self.statics: dict[tuple[str, str], NDArray[np.float64]] = {}
        self.statics_left = statics_expected
        self.camera_frame: str | None = None
        self.imu_frame: str | None = None
        self.held: list[tuple[str, int | None, Any]] = []  # (kind, image stamp, message)
        self.runtime: VioRuntime | None = None
        self.estimates: list[Estimate] = []
        self.warnings: list[str] = []
        self.drops = Drops()
        self.images_dropped = 0
        #: The last CameraInfo refused, in words ('' : none).
        self.info_refused = ''
        self._start = start
        self._bar = bar
        if resolver.done:  # both given: nothing to read first
            self._begin()

    def static(self, msg: Any) -> None:
        _add_transforms(self.statics, msg)
        self.statics_left -= 1
        self._begin_when_ready()

    def _drop(self, bad: BadMessageError, what: str, msg: Any) -> None:
        self.drops.add(bad.reason, f'{self.bag}: {what}', stamp_ns(msg.header), str(bad))

    def image(self, msg: Any) -> int | None:
        """Take an image message; return its stamp, or None when it was dropped (counted)."""
        try:
            t_ns = check_stamp(msg.header, 'image')
            if is_compressed(msg):  # decoded now: its size is in its data only
                msg = compressed_to_numpy(msg), msg.header.frame_id
            else:
                check_image(msg)  # sizes against the data, before anything is allocated
        except BadMessageError as bad:
            self._drop(bad, f'{self.topic}: the image', msg)
            self.images_dropped += 1
            return None
        frame_id, size_hw = (
            (msg[1], msg[0].shape[:2])
            if isinstance(msg, tuple)
            else (msg.header.frame_id, (int(msg.height), int(msg.width)))
        )
        if self.camera_frame is None:
            self.camera_frame = frame_id
        if self.fixed_k is not None:  # the user's intrinsics, at the images' size
            cam = pinhole(self.fixed_k, size_hw)
            self.fixed_k = None
            self.camera(cam.check('--intrinsics'))
        self._take('image', t_ns, msg)
        return t_ns

    def imu(self, topic: str, msg: Any) -> None:
        try:
            check_stamp(msg.header, 'imu')
        except BadMessageError as bad:
            self._drop(bad, f'{topic}: the IMU message', msg)
            return
        if self.imu_frame is None:
            self.imu_frame = msg.header.frame_id
        self._take('imu', None, msg)

    def camera_info(self, topic: str, msg: Any) -> None:
        """Take a CameraInfo message: its camera, or dropped and counted when it is none."""
        where = f'{self.bag}: {topic} at stamp {stamp_ns(msg.header)} ns'
        try:
            cam = camera_info_intrinsics(msg, where)
        except BadMessageError as bad:
            self._drop(bad, f'{topic}: the CameraInfo', msg)
            self.info_refused = str(bad)
            return
        self.camera(cam)

    def truth(self, topic: str, msg: Any, pose: Any) -> NDArray[np.float64] | None:
        """Return a ground-truth message's pose; None (dropped, counted) when it is no pose."""
        try:
            return truth_pose(pose, f'{self.bag}: {topic} at stamp {stamp_ns(msg.header)} ns')
        except BadMessageError as bad:
            self._drop(bad, f'{topic}: the ground truth', msg)
            return None

    def camera(self, cam: Intrinsics) -> None:
        """Take the images' camera: from a CameraInfo message, or ``fixed_k``."""
        self.camera_known = True
        self._take('camera', None, cam)

    def _take(self, kind: str, image_t_ns: int | None, msg: Any) -> None:
        if self.runtime is None:
            self.held.append((kind, image_t_ns, msg))
            self._begin_when_ready()
        else:
            self._feed(kind, image_t_ns, msg)

    def _feed(self, kind: str, image_t_ns: int | None, msg: Any) -> None:
        assert self.runtime is not None
        if kind == 'image':
            assert image_t_ns is not None
            where = f'{self.bag}: {self.topic}: the image'  # its stamp not after the previous
            px = msg[0] if isinstance(msg, tuple) else image_to_numpy(msg)  # checked on entry
            self.runtime.add_image(image_t_ns, px, where)
            self._bar.update(1)
        elif kind == 'camera':
            self.runtime.set_camera(msg)
        else:
            self.runtime.add_imu(stamp_ns(msg.header), imu_to_numpy(msg))
        self.estimates += self.runtime.poll()

    def _begin_when_ready(self) -> None:
        if self.runtime is not None or self.statics_left > 0 or not self.camera_known:
            return
        waiting = self.resolver.waiting_for()
        if 'camera' in waiting and self.camera_frame is None:
            return
        if 'IMU' in waiting and self.imu_frame is None:
            return
        self._begin()

    def _begin(self) -> None:
        """Resolve the frames from what was read (warn for what stays unknown), then start."""
        r = self.resolver
        r.resolve(static_lookup(self.statics), self.camera_frame, self.imu_frame, 0.0)
        if r.t_base_cam is None and self.camera_frame is not None:
            self.warnings.append(
                f'no {TF_STATIC_TOPIC} {BASE_FRAME} -> {self.camera_frame!r}: camera extrinsic '
                'taken as the identity (pass --extrinsic)'
            )
        if 'IMU' in r.waiting_for():
            self.warnings.append(
                f'no {TF_STATIC_TOPIC} {BASE_FRAME} -> {self.imu_frame!r}: IMU taken as already '
                'x forward, y left, z up (pass --imu-extrinsic)'
            )
        self.runtime = self._start(r.t_base_cam, r.r_base_imu, self.drops)
        held, self.held = self.held, []
        for item in held:
            self._feed(*item)

    def finish(
        self, bag: Path, image_topic: str, imu_topic: str, info_topic: str | None = None
    ) -> VioRuntime:
        """Start the runtime if the bag ended first, release the last images, return it."""
        if self.runtime is None and self.camera_frame is None:
            if self.images_dropped:  # every image was dropped: the summary says why
                self._begin()
            else:
                raise XirvioError(f'{bag}: no message on {image_topic}; nothing to replay')
        if self.runtime is None and not self.camera_known:
            if self.info_refused:
                refused = sum(
                    n for r, n in self.drops.counts.items() if r.startswith('camera_info')
                )
                raise XirvioError(
                    f'{bag}: no usable sensor_msgs/CameraInfo on {info_topic}: {refused} '
                    f'refused (the last: {self.info_refused}); the model warps images into its '
                    'camera and needs theirs (pass --intrinsics fx,fy,cx,cy)'
                )
            raise XirvioError(
                f'{bag}: no sensor_msgs/CameraInfo message on {info_topic}: the model warps '
                'images into its camera and needs theirs (pass --intrinsics fx,fy,cx,cy)'
            )
        if self.runtime is None:
            waiting = self.resolver.waiting_for()
            for what, frame, topic in (
                ('camera', self.camera_frame, image_topic),
                ('IMU', self.imu_frame, imu_topic),
            ):
                if what in waiting and frame is None:
                    raise XirvioError(f'{bag}: no message on {topic}; nothing to replay')
            self._begin()  # the bag held fewer /tf_static messages than it counts
        assert self.runtime is not None
        self.runtime.flush()  # the last image may wait for IMU that the bag does not have
        self.estimates += self.runtime.poll()
        return self.runtime


#: The mark of replay's output bag and of its plots folder
#: (:func:`xirvio_ros.files.ownership.not_owned`).
TOOL = 'replay'


def replay(
    bag: str | Path,
    model: str | Path,
    out: str | Path | None = None,
    *,
    iterations: int | None = None,
    samples: int = 1,
    device: str = 'auto',
    image_topic: str | None = None,
    imu_topic: str | None = None,
    truth_topic: str | None = DEFAULT_TRUTH_TOPIC,
    t_base_cam: np.ndarray | None = None,
    r_base_imu: np.ndarray | None = None,
    seed: int | None = 0,
    overwrite: bool = False,
    progress: bool = True,
    camera_info_topic: str | None = None,
    intrinsics: tuple[float, float, float, float] | None = None,
    adaptive: Adaptive | None = None,
    native_iterations: bool = True,
    rest_detection: bool = True,
    frame_selection: bool = True,
) -> ReplaySummary:
    """
    Replay ``bag`` through the runtime with ``model``; write ``out`` when given.

    ``intrinsics`` (``fx, fy, cx, cy``) or ``camera_info_topic`` (default: the one beside the
    image topic) give the images' camera (module doc). ``adaptive``: stop each window's
    iterations once the critic has converged (``iterations`` is the cap); the summary says how
    many ran. ``native_iterations``: G_T's iterations by the compiled kernel where it can
    (:mod:`xirvio_ros.modelfile.native`; the summary says which ran them). ``rest_detection``:
    hold the pose at rest and learn the gyro's bias there (:mod:`xirvio_ros.runtime.rest`).
    ``frame_selection``: use the frames at the model's trained interval (False: every frame, as
    a step of that interval; :mod:`xirvio_ros.core.frames`). With the default ``truth_topic``
    absent, the bag's one pose topic is the truth, if it has exactly one (``xirvio
    euroc2bag``'s).
    """
    bag = Path(bag)
    if out is not None:  # before the pass: a refused output fails at once
        check_output(out, overwrite, (bag, model), replaceable=owned_by(TOOL, 'a rosbag2 folder'))
    with BagReader(bag) as reader:
        topics = reader.topics
        img_topic = _only(topics, ts.IMAGE_TYPES, image_topic, 'image', bag)
        imu_t = _only(topics, ts.IMU, imu_topic, 'IMU', bag)
        warnings = []
        truth_t = truth_topic if truth_topic in topics else None
        odoms = [t for t, i in topics.items() if i.msgtype in TRUTH_TYPES and t != ODOM_TOPIC]
        if truth_t is None and truth_topic == DEFAULT_TRUTH_TOPIC and len(odoms) == 1:
            truth_t = odoms[0]  # the bag's one pose topic (another converter's ground truth)
            warnings.append(
                f"ground truth from {truth_t}, the bag's one pose topic (no {truth_topic}; "
                '--gt-topic names another)'
            )
        if truth_topic is not None and truth_t is None:
            warnings.append(
                f'no ground truth: the bag has no {truth_topic} (pose topics: '
                f'{", ".join(odoms) or "none"}; pass --gt-topic)'
            )
        elif truth_t is not None and topics[truth_t].msgtype not in TRUTH_TYPES:
            raise XirvioError(
                f'{bag}: ground truth {truth_t} is {topics[truth_t].msgtype}; expected one of '
                f'{", ".join(TRUTH_TYPES)}'
            )

        # A bad model is refused before the pass.
        engine = Engine(Path(model), device, native=native_iterations)
        needs_camera = engine.view is not None
        info_t = _camera_info_topic(
            topics, img_topic, camera_info_topic, intrinsics, needs_camera, bag
        )

        def start(
            cam: NDArray[np.float64] | None, imu_rot: NDArray[np.float64] | None, drops: Drops
        ) -> VioRuntime:
            cfg = RuntimeConfig(
                Path(model),
                device=device,
                iterations=iterations,
                mc_samples=samples,
                t_base_cam=cam,
                r_base_imu=imu_rot,
                seed=seed,
                threaded=False,
                adaptive=adaptive,
                native_iterations=native_iterations,
                rest_detection=rest_detection,
                frame_selection=frame_selection,
            )
            return VioRuntime(cfg, engine=engine, drops=drops)

        t_base_imu = None if r_base_imu is None else make_pose(r_base_imu, np.zeros(3))
        resolver = ExtrinsicResolver(BASE_FRAME, t_base_cam, t_base_imu)
        has_statics = TF_STATIC_TOPIC in topics
        copy = [t for t in (truth_t, TF_STATIC_TOPIC) if t is not None and t in topics]
        pose_of = TRUTH_TYPES[topics[truth_t].msgtype] if truth_t else None
        truth: dict[int, np.ndarray] = {}
        copied: list[_Read] = []
        image_stamps: list[int] = []
        images_read = 0
        bar = tqdm(
            total=topics[img_topic].count, unit='frame', desc='replay', disable=not progress
        )
        began = time.perf_counter()
        with bar:
            run = _Pass(
                resolver, topics[TF_STATIC_TOPIC].count if has_statics else 0, start, bar,
                needs_camera, intrinsics, bag, img_topic,
            )  # fmt: skip
            wanted = [img_topic, imu_t] + [t for t in copy if t != img_topic]
            wanted += [info_t] if info_t is not None else []
            for topic, t_log, msg in reader.messages(wanted):
                if topic == info_t:
                    run.camera_info(topic, msg)
                elif topic == imu_t:
                    run.imu(topic, msg)
                elif topic == img_topic:
                    images_read += 1
                    taken = run.image(msg)
                    image_stamps += [taken] if taken is not None else []
                if topic == truth_t and pose_of is not None:
                    pose = run.truth(topic, msg, pose_of(msg))
                    if pose is not None:
                        truth[stamp_ns(msg.header)] = pose
                if topic == TF_STATIC_TOPIC:
                    run.static(msg)
                if out is not None and topic in copy:
                    copied.append((t_log, topic, msg))
            runtime = run.finish(bag, img_topic, imu_t, info_t)
    seconds = time.perf_counter() - began  # the model was loaded before
    estimates = run.estimates
    warnings += run.warnings
    stats = runtime.stats()
    runtime.close()
    warnings += list(stats.warnings)
    origin_ns = min(image_stamps) if image_stamps else None
    points = [(t, p) for e in estimates for t, p in (e.extra or [(e.t_ns, e.pose)])]
    score = score_trajectory(points, truth, origin_ns)
    cons = consistency(estimates, truth, origin_ns)
    path = None
    if out is not None:
        path = Path(out)
        _write(path, estimates, topics, copy, copied, overwrite, (bag, Path(model)))
    span = (max(image_stamps) - min(image_stamps)) * 1e-9 if image_stamps else 0.0
    return ReplaySummary(
        estimates, truth, score.metrics, stats, seconds, span, path, matched=score.matched,
        ate_m=score.ate_m, truth_length_m=score.truth_length_m, warnings=warnings,
        consistency=cons, dropped=dict(run.drops.counts), last_dropped=run.drops.last,
        images_read=images_read, window_steps=engine.steps,
    )  # fmt: skip


def _camera_info_topic(
    topics: dict[str, BagTopic],
    image_topic: str,
    given: str | None,
    intrinsics: tuple[float, float, float, float] | None,
    needs_camera: bool,
    bag: Path,
) -> str | None:
    """Return the CameraInfo topic replay reads (None: none needed or ``intrinsics`` given)."""
    if not needs_camera or intrinsics is not None:
        return None
    topic = given or camera_info_topic(image_topic)
    if topic not in topics:
        infos = [t for t, i in topics.items() if i.msgtype == ts.CAMERA_INFO]
        raise XirvioError(
            f'{bag}: no camera intrinsics: the model warps images into its camera and the bag '
            f'has no {topic} (CameraInfo topics: {", ".join(infos) or "none"}); pass '
            '--camera-info-topic TOPIC or --intrinsics fx,fy,cx,cy'
        )
    if topics[topic].msgtype != ts.CAMERA_INFO:
        raise XirvioError(f'{bag}: {topic} is {topics[topic].msgtype}, not {ts.CAMERA_INFO}')
    return topic


def _write(
    out: Path,
    estimates: list[Estimate],
    topics: dict[str, BagTopic],
    copy: list[str],
    copied: list[_Read],
    overwrite: bool,
    inputs: tuple[Path, ...] = (),
) -> None:
    """Write the estimates, then ``copied`` (the input's ``copy`` topics, in log order)."""
    mark = owned_by(TOOL, 'a rosbag2 folder')
    with atomic_dir(out, overwrite, False, inputs, mark, tool=TOOL) as work:
        writer = open_writer(work)
        with writer:
            c_odom = add_topic(writer, ODOM_TOPIC, ts.ODOMETRY)
            c_w = add_topic(writer, WEIGHTS_TOPIC, ts.VECTOR3_STAMPED)
            c_tf = add_topic(writer, TF_TOPIC, ts.TF_MESSAGE)
            copies = {t: add_topic(writer, t, topics[t].msgtype, topics[t].qos) for t in copy}
            types = m.rosbags_types()
            for e in estimates:
                odom = m.odometry_msg(types, e, ODOM_FRAME, BASE_FRAME)
                writer.write(c_odom, e.t_ns, ts.serialize(odom, ts.ODOMETRY))
                vec = m.weights_msg(types, e, BASE_FRAME)
                writer.write(c_w, e.t_ns, ts.serialize(vec, ts.VECTOR3_STAMPED))
                tf = m.tf_message(types, [m.transform_msg(types, e, ODOM_FRAME, BASE_FRAME)])
                writer.write(c_tf, e.t_ns, ts.serialize(tf, ts.TF_MESSAGE))
            for t_log, topic, msg in copied:
                writer.write(copies[topic], t_log, ts.serialize(msg, topics[topic].msgtype))
