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
Signals to a command: SIGTERM and SIGHUP raised like Ctrl-C, so that cleanup runs.

:func:`signals_interrupt` turns SIGTERM and SIGHUP (``timeout``, ``docker stop``, a closed
terminal) into :class:`Terminated`, a :class:`KeyboardInterrupt`; the ``xirvio`` command runs
every subcommand inside it (:mod:`xirvio_ros.app.cli.args`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import signal
import threading
from types import FrameType

from xirvio_ros.files.atomic import CLEANUP_SIGNALS


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived; raised like Ctrl-C so that cleanup code runs."""

    def __init__(self, signum: int) -> None:
        """Record the signal (a command exits with ``128 + signum``, as the shell reports it)."""
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


@contextmanager
def signals_interrupt() -> Iterator[None]:
    """
    Raise :class:`Terminated` on SIGTERM and SIGHUP while the block runs.

    Only the main thread can set signal handlers; elsewhere this does nothing. A signal that is
    ignored (``nohup`` ignores SIGHUP) stays ignored. The previous handlers are put back when
    the block ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in CLEANUP_SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, _raise_terminated)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
