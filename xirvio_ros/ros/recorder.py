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
A recorder over rclpy: topics kept as CDR bytes, written as a rosbag2 (tests, the demo).

:class:`Recorder` subscribes in a context of its own, spun on a thread; :meth:`Recorder.write`
stores what it got through the one bag writer (:mod:`xirvio_ros.bag.writer`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
import threading
import time
from typing import Any

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.ros.play import message_class


class Recorder:
    """
    Subscribe to topics over rclpy and keep every message as CDR bytes (for tests and the demo).

    Use as a context manager; it spins its own context on a thread. :meth:`write` stores what
    it got as a rosbag2 (mcap) with ``rosbags``.
    """

    def __init__(self, topics: dict[str, str], reliable: bool = True) -> None:
        """Record ``topics`` (name -> ``pkg/msg/Name``), with reliable or best-effort QoS."""
        self.topics = dict(topics)
        self.reliable = reliable
        self.messages: list[tuple[str, int, bytes]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._context: Any = None
        self._node: Any = None

    def __enter__(self) -> Recorder:
        """Start the subscriptions and the spin thread."""
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions

        self._context = rclpy.context.Context()
        rclpy.init(  # args=[]: not the process's command line (as in play)
            args=[], context=self._context, signal_handler_options=SignalHandlerOptions.NO
        )
        self._node = rclpy.create_node(
            'xirvio_recorder', context=self._context, start_parameter_services=False
        )
        qos = QoSProfile(depth=1000)
        if not self.reliable:
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        for name, msgtype in self.topics.items():
            cls = message_class(msgtype)
            if cls is None:
                raise XirvioError(f'cannot record {name}: no Python module for {msgtype}')
            self._node.create_subscription(cls, name, self._callback(name), qos, raw=True)
        self._thread = threading.Thread(target=self._spin, name='xirvio-recorder', daemon=True)
        self._thread.start()
        return self

    def _callback(self, name: str) -> Callable[[bytes], None]:
        def store(raw: bytes) -> None:
            with self._lock:
                self.messages.append((name, time.time_ns(), bytes(raw)))

        return store

    def _spin(self) -> None:
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=self._context)
        executor.add_node(self._node)
        while not self._stop.is_set() and self._context.ok():
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown(timeout_sec=0.1)

    def count(self, topic: str) -> int:
        """Return how many messages arrived on ``topic`` so far."""
        with self._lock:
            return sum(1 for name, _, _ in self.messages if name == topic)

    def matched_publishers(self, topic: str) -> int:
        """Return the number of publishers DDS has matched on ``topic``."""
        return int(self._node.count_publishers(topic))

    def __exit__(self, *exc: object) -> None:
        """Stop spinning and shut the context down."""
        import rclpy

        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def decoded(self, topic: str) -> list[Any]:
        """Return the messages of ``topic`` deserialised with the rosbags Jazzy type store."""
        from xirvio_ros.messages.typestore import TYPESTORE

        msgtype = self.topics[topic]
        with self._lock:
            raw = [r for name, _, r in self.messages if name == topic]
        return [TYPESTORE.deserialize_cdr(r, msgtype) for r in raw]

    def write(self, out: str | Path, overwrite: bool = False) -> Path:
        """Write what was recorded as a rosbag2 at ``out`` (atomically); return its path."""
        from xirvio_ros.bag.writer import add_topic, open_writer
        from xirvio_ros.files.folders import atomic_dir

        final = Path(out)
        with atomic_dir(final, overwrite, create=False, tool='play') as work:
            with open_writer(work) as writer:
                conns = {
                    name: add_topic(writer, name, msgtype) for name, msgtype in self.topics.items()
                }
                with self._lock:
                    for name, t_ns, raw in self.messages:
                        writer.write(conns[name], t_ns, raw)
        return final
