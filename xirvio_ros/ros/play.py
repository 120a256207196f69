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
``xirvio play BAG``: a rosbag2 player over rclpy, for machines without ``ros2 bag play``.

Each message goes out as the CDR bytes stored in the bag (no deserialisation), on a publisher
with the QoS its recorder saw offered (reliability, durability, history and depth; so
``/tf_static`` stays transient-local). Timing follows the bag's log times divided by ``rate``;
with ``clock``, ``/clock`` (``rosgraph_msgs/Clock``) carries the bag time before every message
and at least every 10 ms, for nodes run with ``use_sim_time``. A topic whose message type has no
Python module here (``tf2_msgs`` with only the pip wheels) is skipped, with one line naming it.

The planning below is ROS-free; rclpy is imported when a bag is played.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import importlib
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any

from tqdm import tqdm
from xirvio_ros.bag.reader import bag_topics, BagTopic, iter_raw, require_topics
from xirvio_ros.core.errors import listed, XirvioError
from xirvio_ros.core.names import CLOCK_TOPIC, TF_STATIC_TOPIC
from xirvio_ros.core.options import check_unique, PLAY_RATE, WAIT_FOR_SUBSCRIBERS, WAIT_TIMEOUT_S


#: The longest the player sleeps between two /clock messages [s].
CLOCK_PERIOD_S = 0.01

#: Seconds the publishers live on after the last message (see :func:`play`).
DRAIN_S = 0.5

#: Topics that are transient-local even in a bag recorded without QoS profiles.
LATCHED_TOPICS = (TF_STATIC_TOPIC,)


@dataclass(frozen=True)
class PlayOptions:
    """
    How to play a bag.

    Attributes
    ----------
    rate
        Playback speed (2.0: twice as fast as recorded).
    clock
        Publish ``/clock`` with the bag's time.
    loop
        Start again at the end, until stopped.
    topics
        Play only these topics (all when empty).
    wait_for_subscribers
        Start once the played topics together have this many matched subscriptions.
    wait_timeout_s
        Give up waiting for subscribers after this long.
    progress
        Show a progress bar.

    """

    rate: float = 1.0
    clock: bool = False
    loop: bool = False
    topics: tuple[str, ...] = ()
    wait_for_subscribers: int = 0
    wait_timeout_s: float = 30.0
    progress: bool = True

    def check(self) -> None:
        """Raise :class:`XirvioError` on options out of range (the CLI's ranges) or repeated."""
        PLAY_RATE.check(self.rate, '--rate')
        WAIT_FOR_SUBSCRIBERS.check(self.wait_for_subscribers, '--wait-for-subscribers')
        WAIT_TIMEOUT_S.check(self.wait_timeout_s, '--wait-timeout')
        check_unique(self.topics, '--topics')


@dataclass
class PlaySummary:
    """What a play published."""

    bag: Path
    published: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    bag_seconds: float = 0.0
    loops: int = 0
    stopped: bool = False

    def lines(self) -> list[str]:
        """Return a human-readable report."""
        total = sum(self.published.values())
        factor = self.bag_seconds / self.seconds if self.seconds > 0 else 0.0
        how = 'stopped after' if self.stopped else 'played'
        out = [
            f'{how} {total} messages on {len(self.published)} topics of {self.bag} in '
            f'{self.seconds:.1f} s ({factor:.2f}x the recorded time)'
        ]
        out += [f'  {topic}  {count}' for topic, count in sorted(self.published.items())]
        return out


def require_rclpy(what: str) -> None:
    """Raise :class:`XirvioError` saying how to get rclpy where ``what`` needs it."""
    try:
        import rclpy  # noqa: F401
    except ImportError:
        raise XirvioError(
            f'rclpy not found: {what} needs ROS 2 Jazzy (source /opt/ros/jazzy/setup.bash or '
            'pip install -r requirements-ros.txt)'
        ) from None


def message_class(msgtype: str) -> Any:
    """Return the rclpy message class of ``pkg/msg/Name``, or None when it is not installed."""
    package, _, name = msgtype.rpartition('/msg/')
    if not package or not name:
        return None
    try:
        module = importlib.import_module(f'{package}.msg')
    except ImportError:
        return None
    return getattr(module, name, None)


