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
Output folders that appear whole or not at all.

:func:`atomic_dir` builds an output folder under a temporary name and renames it when
complete; on any failure (an exception, Ctrl-C, or SIGTERM where the command turns it into
:class:`KeyboardInterrupt`, as :mod:`xirvio_ros.app.signals` does) nothing is left. A temporary
folder that a killed run (SIGKILL, a crash) could not remove is removed by the next run of the
same tool for the same output (:func:`remove_stale_partials`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
import ctypes
import errno
import glob
import json
import logging
import os
from pathlib import Path
import shutil
import sqlite3
import tempfile

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.atomic import changed_error, path_identity, signals_held
from xirvio_ros.files.checks import check_output
from xirvio_ros.files.ownership import owned_by, Replaceable, write_manifest
from xirvio_ros.files.text import write_failure


LOG = logging.getLogger('xirvio_ros.files.folders')
#: The C library, for renameat2's RENAME_NOREPLACE (Linux); None where it cannot be loaded.
try:
    _LIBC: ctypes.CDLL | None = ctypes.CDLL(None, use_errno=True)
except OSError:  # pragma: no cover (a platform without a C library to load)
    _LIBC = None
_AT_FDCWD = -100


@contextmanager
def atomic_dir(
    final: str | Path,
    overwrite: bool = False,
    create: bool = True,
    inputs: Iterable[str | Path] = (),
    replaceable: Replaceable | None = None,
    tool: str | None = None,
    empty_ok: bool = False,
) -> Iterator[Path]:
    """
    Yield a temporary path that is renamed to ``final`` on success.

    The path is ``.NAME.partial-XXXX/NAME`` beside ``final``, so it already carries the final
    name (rosbag2 names its storage file after its folder). On any exception, Ctrl-C, SIGTERM and
    SIGHUP included, the temporary folder is removed and ``final`` is untouched.

    Parameters
    ----------
    final
        The folder to create.
    overwrite
        Replace an existing ``final``.
    create
        Create the yielded folder; False leaves it to the caller (for writers that insist
        on creating their folder themselves).
    inputs
        What the writer reads: ``final`` may not be, contain or sit inside any of them.
    replaceable
        See :func:`check_output`; with ``tool`` it defaults to :func:`owned_by` ``(tool)``.
    tool
        Mark the folder as this tool's output (:func:`write_manifest`, listing every file in
        it) before it is renamed into place.
    empty_ok
        See :func:`check_output`.

    Raises
    ------
    XirvioError
        If :func:`check_output` refuses ``final``, or if writing fails (the cause named; nothing
        is left behind).

    """
    target = Path(final)
    if replaceable is None and tool is not None:
        replaceable = owned_by(tool)
    check_output(target, overwrite, inputs, replaceable=replaceable, empty_ok=empty_ok)
    began = path_identity(target)  # what the final rename may replace: this and nothing else
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        if tool is not None:
            remove_stale_partials(target, tool)
        holder = Path(tempfile.mkdtemp(prefix=_partial_prefix(target), dir=target.parent))
    except OSError as exc:
        raise XirvioError(
            f'{target}: cannot be created ({write_failure(target.parent, exc)})'
        ) from exc
    lock = _hold_partial(holder, tool)
    try:
        work = holder / target.name
        if create:
            work.mkdir()
        yield work
        if tool is not None and work.is_dir():
            write_manifest(work, tool)
        with signals_held():
            _replace(work, target, holder, began, replaceable)
    except (OSError, sqlite3.Error) as exc:
        cause = write_failure(target.parent, exc)
        full = isinstance(exc, sqlite3.Error) or cause.startswith('no space')
        hint = '; free some space and run again' if full else ''
        raise XirvioError(f'{target}: not written ({cause}); nothing was left{hint}') from exc
    finally:
        with signals_held():
            shutil.rmtree(holder, ignore_errors=True)
            if lock is not None:
                os.close(lock)


#: The file inside a temporary output folder that names its tool; its writer holds an
#: ``flock`` on it while it runs, which the kernel drops when the process dies.
PARTIAL_MARK = '.xirvio-partial.json'


def _partial_prefix(target: Path) -> str:
    return f'.{target.name}.partial-'


def _hold_partial(holder: Path, tool: str | None) -> int | None:
    """Mark ``holder`` as ``tool``'s temporary folder and lock the mark; return its fd."""
    if tool is None:
        return None
    import fcntl

    try:
        fd = os.open(holder / PARTIAL_MARK, os.O_CREAT | os.O_RDWR | os.O_EXCL, 0o666)
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, json.dumps({'tool': tool, 'pid': os.getpid()}).encode())
    except OSError:  # without the mark the folder is only never taken for a stale one
        return None
    return fd


