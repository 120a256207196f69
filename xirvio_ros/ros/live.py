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
A bag through the real ``vio_node`` over DDS: what ``xirvio demo`` shows.

``vio_node`` runs as a subprocess with the bag's camera extrinsic (kitti2bag's custom_data),
``xirvio play`` publishes the bag, and a :class:`xirvio_ros.ros.recorder.Recorder` keeps the node's
``/xirvio/odom`` and ``/xirvio/policy_weights``, which are then scored against the bag's ground
truth. Discovery stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in a
domain of its own unless ``ROS_DOMAIN_ID`` is set.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import threading
import time

from xirvio_ros.bag.kitti2bag import EXTRINSIC_KEY, IMU_EXTRINSIC_KEY
from xirvio_ros.bag.reader import bag_custom_data, bag_topics, read_topics
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.metrics import Metrics, score_trajectory
from xirvio_ros.core.names import camera_info_topic
from xirvio_ros.core.names import KITTI_IMU_TOPIC as IMU_TOPIC
from xirvio_ros.core.names import KITTI_TRUTH_TOPIC as TRUTH_TOPIC
from xirvio_ros.core.names import ODOM_TOPIC as ODOM
from xirvio_ros.core.names import WEIGHTS_TOPIC as WEIGHTS
from xirvio_ros.messages.convert import matrix_from_pose, stamp_ns
from xirvio_ros.messages.typestore import IMAGE_TYPES
from xirvio_ros.ros.play import play, PlayOptions, require_rclpy
from xirvio_ros.ros.recorder import Recorder


@dataclass
class LiveRun:
    """What the node published for a bag, and its score."""

    estimates: int
    images: int
    metrics: Metrics | None
    ate_m: float
    seconds: float
    recorded: Path | None
    node_log: list[str]

    def lines(self) -> list[str]:
        """Return the human-readable report."""
        out = [
            f'vio_node published {self.estimates} estimates for {self.images} images '
            f'({self.images - self.estimates} before the first full window or dropped) in '
            f'{self.seconds:.1f} s'
        ]
        if self.metrics is not None:
            m = self.metrics
            out.append(
                f'  against the ground truth: t_rel {m.t_rel:.2f} %, r_rel {m.r_rel:.2f} '
                f'deg/100 m, t_rmse {m.t_rmse:.4f} m, ATE {self.ate_m:.3f} m'
            )
        if self.recorded is not None:
            out.append(f'  recorded {ODOM} and {WEIGHTS} in {self.recorded}')
        return out


def dds_environment() -> dict[str, str]:
    """Return the environment of a live run: DDS on this machine, a domain of its own."""
    env = dict(os.environ, PYTHONUNBUFFERED='1', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))
    return env


def _played_topics(bag: Path) -> tuple[str, ...]:
    """Return the image topic, its sibling camera_info when the bag has it, and the IMU."""
    image = image_topic(bag)
    info = camera_info_topic(image)
    return (image, info, IMU_TOPIC) if info in bag_topics(bag) else (image, IMU_TOPIC)


def image_topic(bag: Path) -> str:
    """Return the bag's one image topic (``sensor_msgs/Image`` or ``CompressedImage``)."""
    images = [t for t, info in bag_topics(bag).items() if info.msgtype in IMAGE_TYPES]
    if len(images) != 1:
        raise XirvioError(f'{bag}: expected one image topic ({" or ".join(IMAGE_TYPES)}), '
                          f'found {images}')  # fmt: skip
    return images[0]


def _start_node(bag: Path, model: Path, env: dict[str, str], seed: int) -> subprocess.Popen[str]:
    custom = bag_custom_data(bag)
    extrinsic = custom.get(EXTRINSIC_KEY)
    if extrinsic is None:
        raise XirvioError(f'{bag}: no {EXTRINSIC_KEY} in its metadata (write it with kitti2bag)')
    image = image_topic(bag)
    cmd = [
        str(Path(sys.executable).parent / 'vio_node'), '--ros-args',
        '-p', f'model_path:={model}', '-p', f'extrinsic:={extrinsic}', '-p', f'seed:={seed}',
        '-r', f'image:={image.removesuffix("/compressed")}', '-r', f'imu:={IMU_TOPIC}',
    ]  # fmt: skip
    if image.endswith('/compressed'):  # image_transport's compressed transport
        cmd += ['-p', 'image_transport:=compressed']
    if IMU_EXTRINSIC_KEY in custom:
        cmd[2:2] = ['-p', f'imu_extrinsic:={custom[IMU_EXTRINSIC_KEY]}']
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)  # fmt: skip


