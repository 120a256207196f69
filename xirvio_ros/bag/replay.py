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
waiting for IMU are released, degraded). Frames of reference:

- camera: ``t_base_cam`` if given, else ``/tf_static`` ``base_link`` -> the image's frame
  (chains of static transforms are followed), else the identity, with a warning;
- IMU: ``r_base_imu`` if given, else the rotation of ``/tf_static`` ``base_link`` -> the IMU's
  frame, else the identity, with a warning. The samples are rotated into the model's
  convention (x forward, y left, z up).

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
image stamps' span over the wall time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import time
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from tqdm import tqdm
from xirvio_ros.bag.reader import bag_topics, iter_messages
from xirvio_ros.errors import XirvioError
from xirvio_ros.fsutil import atomic_dir
from xirvio_ros.geometry import make_pose, matrix_from_quat_xyzw, se3_inverse
from xirvio_ros.messages import build as m
from xirvio_ros.messages.convert import image_to_numpy, imu_to_numpy, stamp_ns
from xirvio_ros.messages.estimate import odometry_msg, rosbags_types, transform_msg, weights_msg
from xirvio_ros.metrics import ate_m, evaluate, Metrics
from xirvio_ros.names import (
    BASE_FRAME,
    ODOM_FRAME,
    ODOM_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    WEIGHTS_TOPIC,
)
from xirvio_ros.names import KITTI_TRUTH_TOPIC as DEFAULT_TRUTH_TOPIC
from xirvio_ros.runtime.estimator import Estimate
from xirvio_ros.runtime.worker import RuntimeConfig, RuntimeStats, VioRuntime


MATCH_NS = 20_000_000
#: The shortest KITTI segment: t_rel and r_rel need a drive at least this long.
MIN_SEGMENT_M = 100.0
TRUTH_TYPES = {
    m.ODOMETRY: lambda msg: msg.pose.pose,
    'geometry_msgs/msg/PoseWithCovarianceStamped': lambda msg: msg.pose.pose,
    'geometry_msgs/msg/PoseStamped': lambda msg: msg.pose,
}


def _only(topics: dict[str, Any], msgtype: str, given: str | None, what: str, bag: Path) -> str:
    if given is not None:
        if given not in topics:
            raise XirvioError(f'{bag}: no topic {given}')
        if topics[given].msgtype != msgtype:
            raise XirvioError(f'{bag}: {given} is {topics[given].msgtype}, not {msgtype}')
        return given
    found = [t for t, info in topics.items() if info.msgtype == msgtype]
    if len(found) != 1:
        raise XirvioError(
            f'{bag}: {len(found)} {msgtype} topics ({", ".join(found) or "none"}); '
            f'choose the {what} topic'
        )
    return found[0]


def static_transforms(bag: Path) -> dict[tuple[str, str], np.ndarray]:
    """Return every ``(parent, child) -> T_parent_child`` of the bag's ``/tf_static``."""
    if TF_STATIC_TOPIC not in bag_topics(bag):
        return {}
    out = {}
    for _, _, msg in iter_messages(bag, [TF_STATIC_TOPIC]):
        for tf in msg.transforms:
            out[(tf.header.frame_id, tf.child_frame_id)] = m.matrix_from_transform(tf.transform)
    return out


def chain(
    transforms: dict[tuple[str, str], np.ndarray], parent: str, child: str
) -> np.ndarray | None:
    """Return ``T_parent_child`` through any chain of ``transforms`` (either way), or None."""
    if parent == child:
        return np.eye(4)
    edges: dict[str, list[tuple[str, np.ndarray]]] = {}
    for (a, b), t in transforms.items():
        edges.setdefault(a, []).append((b, t))
        edges.setdefault(b, []).append((a, se3_inverse(t)))
    todo, seen = [(parent, np.eye(4))], {parent}
    while todo:
        frame, t_parent_frame = todo.pop(0)
        for nxt, t in edges.get(frame, []):
            if nxt in seen:
                continue
            if nxt == child:
                return t_parent_frame @ t
            seen.add(nxt)
            todo.append((nxt, t_parent_frame @ t))
    return None


def _extrinsic(bag: Path, frame_id: str) -> np.ndarray | None:
    """Return ``T_base_frame`` from the bag's ``/tf_static``, or None when it has none."""
    return chain(static_transforms(bag), BASE_FRAME, frame_id)


