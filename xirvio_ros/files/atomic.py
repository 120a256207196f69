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
One file written whole or not at all, and the signals held back while a rename runs.

:func:`write_bytes_atomic` writes a temporary file beside the final one and renames it over;
:func:`signals_held` holds SIGINT, SIGTERM and SIGHUP back for a block that must finish.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import errno
import os
from pathlib import Path
import secrets
import signal

from xirvio_ros.core.errors import XirvioError


#: The signals a command turns into KeyboardInterrupt (:mod:`xirvio_ros.app.signals`).
CLEANUP_SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name) for name in ('SIGTERM', 'SIGHUP') if hasattr(signal, name)
)


@contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP back while the block runs (a cleanup that must finish)."""
    held = {signal.SIGINT, *CLEANUP_SIGNALS}
    can_hold = hasattr(signal, 'pthread_sigmask')
    if can_hold:
        signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        if can_hold:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, held)  # a held signal arrives now


def write_bytes_atomic(final: str | Path, data: bytes | memoryview) -> None:
    """
    Write ``data`` to ``final`` through a hidden temporary file renamed over it.

    On any failure, a full disk, Ctrl-C and SIGTERM included, the temporary file is removed and
    ``final`` keeps its previous content.

    Raises
    ------
    XirvioError
        Naming ``final`` and the cause, when the file cannot be written.

    """
    path = Path(final)
    # A fresh name, created exclusively and never through a link: a file or a link planted at
    # a predictable temporary name (.NAME.tmp) could otherwise redirect the write elsewhere.
    tmp = path.with_name(f'.{path.name}.{secrets.token_hex(4)}.tmp')
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, 'O_NOFOLLOW', 0)
    try:
        fd = os.open(tmp, flags, 0o666)  # the umask applies, as for open('wb')
    except OSError as exc:
        raise not_written(path, exc) from exc
    try:
        with os.fdopen(fd, 'wb') as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise not_written(path, exc) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def not_written(path: Path, exc: OSError) -> XirvioError:
    hint = '; free some space and run again' if exc.errno == errno.ENOSPC else ''
    return XirvioError(f'{path}: not written ({exc.strerror or exc}){hint}')