def _read_log(proc: subprocess.Popen[str], log: list[str], echo: bool) -> None:
    """Keep the node's output (read as it comes, so that its pipe never fills)."""
    assert proc.stdout is not None
    for line in proc.stdout:
        log.append(line.rstrip())
        if echo:
            print(f'[vio_node] {line.rstrip()}', flush=True)


def wait_for_publisher(rec: Recorder, topic: str, stop: threading.Event) -> None:
    """Wait until ``rec`` has matched a publisher of ``topic``."""
    deadline = time.monotonic() + 120.0
    while rec.matched_publishers(topic) < 1 and not stop.is_set():
        if time.monotonic() > deadline:
            raise XirvioError(f'vio_node did not advertise {topic} within 120 s')
        stop.wait(0.05)


def wait_until_settled(rec: Recorder, topic: str, stop: threading.Event,
                       quiet_s: float = 1.0, timeout_s: float = 30.0) -> None:  # fmt: skip
    """Wait until no message has arrived on ``topic`` for ``quiet_s`` (the last frames)."""
    deadline = time.monotonic() + timeout_s
    count, since = rec.count(topic), time.monotonic()
    while time.monotonic() < deadline and not stop.is_set():
        stop.wait(0.1)
        if rec.count(topic) != count:
            count, since = rec.count(topic), time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return


def _stop_when_done(proc: subprocess.Popen[str], stop: threading.Event) -> None:
    proc.wait()
    stop.set()


def score(bag: Path, odometry: list[object]) -> tuple[Metrics | None, float]:
    """Return the metrics and ATE [m] of recorded ``nav_msgs/Odometry`` against the bag's truth."""
    truth = {
        stamp_ns(msg.header): matrix_from_pose(msg.pose.pose)
        for _, msg in read_topics(bag, [TRUTH_TOPIC])[TRUTH_TOPIC]
    }
    # The node's odom starts at the first image: kitti2bag's truth begins at its stamp.
    points = [
        (stamp_ns(msg.header), matrix_from_pose(msg.pose.pose))  # type: ignore[attr-defined]
        for msg in odometry
    ]
    score = score_trajectory(points, truth, min(truth) if truth else None)
    return score.metrics, score.ate_m


def run_node_on_bag(
    bag: Path,
    model: Path,
    record: Path | None = None,
    rate: float = 1.0,
    seed: int = 0,
    progress: bool = True,
    echo: bool = False,
) -> LiveRun:
    """
    Play ``bag`` into a fresh ``vio_node`` with ``model`` and score what it publishes.

    With ``echo``, the node's own log lines are printed as they come, prefixed ``[vio_node]``.

    Raises
    ------
    XirvioError
        When rclpy is missing, the node fails to start, or nothing is published.

    """
    require_rclpy('the live stage')
    env = dds_environment()
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})

    began = time.monotonic()
    node = _start_node(bag, model, env, seed)
    log: list[str] = []
    reader = threading.Thread(target=_read_log, args=(node, log, echo), daemon=True)
    reader.start()
    stop = threading.Event()  # set when the node exits: waiting and playing stop too
    threading.Thread(target=_stop_when_done, args=(node, stop), daemon=True).start()
    try:
        topics = {ODOM: 'nav_msgs/msg/Odometry', WEIGHTS: 'geometry_msgs/msg/Vector3Stamped'}
        with Recorder(topics) as rec:
            wait_for_publisher(rec, ODOM, stop)
            options = PlayOptions(
                rate=rate,
                wait_for_subscribers=2,
                wait_timeout_s=120.0,
                progress=progress,
                topics=_played_topics(bag),
            )
            played = play(bag, options, stop)
            wait_until_settled(rec, ODOM, stop)
        odometry = rec.decoded(ODOM)
        recorded = rec.write(record, overwrite=True) if record is not None else None
    finally:
        if node.poll() is None:
            node.send_signal(signal.SIGINT)
        node.wait(timeout=30)
        reader.join(timeout=5)
    if node.returncode != 0 or not odometry:
        tail = ' | '.join(log[-3:])
        raise XirvioError(f'vio_node (exit {node.returncode}) published nothing: {tail}')
    metrics, ate = score(bag, odometry)
    images = played.published.get(image_topic(bag), 0)
    return LiveRun(len(odometry), images, metrics, ate, time.monotonic() - began, recorded, log)