def qos_profile(topic: BagTopic) -> Any:
    """Return the rclpy QoS for ``topic``: what its recorder saw offered (default: reliable 10)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.interfaces import QosDurability, QosHistory, QosReliability

    profile = QoSProfile(depth=10)
    if not topic.qos:
        if topic.name in LATCHED_TOPICS:  # recorded without QoS: what tf_static always offers
            profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
            profile.depth = max(1, topic.count)
        return profile
    offered = topic.qos[0]
    if offered.reliability == QosReliability.BEST_EFFORT:
        profile.reliability = ReliabilityPolicy.BEST_EFFORT
    if offered.history == QosHistory.KEEP_ALL:
        profile.history = HistoryPolicy.KEEP_ALL
    elif offered.depth > 0:
        profile.depth = int(offered.depth)
    if offered.durability == QosDurability.TRANSIENT_LOCAL:
        profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
        profile.depth = max(profile.depth, topic.count)  # a late joiner gets every one
    return profile


def playable_topics(
    topics: dict[str, BagTopic], wanted: Sequence[str], bag: Path
) -> tuple[dict[str, Any], dict[str, str]]:
    """
    Split the bag's topics into those with an rclpy class and those skipped, with the reason.

    Raises
    ------
    XirvioError
        When ``wanted`` names a topic the bag does not have, or nothing is playable.

    """
    require_topics(bag, wanted, topics)
    classes: dict[str, Any] = {}
    skipped: dict[str, str] = {}
    for name, topic in sorted(topics.items()):
        if wanted and name not in wanted:
            continue
        cls = message_class(topic.msgtype)
        if cls is None:
            package = topic.msgtype.split('/')[0]
            skipped[name] = f'{topic.msgtype}: no Python module {package} here'
        else:
            classes[name] = cls
    if not classes:
        why = listed(f'{name} ({reason})' for name, reason in skipped.items())
        raise XirvioError(f'{bag}: none of the topics can be published here: {why}')
    return classes, skipped


class _Pacer:
    """Sleep until a bag time is due, ticking ``/clock`` meanwhile; stop when asked."""

    def __init__(self, rate: float, stop: threading.Event, tick: Callable[[int], None]) -> None:
        self.rate = rate
        self.stop = stop
        self.tick = tick
        self.wall0 = 0.0
        self.bag0_ns = 0

    def start(self, bag0_ns: int) -> None:
        self.wall0 = time.monotonic()
        self.bag0_ns = bag0_ns

    def wait_until(self, t_ns: int) -> bool:
        """Return False when stopped before ``t_ns`` was due."""
        due = self.wall0 + (t_ns - self.bag0_ns) * 1e-9 / self.rate
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= due:
                return True
            self.tick(self.bag0_ns + int((now - self.wall0) * self.rate * 1e9))
            self.stop.wait(min(due - now, CLOCK_PERIOD_S))
        return False


def _wait_for_subscribers(pubs: dict[str, Any], count: int, timeout_s: float,
                          stop: threading.Event) -> None:  # fmt: skip
    deadline = time.monotonic() + timeout_s
    while not stop.is_set():
        matched = sum(p.get_subscription_count() for p in pubs.values())
        if matched >= count:
            return
        if time.monotonic() > deadline:
            raise XirvioError(
                f'only {matched} of {count} subscribers matched after {timeout_s:.0f} s; start '
                'the subscribers first or lower --wait-for-subscribers'
            )
        stop.wait(0.05)


def play(bag: str | Path, options: PlayOptions = PlayOptions(),
         stop: threading.Event | None = None) -> PlaySummary:  # fmt: skip
    """
    Publish the bag at ``bag`` through rclpy (initialises and shuts down its own context).

    Raises
    ------
    XirvioError
        On a bad bag, bad options, no playable topic or too few subscribers.

    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    path = Path(bag)
    options.check()
    topics = bag_topics(path)
    classes, skipped = playable_topics(topics, options.topics, path)
    summary = PlaySummary(path, dict.fromkeys(classes, 0), skipped)
    stop = stop or threading.Event()
    context = rclpy.context.Context()
    # args=[]: a library call must not read the process's command line as ROS arguments.
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('xirvio_play', context=context, start_parameter_services=False)
    try:
        pubs = {n: node.create_publisher(c, n, qos_profile(topics[n])) for n, c in classes.items()}
        clock = _clock_publisher(node) if options.clock else None
        if options.wait_for_subscribers:
            _wait_for_subscribers(pubs, options.wait_for_subscribers, options.wait_timeout_s, stop)
        _play_loops(path, options, pubs, clock, stop, summary)
        if not stop.is_set():
            # The last messages may still sit in DDS's send queues; destroying the publishers
            # at once could drop them. A bag's last message is often the IMU sample at its
            # last image's stamp, without which a node cannot estimate that frame.
            stop.wait(DRAIN_S)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return summary


def _clock_publisher(node: Any) -> Callable[[int], None]:
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))
    msg = Clock()

    def tick(t_ns: int) -> None:
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        pub.publish(msg)

    return tick


def _play_loops(path: Path, options: PlayOptions, pubs: dict[str, Any],
                clock: Callable[[int], None] | None, stop: threading.Event,
                summary: PlaySummary) -> None:  # fmt: skip
    total = sum(topics.count for name, topics in bag_topics(path).items() if name in pubs)
    pacer = _Pacer(options.rate, stop, clock or (lambda _t: None))
    began = time.monotonic()
    names = tuple(pubs)
    with tqdm(total=total, unit='msg', desc='play', disable=not options.progress) as bar:
        while not stop.is_set():
            first: int | None = None
            last = 0
            for topic, _, t_ns, raw in iter_raw(path, names):
                if first is None:
                    first = t_ns
                    pacer.start(t_ns)
                if not pacer.wait_until(t_ns):
                    break
                if clock is not None:
                    clock(t_ns)
                pubs[topic].publish(raw)
                summary.published[topic] += 1
                last = t_ns
                bar.update(1)
            summary.bag_seconds += (last - (first or last)) * 1e-9
            summary.loops += 1
            if not options.loop or first is None:  # nothing to loop over
                break
            bar.reset()
    summary.seconds = time.monotonic() - began
    summary.stopped = stop.is_set()


def run_play(bag: str | Path, options: PlayOptions) -> int:
    """Play from the command line: SIGINT, SIGTERM and SIGHUP stop it cleanly (exit 0)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda *_: stop.set())
    _, skipped = playable_topics(bag_topics(Path(bag)), options.topics, Path(bag))
    for name, reason in skipped.items():
        print(f'skipping {name} ({reason})', file=sys.stderr)
    summary = play(bag, options, stop)
    print('\n'.join(summary.lines()))
    return 0