@dataclass
class ReplaySummary:
    """What a replay did and how well."""

    estimates: list[Estimate]
    truth: dict[int, np.ndarray]
    metrics: Metrics | None
    stats: RuntimeStats
    seconds: float
    bag_seconds: float  # the span of the image stamps
    out: Path | None
    matched: int = 0
    ate_m: float = float('nan')
    truth_length_m: float = 0.0
    warnings: list[str] = field(default_factory=list)

    @property
    def real_time_factor(self) -> float:
        """Return the image span over the wall time (above 1: faster than real time)."""
        return self.bag_seconds / max(self.seconds, 1e-9)

    def lines(self) -> list[str]:
        """Return the human-readable report."""
        s = self.stats
        out = [
            f'replayed {s.images} images and {s.imu} IMU messages in {self.seconds:.1f} s '
            f'({self.real_time_factor:.2f}x real time over {self.bag_seconds:.1f} s of images): '
            f'{len(self.estimates)} estimates, {s.dropped_frames} dropped, '
            f'{s.degraded_steps} degraded steps ({s.bridged_steps} bridged), {s.resets} resets, '
            f'{s.errors} errors',
        ]
        if self.metrics is not None:
            mt = self.metrics
            rmse = f't_rmse {mt.t_rmse:.4f} m, r_rmse {mt.r_rmse:.4f} deg, ATE {self.ate_m:.3f} m'
            head = (
                f'  against the ground truth ({self.matched} frames, {self.truth_length_m:.1f} m)'
            )
            if mt.segments:
                out.append(
                    f'{head}: t_rel {mt.t_rel:.2f} %, r_rel {mt.r_rel:.2f} deg/100 m, {rmse}'
                )
            else:
                out.append(
                    f'{head}: {rmse}; no t_rel/r_rel: they need a drive of at least '
                    f'{MIN_SEGMENT_M:.0f} m (KITTI segments are 100 to 800 m)'
                )
        out += [f'  warning: {w}' for w in self.warnings]
        if self.out is not None:
            out.append(f'  wrote {self.out}')
        return out


def _trajectory_pairs(
    estimates: list[Estimate], truth: dict[int, np.ndarray], origin: tuple[int, np.ndarray] | None
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    stamps = np.array(sorted(truth))
    est_poses, gt_poses, used = [], [], []
    points = [origin] if origin is not None else []
    points += [(t, p) for e in estimates for t, p in (e.extra or [(e.t_ns, e.pose)])]
    for t, pose in points:
        if stamps.size == 0:
            break
        j = int(np.argmin(np.abs(stamps - t)))
        if abs(int(stamps[j]) - t) <= MATCH_NS:
            est_poses.append(pose)
            gt_poses.append(truth[int(stamps[j])])
            used.append(t)
    return np.array(gt_poses), np.array(est_poses), used


def _first_message(bag: Path, topic: str) -> Any:
    """Return the first message of ``topic``; an empty topic is a :class:`XirvioError`."""
    for _, _, msg in iter_messages(bag, [topic]):
        return msg
    raise XirvioError(f'{bag}: no message on {topic}; nothing to replay')


def _frames(
    bag: Path,
    topics: dict[str, Any],
    img_topic: str,
    imu_topic: str,
    t_base_cam: np.ndarray | None,
    r_base_imu: np.ndarray | None,
) -> tuple[np.ndarray | None, np.ndarray | None, list[str]]:
    """Resolve the camera extrinsic and the IMU rotation (module doc), with warnings."""
    warnings = []
    statics = static_transforms(bag) if t_base_cam is None or r_base_imu is None else {}
    if t_base_cam is None:
        cam_frame = _first_message(bag, img_topic).header.frame_id
        t_base_cam = chain(statics, BASE_FRAME, cam_frame)
        if t_base_cam is None:
            warnings.append(
                f'no {TF_STATIC_TOPIC} {BASE_FRAME} -> {cam_frame!r}: camera extrinsic taken '
                'as the identity (pass --extrinsic)'
            )
    if r_base_imu is None:
        imu_frame = _first_message(bag, imu_topic).header.frame_id
        t_base_imu = chain(statics, BASE_FRAME, imu_frame)
        if t_base_imu is None:
            warnings.append(
                f'no {TF_STATIC_TOPIC} {BASE_FRAME} -> {imu_frame!r}: IMU taken as already x '
                'forward, y left, z up (pass --imu-extrinsic)'
            )
        else:
            r_base_imu = t_base_imu[:3, :3]
    return t_base_cam, r_base_imu, warnings


def pose_from_list(values: list[float]) -> np.ndarray:
    """
    Return ``[4, 4]`` from ``[x, y, z, qx, qy, qz, qw]`` (the quaternion is normalised).

    Raises
    ------
    XirvioError
        For another length, a non-finite number or a zero quaternion.

    """
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (7,) or not np.isfinite(v).all() or np.linalg.norm(v[3:]) < 1e-9:
        raise XirvioError(f'a pose is x y z qx qy qz qw (a non-zero quaternion), got {values}')
    return make_pose(matrix_from_quat_xyzw(v[3:] / np.linalg.norm(v[3:])), v[:3])


def _rows(a: np.ndarray | None) -> tuple[tuple[float, ...], ...] | None:
    return None if a is None else tuple(tuple(float(v) for v in row) for row in a)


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
) -> ReplaySummary:
    """Replay ``bag`` through the runtime with ``model``; write ``out`` when given."""
    bag = Path(bag)
    topics = bag_topics(bag)
    img_topic = _only(topics, m.IMAGE, image_topic, 'image', bag)
    imu_t = _only(topics, m.IMU, imu_topic, 'IMU', bag)
    warnings = []
    truth_t = truth_topic if truth_topic in topics else None
    if truth_topic is not None and truth_t is None:
        odoms = [t for t, i in topics.items() if i.msgtype in TRUTH_TYPES]
        warnings.append(
            f'no ground truth: the bag has no {truth_topic} (pose topics: '
            f'{", ".join(odoms) or "none"}; pass --gt-topic)'
        )
    elif truth_t is not None and topics[truth_t].msgtype not in TRUTH_TYPES:
        raise XirvioError(
            f'{bag}: ground truth {truth_t} is {topics[truth_t].msgtype}; expected one of '
            f'{", ".join(TRUTH_TYPES)}'
        )
    t_base_cam, r_base_imu, frame_warnings = _frames(
        bag, topics, img_topic, imu_t, t_base_cam, r_base_imu
    )
    warnings += frame_warnings
    cfg = RuntimeConfig(
        Path(model),
        device=device,
        iterations=iterations,
        mc_samples=samples,
        t_base_cam=_rows(t_base_cam),
        r_base_imu=_rows(r_base_imu),
        seed=seed,
        threaded=False,
    )
    runtime = VioRuntime(cfg)
    estimates: list[Estimate] = []
    truth: dict[int, np.ndarray] = {}
    wanted = [img_topic, imu_t] + ([truth_t] if truth_t else [])
    pose_of = TRUTH_TYPES[topics[truth_t].msgtype] if truth_t else None
    began = time.perf_counter()
    image_stamps: list[int] = []
    bar = tqdm(total=topics[img_topic].count, unit='frame', desc='replay', disable=not progress)
    with bar:
        for topic, _, msg in iter_messages(bag, wanted):
            if topic == imu_t:
                runtime.add_imu(stamp_ns(msg.header), imu_to_numpy(msg))
            elif topic == img_topic:
                image_stamps.append(stamp_ns(msg.header))
                runtime.add_image(image_stamps[-1], image_to_numpy(msg))
                bar.update(1)
            elif pose_of is not None:
                truth[stamp_ns(msg.header)] = m.matrix_from_pose(pose_of(msg))
            estimates += runtime.poll()
    runtime.flush()  # the last image may wait for IMU that the bag does not have
    estimates += runtime.poll()
    seconds = time.perf_counter() - began
    stats = runtime.stats()
    runtime.close()
    warnings += list(stats.warnings)
    origin = (min(image_stamps), np.eye(4)) if image_stamps else None
    gt, est, used = _trajectory_pairs(estimates, truth, origin)
    metrics, ate, length = None, float('nan'), 0.0
    if len(used) > 1:
        metrics = evaluate(gt, est)
        ate = ate_m(gt, est)
        length = float(np.sum(np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1)))
    path = None
    if out is not None:
        path = Path(out)
        copy = [t for t in (truth_t, TF_STATIC_TOPIC) if t is not None and t in topics]
        _write(bag, path, estimates, copy, overwrite)
    span = (max(image_stamps) - min(image_stamps)) * 1e-9 if image_stamps else 0.0
    return ReplaySummary(
        estimates, truth, metrics, stats, seconds, span, path, matched=len(used), ate_m=ate,
        truth_length_m=length, warnings=warnings,
    )  # fmt: skip