def _stale(holder: Path, tool: str) -> bool:
    """Return whether ``holder`` is ``tool``'s temporary folder and its writer is gone."""
    import fcntl

    try:
        fd = os.open(holder / PARTIAL_MARK, os.O_RDWR | getattr(os, 'O_NOFOLLOW', 0))
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # held: its writer still runs
        mark = json.loads(os.read(fd, 4096).decode('utf-8'))
    except (OSError, ValueError):
        return False
    finally:
        os.close(fd)
    return isinstance(mark, dict) and mark.get('tool') == tool


def remove_stale_partials(target: str | Path, tool: str) -> list[Path]:
    """
    Remove the temporary folders of ``target`` that a killed run of ``xirvio TOOL`` left.

    :func:`atomic_dir` builds ``target`` in ``.NAME.partial-XXXX/`` beside it and removes that
    on any failure; only SIGKILL or a crash leave it. One is removed when its mark names
    ``tool`` and no process holds the mark's lock; each removal is logged as one line. A
    folder without the mark (an earlier version's) is kept and named in one line instead.
    Returns the folders removed.
    """
    final = Path(target)
    pattern = glob.escape(_partial_prefix(final)) + '*'
    removed = []
    for holder in sorted(final.parent.glob(pattern)):
        if not holder.is_dir() or holder.is_symlink():
            continue
        if _stale(holder, tool):
            shutil.rmtree(holder, ignore_errors=True)
            removed.append(holder)
            LOG.warning(f'xirvio {tool}: removed {holder}, left by an earlier run that was killed')
        elif not (holder / PARTIAL_MARK).exists():
            LOG.warning(
                f'xirvio {tool}: {holder} looks like the temporary folder of an interrupted '
                'run of an earlier version; remove it if no run is writing it'
            )
    return removed


def _rename_no_replace(src: Path, dst: Path) -> None:
    """Rename ``src`` to ``dst``, failing with FileExistsError when ``dst`` exists."""
    if _LIBC is not None and hasattr(_LIBC, 'renameat2'):
        done = _LIBC.renameat2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), 1)
        if done == 0:
            return
        code = ctypes.get_errno()
        if code == errno.EEXIST:
            raise FileExistsError(code, os.strerror(code), str(dst))
        if code not in (errno.ENOSYS, errno.EINVAL):  # a file system without the flag: below
            raise OSError(code, os.strerror(code), str(src), None, str(dst))
    if dst.exists() or dst.is_symlink():  # the check and the rename are not one step here
        raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(dst))
    src.rename(dst)


def _replace(
    work: Path,
    target: Path,
    holder: Path,
    began: tuple[int, ...] | None,
    replaceable: Replaceable | None,
) -> None:
    """
    Put ``work`` at ``target``, replacing only what was there when the run began.

    A ``target`` that appeared since (another run won), one replaced by another, or one that
    gained a file its tool did not write (``replaceable`` says so) is left as it is, and the
    run fails with one line naming it.
    """
    if began is None:
        try:
            _rename_no_replace(work, target)
        except FileExistsError:
            raise changed_error(target, None) from None
        return
    if path_identity(target) != began:
        raise changed_error(target, began)
    old = holder / f'{target.name}.old'
    target.rename(old)
    reason = replaceable(old) if replaceable is not None and old.is_dir() else None
    if path_identity(old) != began or reason is not None:
        old.rename(target)
        if reason is not None:
            raise XirvioError(
                f'{target} changed while this run wrote: it is now {reason}; it was left as it '
                "is and this run's result is not kept"
            )
        raise changed_error(target, began)
    try:
        _rename_no_replace(work, target)
    except FileExistsError:
        raise changed_error(target, None) from None  # the old one is removed with the holder
    except OSError:
        old.rename(target)
        raise
