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
from xirvio_ros.files.atomic import signals_held
from xirvio_ros.files.checks import check_output
from xirvio_ros.files.ownership import owned_by, Replaceable, write_manifest
from xirvio_ros.files.text import describe_os_error


LOG = logging.getLogger('xirvio_ros.files.atomic')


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
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        if tool is not None:
            remove_stale_partials(target, tool)
        holder = Path(tempfile.mkdtemp(prefix=_partial_prefix(target), dir=target.parent))
    except OSError as exc:
        cause = exc.strerror or describe_os_error(exc)
        raise XirvioError(f'{target}: cannot be created ({cause})') from exc
    lock = _hold_partial(holder, tool)
    try:
        work = holder / target.name
        if create:
            work.mkdir()
        yield work
        if tool is not None and work.is_dir():
            write_manifest(work, tool)
        with signals_held():
            _replace(work, target, holder)
    except (OSError, sqlite3.Error) as exc:
        full = isinstance(exc, sqlite3.Error) or getattr(exc, 'errno', None) == errno.ENOSPC
        hint = '; free some space and run again' if full else ''
        raise XirvioError(
            f'{target}: not written ({describe_os_error(exc)}); nothing was left{hint}'
        ) from exc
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


def _replace(work: Path, target: Path, holder: Path) -> None:
    if not target.exists() and not target.is_symlink():
        work.rename(target)
        return
    old = holder / f'{target.name}.old'
    target.rename(old)
    try:
        work.rename(target)
    except OSError:
        old.rename(target)
        raise
