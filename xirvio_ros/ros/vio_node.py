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
The ``vio_node`` entry point: signal handling first, then rclpy, torch and the node.

Importing rclpy and torch and loading the model take seconds. The stop signals (SIGINT, SIGTERM,
SIGHUP) are handled from the first line on: until the node spins, a signal interrupts the
start-up at once (exit 0, no traceback); once it spins, it ends the spin loop, and the node
stops its worker before the context goes away.

Python runs a signal's handler only between bytecodes, so a start-up inside one long C++ call
(TorchScript loading or running a large model's smoke test) would hold a stop for as long as the
call lasts. A watcher thread wakes on the signal itself (``signal.set_wakeup_fd``) and, if the
start-up has not unwound within ``START_GRACE_S``, ends the process (exit 0: nothing has been
published yet). Without rclpy it says so in one line, before
torch is loaded.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Any


#: Seconds a stop signal leaves a start-up to unwind before the process ends (module doc).
START_GRACE_S = 1.0
#: The stop signals.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopRequest:
    """A stop signal's state: an event, and whether it should interrupt at once."""

    def __init__(self) -> None:
        """Start with no stop requested, interrupting (start-up)."""
        self.event = threading.Event()
        self.interrupt = True

    def handle(self, signum: int, frame: Any) -> None:
        """Record the stop; during start-up, interrupt what runs."""
        del signum, frame
        self.event.set()
        if self.interrupt:
            raise KeyboardInterrupt

    def install(self) -> None:
        """Handle SIGINT, SIGTERM and SIGHUP, and watch for them from a thread (module doc)."""
        for sig in STOP_SIGNALS:
            signal.signal(sig, self.handle)
        read_fd, write_fd = os.pipe()
        os.set_blocking(write_fd, False)
        signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
        threading.Thread(target=self._watch, args=(read_fd,), daemon=True).start()

    def _watch(self, read_fd: int) -> None:
        """End a start-up that a stop signal could not interrupt within ``START_GRACE_S``."""
        stops = {int(s) for s in STOP_SIGNALS}
        while True:
            got = os.read(read_fd, 64)
            if not got:
                return
            if not stops.intersection(got) or not self.interrupt:
                continue
            time.sleep(START_GRACE_S)
            if self.interrupt:  # still in start-up: held in one long C++ call
                sys.stderr.flush()
                os._exit(0)


def main(args: list[str] | None = None) -> int:
    """Run ``vio_node``; 1 without rclpy, else :func:`xirvio_ros.ros.node.run`'s status."""
    stop = StopRequest()
    stop.install()
    try:
        # Imported here, after the handlers: each import takes seconds (see the module doc).
        try:
            import rclpy  # noqa: F401  (checked first: without it, one line and no torch)
        except ImportError:
            return _no_rclpy(stop)
        from xirvio_ros.ros.node import run

        return run(args, stop)
    except KeyboardInterrupt:
        return 0


def _no_rclpy(stop: StopRequest) -> int:
    if stop.event.is_set():  # the stop signal broke the import of rclpy itself
        return 0
    print(
        'vio_node: error: rclpy not found; source a ROS 2 Jazzy installation (source '
        '/opt/ros/jazzy/setup.bash) or pip install -r requirements-ros.txt',
        file=sys.stderr,
    )
    return 1


def entry_point() -> None:
    """Run :func:`main` and leave at once: the node is shut down, so skip torch's teardown."""
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == '__main__':
    entry_point()