def _write(
    src: Path, out: Path, estimates: list[Estimate], copy: list[str], overwrite: bool
) -> None:
    have = bag_topics(src)
    copy = [t for t in copy if t in have]
    with atomic_dir(out, overwrite, create=False) as work:
        writer = Writer(work, version=9, storage_plugin=StoragePlugin.MCAP)
        with writer:
            qos = [m.QOS_DEFAULT]
            c_odom = writer.add_connection(
                ODOM_TOPIC, m.ODOMETRY, typestore=m.TYPESTORE, offered_qos_profiles=qos
            )
            c_w = writer.add_connection(
                WEIGHTS_TOPIC, m.VECTOR3_STAMPED, typestore=m.TYPESTORE, offered_qos_profiles=qos
            )
            c_tf = writer.add_connection(
                TF_TOPIC, m.TF_MESSAGE, typestore=m.TYPESTORE, offered_qos_profiles=qos
            )
            copies = {
                t: writer.add_connection(
                    t, have[t].msgtype, typestore=m.TYPESTORE, offered_qos_profiles=have[t].qos
                )
                for t in copy
            }
            types = rosbags_types()
            for e in estimates:
                odom = odometry_msg(types, e, ODOM_FRAME, BASE_FRAME)
                writer.write(c_odom, e.t_ns, m.serialize(odom, m.ODOMETRY))
                vec = weights_msg(types, e, BASE_FRAME)
                writer.write(c_w, e.t_ns, m.serialize(vec, m.VECTOR3_STAMPED))
                tf = m.tf_message([transform_msg(types, e, ODOM_FRAME, BASE_FRAME)])
                writer.write(c_tf, e.t_ns, m.serialize(tf, m.TF_MESSAGE))
            if copy:  # iter_messages with no topics would read them all
                for topic, t_log, msg in iter_messages(src, copy):
                    writer.write(copies[topic], t_log, m.serialize(msg, have[topic].msgtype))
