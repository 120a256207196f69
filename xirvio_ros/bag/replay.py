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

Messages are read in log-time order and fed to :class:`~xirvio_ros.runtime.worker.VioRuntime`
unthreaded (every frame is processed; as fast as the CPU allows). The camera-to-base extrinsic
comes from ``/tf_static`` (``base_link`` -> the image's frame). The output bag holds
``/xirvio/odom`` (``nav_msgs/Odometry``), ``/xirvio/policy_weights``
(``geometry_msgs/Vector3Stamped``: x flow, y imu_rotation, z imu_translation), ``/tf``
(``odom`` -> ``base_link``), built by the same functions as ``vio_node`` uses, and the input's
ground truth and ``/tf_static`` copied.

Scoring pairs each estimate with the ground-truth message of the same stamp (within 20 ms) and
computes t_rel, r_rel, t_rmse and r_rmse of the ``base_link`` trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from tqdm import tqdm
from xirvio_ros.bag import messages as m
from xirvio_ros.bag.kitti2bag import BASE_FRAME, ODOM_FRAME
from xirvio_ros.bag.reader import bag_topics, iter_messages
from xirvio_ros.errors import XirvioError
from xirvio_ros.fsutil import atomic_dir
from xirvio_ros.metrics import evaluate, Metrics
from xirvio_ros.runtime.convert import image_to_numpy, imu_to_numpy, stamp_ns
from xirvio_ros.runtime.engine import Estimate
from xirvio_ros.runtime.ros_messages import odometry_msg, rosbags_types, transform_msg, weights_msg
from xirvio_ros.runtime.worker import RuntimeConfig, RuntimeStats, VioRuntime


ODOM_TOPIC = '/xirvio/odom'
WEIGHTS_TOPIC = '/xirvio/policy_weights'
TF_TOPIC = '/tf'
MATCH_NS = 20_000_000


def _only(topics: dict[str, Any], msgtype: str, given: str | None, what: str, bag: Path) -> str:
    if given is not None:
        if given not in topics:
            raise XirvioError(f'{bag}: no topic {given}')
        return given
    found = [t for t, info in topics.items() if info.msgtype == msgtype]
    if len(found) != 1:
        raise XirvioError(
            f'{bag}: {len(found)} {msgtype} topics ({", ".join(found) or "none"}); '
            f'choose the {what} topic'
        )
    return found[0]


def _extrinsic(bag: Path, frame_id: str) -> np.ndarray | None:
    """``T_base_cam`` from the bag's ``/tf_static``, or None when it has none."""
    if '/tf_static' not in bag_topics(bag):
        return None
    for _, _, msg in iter_messages(bag, ['/tf_static']):
        for tf in msg.transforms:
            if tf.child_frame_id == frame_id and tf.header.frame_id == BASE_FRAME:
                return m.matrix_from_transform(tf.transform)
    return None


@dataclass
class ReplaySummary:
    """What a replay did and how well."""

    estimates: list[Estimate]
    truth: dict[int, np.ndarray]
    metrics: Metrics | None
    stats: RuntimeStats
    seconds: float
    bag_seconds: float
    out: Path | None
    matched: int = 0

    def lines(self) -> list[str]:
        """Human-readable report."""
        s = self.stats
        speed = self.bag_seconds / max(self.seconds, 1e-9)
        out = [
            f'replayed {s.images} images and {s.imu} IMU messages in {self.seconds:.1f} s '
            f'({speed:.1f}x real time): {len(self.estimates)} estimates, '
            f'{s.dropped_frames} dropped, {s.degraded_steps} degraded steps, {s.resets} resets',
        ]
        if self.metrics is not None:
            mt = self.metrics
            out.append(
                f'  against the ground truth ({self.matched} frames): t_rel {mt.t_rel:.2f} %, '
                f'r_rel {mt.r_rel:.2f} deg/100 m, t_rmse {mt.t_rmse:.4f} m, '
                f'r_rmse {mt.r_rmse:.4f} deg'
            )
        if self.out is not None:
            out.append(f'  wrote {self.out}')
        return out


def _trajectory_pairs(
    estimates: list[Estimate], truth: dict[int, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    stamps = np.array(sorted(truth))
    est_poses, gt_poses, used = [], [], []
    points = [(t, p) for e in estimates for t, p in (e.extra or [(e.t_ns, e.pose)])]
    for t, pose in points:
        if stamps.size == 0:
            break
        j = int(np.argmin(np.abs(stamps - t)))
        if abs(int(stamps[j]) - t) <= MATCH_NS:
            est_poses.append(pose)
            gt_poses.append(truth[int(stamps[j])])
            used.append(t)
    return np.array(gt_poses), np.array(est_poses), used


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
    truth_topic: str | None = '/kitti/ground_truth/odom',
    seed: int | None = 0,
    overwrite: bool = False,
    progress: bool = True,
) -> ReplaySummary:
    """Replay ``bag`` through the runtime with ``model``; write ``out`` when given."""
    bag = Path(bag)
    topics = bag_topics(bag)
    img_topic = _only(topics, m.IMAGE, image_topic, 'image', bag)
    imu_t = _only(topics, m.IMU, imu_topic, 'IMU', bag)
    truth_t = truth_topic if truth_topic in topics else None
    first_img = next(iter_messages(bag, [img_topic]))[2]
    t_base_cam = _extrinsic(bag, first_img.header.frame_id)
    cfg = RuntimeConfig(
        Path(model),
        device=device,
        iterations=iterations,
        mc_samples=samples,
        t_base_cam=None if t_base_cam is None else tuple(map(tuple, t_base_cam)),
        seed=seed,
        threaded=False,
    )
    runtime = VioRuntime(cfg)
    estimates: list[Estimate] = []
    truth: dict[int, np.ndarray] = {}
    wanted = [img_topic, imu_t] + ([truth_t] if truth_t else [])
    began = time.perf_counter()
    first_t = last_t = None
    bar = tqdm(total=topics[img_topic].count, unit='frame', desc='replay', disable=not progress)
    with bar:
        for topic, t_log, msg in iter_messages(bag, wanted):
            first_t = t_log if first_t is None else first_t
            last_t = t_log
            if topic == imu_t:
                runtime.add_imu(stamp_ns(msg.header), imu_to_numpy(msg))
            elif topic == img_topic:
                runtime.add_image(stamp_ns(msg.header), image_to_numpy(msg))
                bar.update(1)
            else:
                truth[stamp_ns(msg.header)] = m.matrix_from_pose(msg.pose.pose)
            estimates += runtime.poll()
    seconds = time.perf_counter() - began
    gt, est, used = _trajectory_pairs(estimates, truth)
    metrics = evaluate(gt, est) if len(used) > 1 else None
    path = None
    if out is not None:
        path = Path(out)
        _write(
            bag, path, estimates, [truth_t, '/tf_static'] if truth_t else ['/tf_static'], overwrite
        )
    summary = ReplaySummary(
        estimates,
        truth,
        metrics,
        runtime.stats(),
        seconds,
        ((last_t or 0) - (first_t or 0)) * 1e-9,
        path,
        matched=len(used),
    )
    runtime.close()
    return summary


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
            for topic, t_log, msg in iter_messages(src, copy):
                writer.write(copies[topic], t_log, m.serialize(msg, have[topic].msgtype))
