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
import os
from pathlib import Path
import secrets
import signal
import stat
from typing import Any

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.text import write_failure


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


#: :func:`write_bytes_atomic` may replace whatever is at its path (its own marks and caches).
ANY = ('any',)


def path_identity(path: str | Path) -> tuple[int, ...] | None:
    """
    Return what tells ``path`` itself from a replacement (a link is not followed); None: absent.

    A folder is its device and inode; a file its device, inode and modification time (a file
    deleted and written again may get the inode back).
    """
    try:
        st = Path(path).lstat()
    except FileNotFoundError:
        return None
    if stat.S_ISDIR(st.st_mode):
        return st.st_dev, st.st_ino
    return st.st_dev, st.st_ino, st.st_mtime_ns


def changed_error(target: Path, began: tuple[int, ...] | None) -> XirvioError:
    """Return the error of an output that appeared, or was replaced, while a run wrote it."""
    what = 'appeared' if began is None else 'was replaced'
    return XirvioError(
        f'{target} {what} while this run wrote (another run into the same output, or a user); '
        "it was left as it is and this run's result is not kept: run again, or choose another "
        'output'
    )


def write_bytes_atomic(
    final: str | Path, data: bytes | memoryview, began: tuple[Any, ...] | None = ANY
) -> None:
    """
    Write ``data`` to ``final`` through a hidden temporary file renamed over it.

    On any failure, a full disk, Ctrl-C and SIGTERM included, the temporary file is removed and
    ``final`` keeps its previous content. ``began`` is what ``final`` was when the run began
    (:func:`path_identity`; None: absent): a file that appeared or was replaced since is left
    as it is and the write fails (two runs into one output: the first wins); :data:`ANY`
    replaces whatever is there.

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
        _put(tmp, path, began)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise not_written(path, exc) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _put(tmp: Path, path: Path, began: tuple[Any, ...] | None) -> None:
    if began is ANY:
        tmp.replace(path)
        return
    if began is None:
        try:
            os.link(tmp, path)  # never replaces: EEXIST when something appeared
        except FileExistsError:
            tmp.unlink(missing_ok=True)
            raise changed_error(path, None) from None
        tmp.unlink()
        return
    if path_identity(path) != began:
        tmp.unlink(missing_ok=True)
        raise changed_error(path, began)  # type: ignore[arg-type]
    tmp.replace(path)


def not_written(path: Path, exc: OSError) -> XirvioError:
    cause = write_failure(path.parent, exc)
    hint = '; free some space and run again' if cause.startswith('no space') else ''
    return XirvioError(f'{path}: not written ({cause}){hint}')
