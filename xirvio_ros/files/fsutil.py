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
Outputs that appear whole or not at all, never over their inputs, and cleaned up on signals.

- :func:`check_output` is the fail-fast check a writer runs before any work: the output may
  not exist (unless overwriting), may not be, contain or sit inside one of its inputs, and its
  nearest existing parent must be a folder that can be written.
- Ownership: every output folder carries :data:`MANIFEST` (:func:`write_manifest`), naming the
  tool that wrote it and the files it wrote; ``--overwrite`` replaces a folder only when
  :func:`not_owned` finds that tool's mark and no file the manifest does not list.
- :func:`atomic_dir` builds an output folder under a temporary name and renames it when
  complete; on any failure nothing is left. A temporary folder that a killed run (SIGKILL, a
  crash) could not remove is removed by the next run of the same tool for the same output.
- :func:`signals_interrupt` turns SIGTERM and SIGHUP (``timeout``, ``docker stop``, a closed
  terminal) into :class:`Terminated`, a :class:`KeyboardInterrupt`, so that the cleanup that
  runs for Ctrl-C runs for them too.
- :func:`read_text` reads a text input, naming the file when it is not text.
- :func:`read_image_file` and :func:`write_image_file` read and write images through Python's
  file functions, which take any file name (OpenCV's crash on a name that is not UTF-8).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
import errno
import glob
import json
import logging
import os
from pathlib import Path
import secrets
import shutil
import signal
import sqlite3
import tempfile
import threading
from types import FrameType
from typing import Any

from xirvio_ros.core.errors import XirvioError


LOG = logging.getLogger('xirvio_ros.files.fsutil')


#: The signals that :func:`signals_interrupt` turns into :class:`Terminated`.
CLEANUP_SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name) for name in ('SIGTERM', 'SIGHUP') if hasattr(signal, name)
)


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


@contextmanager
def _signals_held() -> Iterator[None]:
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


def describe_os_error(exc: OSError | sqlite3.Error) -> str:
    """Return ``PATH: cause`` for an OS error (or sqlite3's), as one line."""
    if isinstance(exc, sqlite3.Error):
        return f'sqlite3: {exc}'
    cause = exc.strerror or str(exc) or type(exc).__name__
    if exc.filename is None:
        return cause
    if exc.filename2 is not None:
        return f'{exc.filename} -> {exc.filename2}: {cause}'
    return f'{exc.filename}: {cause}'


#: Says why an existing output may not be replaced (None: it may), e.g. "not a rosbag2 folder".
Replaceable = Callable[[Path], str | None]

#: The mark of an output folder: ``{"tool": NAME, "files": [...]}``, the files relative to it.
#: A name ending in ``/`` stands for a folder the tool owns whole (train's ``tensorboard/``).
MANIFEST = '.xirvio-output.json'


def _listing(folder: Path) -> list[str]:
    """Return every file and link under ``folder`` (relative, ``/``-separated), not the mark."""
    names = []
    for base, dirs, files in os.walk(folder):
        rel = Path(base).relative_to(folder)
        links = [d for d in dirs if (Path(base) / d).is_symlink()]  # os.walk does not enter
        names += [(rel / n).as_posix() for n in [*files, *links]]
    return sorted(n for n in names if n != MANIFEST)


def write_manifest(folder: str | Path, tool: str, files: Iterable[str] | None = None) -> None:
    """
    Mark ``folder`` as an output of ``xirvio TOOL`` that lists ``files`` (None: all it holds).

    The mark is written through a temporary file renamed over it, so it is whole or absent.
    """
    from xirvio_ros import __version__

    path = Path(folder)
    listed = sorted(set(_listing(path) if files is None else files))
    text = json.dumps({'tool': tool, 'xirvio': __version__, 'files': listed}, indent=0)
    write_bytes_atomic(path / MANIFEST, (text + '\n').encode())


def read_manifest(folder: str | Path) -> dict[str, object] | None:
    """Return the mark of ``folder`` (None: it has none, or one that is not a manifest)."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    files = data.get('files') if isinstance(data, dict) else None
    if not isinstance(data.get('tool') if files is not None else None, str):
        return None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return data


def not_owned(path: str | Path, tool: str, what: str = 'an output') -> str | None:
    """
    Return why ``--overwrite`` of ``xirvio TOOL`` may not replace ``path`` (None: it may).

    It may when ``path`` is an empty folder, or a folder whose :data:`MANIFEST` names ``tool``
    and lists every file there (a listed file that is gone is fine). ``what`` names the output
    in the reason, e.g. ``'a rosbag2 folder'``: ``not a rosbag2 folder written by xirvio
    kitti2bag (it holds thesis.tex, which ...)``.
    """
    folder = Path(path)
    if not folder.is_dir():
        return f'not {what} written by xirvio {tool} (it is not a folder)'
    if not any(folder.iterdir()):
        return None
    mark = folder / MANIFEST
    data = read_manifest(folder)
    if data is None:
        first = (_listing(folder) or sorted(p.name for p in folder.iterdir()))[0]
        why = (
            f'its {MANIFEST} is damaged'
            if mark.exists() or mark.is_symlink()
            else f'it holds {first} and no {MANIFEST}, the mark xirvio {tool} writes; an '
            'output of an earlier xirvio version has none'
        )
        return f'not {what} written by xirvio {tool} ({why})'
    if data['tool'] != tool:
        other = data['tool']
        return f'not {what} written by xirvio {tool} (it is marked as written by xirvio {other})'
    listed = {str(f) for f in data['files']}  # type: ignore[union-attr]
    folders = tuple(f for f in listed if f.endswith('/'))
    for name in _listing(folder):
        if name not in listed and not name.startswith(folders):
            return (
                f'not {what} written by xirvio {tool} alone (it holds {name}, which xirvio '
                f'{tool} did not write)'
            )
    return None


def owned_by(tool: str, what: str = 'an output') -> Replaceable:
    """Return the :data:`Replaceable` test of ``xirvio TOOL``'s outputs (see :func:`not_owned`)."""
    return lambda path: not_owned(path, tool, what)


def _resolved(path: str | Path) -> Path:
    try:
        return Path(path).expanduser().resolve()
    except (OSError, RuntimeError):  # a symbolic-link loop: compare the path as written
        return Path(os.path.abspath(Path(path).expanduser()))


def _protected(target: Path) -> str | None:
    """Return why ``target`` may never be replaced: the current folder, above it, or home."""
    path = _resolved(target)
    if _resolved(Path.cwd()).is_relative_to(path):
        return 'the current folder or one above it'
    if path == _resolved(Path.home()):
        return 'the home folder'
    return None


def check_not_input(
    out: str | Path, inputs: Iterable[str | Path], only_same: bool = False
) -> None:
    """
    Refuse an output that is, contains, or sits inside one of ``inputs``.

    Paths are compared after resolving symbolic links, so a link to an input is the input. With
    ``only_same``, only an output that is an input is refused (for tools that add files to their
    output folder and never remove any).

    Raises
    ------
    XirvioError
        Naming the input and how the output would touch it.

    """
    target = _resolved(out)
    for given in inputs:
        relation = _relation(target, _resolved(given))
        if relation is None or (only_same and relation != 'is'):
            continue
        raise XirvioError(
            f'{out} {relation} the input {given}; writing it could destroy the input, so choose '
            'an output outside the inputs'
        )


def _relation(a: Path, b: Path) -> str | None:
    """Return how resolved ``a`` lies to resolved ``b``: is, contains, sits inside, or None."""
    if a == b:
        return 'is'
    if b.is_relative_to(a):
        return 'contains'
    if a.is_relative_to(b):
        return 'sits inside'
    return None


def check_apart(outputs: dict[str, str | Path | None]) -> None:
    """
    Refuse two outputs of one command where one is, contains, or sits inside the other.

    ``outputs`` maps each option (``'--out'``) to its path (None: not written).

    Raises
    ------
    XirvioError
        Naming both options and paths.

    """
    given = [(opt, p, _resolved(p)) for opt, p in outputs.items() if p is not None]
    for i, (opt_a, a, ra) in enumerate(given, start=1):
        for opt_b, b, rb in given[i:]:
            relation = _relation(ra, rb)
            if relation is None:
                continue
            raise XirvioError(
                f'{opt_a} {a} {relation} {opt_b} {b}; one output may not hold another, so '
                'choose separate folders'
            )


def check_parent(target: str | Path) -> None:
    """
    Check that ``target`` can be created: its nearest existing parent is a writable folder.

    Raises
    ------
    XirvioError
        Naming the parent that is a file, or that cannot be written.

    """
    path = Path(target)
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise XirvioError(f'{path}: cannot be created: {parent} is a file, not a folder')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise XirvioError(f'{path}: cannot be created: no permission to write in {parent}')
    try:  # what stops root too (a read-only file system, /sys, /proc) shows only when trying
        os.rmdir(tempfile.mkdtemp(prefix='.xirvio-probe-', dir=parent))
    except OSError as exc:
        raise XirvioError(
            f'{path}: cannot be created in {parent} ({exc.strerror or exc})'
        ) from exc


def check_folder(path: str | Path) -> None:
    """
    Check that files can be written into the folder ``path`` (which may exist).

    Raises
    ------
    XirvioError
        When ``path`` is a file, cannot be written, or cannot be created.

    """
    folder = Path(path)
    if not folder.exists():
        check_parent(folder)
    elif not folder.is_dir():
        raise XirvioError(f'{folder} is a file, not a folder')
    elif not os.access(folder, os.W_OK | os.X_OK):
        raise XirvioError(f'{folder}: no permission to write in it')


def check_output(
    out: str | Path,
    overwrite: bool = False,
    inputs: Iterable[str | Path] = (),
    folder: bool = True,
    replaceable: Replaceable | None = None,
    empty_ok: bool = False,
) -> None:
    """
    Check ``out`` before any work is done, so that a run fails at once, not after an hour.

    Parameters
    ----------
    out
        The output to create.
    overwrite
        Whether an existing ``out`` may be replaced.
    inputs
        What the writer reads; ``out`` may not be, contain or sit inside any of them.
    folder
        True when ``out`` is a folder, False for a file; an existing output of the other kind
        is never replaced.
    replaceable
        Says why an existing ``out`` is not an earlier output of this tool (None when it is);
        ``--overwrite`` replaces only those. The current folder, the folders above it and the
        home folder are never replaced. Tools pass :func:`owned_by` (the ownership rule).
    empty_ok
        An existing empty folder counts as absent: no ``--overwrite`` is needed to replace it.

    Raises
    ------
    XirvioError
        Saying which of these checks failed.

    """
    target = Path(out)
    check_not_input(target, inputs)
    empty = folder and target.is_dir() and not target.is_symlink() and not any(target.iterdir())
    if (target.exists() or target.is_symlink()) and not (empty_ok and empty):
        if target.is_dir() != folder:
            have, want = ('folder', 'file') if target.is_dir() else ('file', 'folder')
            raise XirvioError(
                f'{target} already exists and is a {have}, the output is a {want}; '
                '--overwrite will not replace one with the other, so remove it or choose '
                'another output'
            )
        reason = _protected(target) or (replaceable(target) if replaceable else None)
        if reason is not None:  # not this tool's: no flag would replace it, so none is offered
            raise XirvioError(
                f'{target} already exists and is {reason}; --overwrite replaces only an earlier '
                'output of this tool, so choose another output (or remove it yourself if '
                'nothing there is needed)'
            )
        if not overwrite:
            raise XirvioError(f'{target} already exists; pass --overwrite to replace it')
    check_parent(target)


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
    with signals_interrupt():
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
            with _signals_held():
                _replace(work, target, holder)
        except (OSError, sqlite3.Error) as exc:
            full = isinstance(exc, sqlite3.Error) or getattr(exc, 'errno', None) == errno.ENOSPC
            hint = '; free some space and run again' if full else ''
            raise XirvioError(
                f'{target}: not written ({describe_os_error(exc)}); nothing was left{hint}'
            ) from exc
        finally:
            with _signals_held():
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


def read_text(path: str | Path) -> str:
    """
    Return the text of ``path`` (UTF-8).

    Raises
    ------
    XirvioError
        When the file is not text (binary or another encoding), naming it.

    """
    p = Path(path)
    try:
        return p.read_text(encoding='utf-8')
    except UnicodeDecodeError as exc:
        raise XirvioError(
            f'{p}: not a text file (byte {exc.start} is not UTF-8); expected KITTI text'
        ) from exc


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
        raise _not_written(path, exc) from exc
    try:
        with os.fdopen(fd, 'wb') as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _not_written(path, exc) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _not_written(path: Path, exc: OSError) -> XirvioError:
    hint = '; free some space and run again' if exc.errno == errno.ENOSPC else ''
    return XirvioError(f'{path}: not written ({exc.strerror or exc}){hint}')


@contextmanager
def run_lock(folder: str | Path, enabled: bool = True) -> Iterator[None]:
    """
    Hold the lock of the run in ``folder``, so that a second run there fails at once.

    The lock is an ``flock`` on a file in the temporary folder named after the resolved path
    (nothing is written near ``folder``, which may not exist yet); the kernel drops it when the
    process dies, so a killed run leaves no stale lock. Does nothing unless ``enabled`` (the
    other ranks of a distributed run), or where no lock file can be opened.

    Raises
    ------
    XirvioError
        When another process holds the lock.

    """
    if not enabled:
        yield
        return
    import fcntl
    import hashlib

    path = Path(folder)
    key = hashlib.sha1(os.fsencode(_resolved(path))).hexdigest()[:16]  # any file name
    lock = Path(tempfile.gettempdir()) / f'xirvio-run-{key}.lock'
    try:
        fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o666)
    except OSError:  # another user's lock file, a read-only /tmp: run without the lock
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise XirvioError(
            f'{path} is in use by another run (lock {lock}); wait for it to end, or choose '
            'another --out'
        ) from None
    try:
        yield
    finally:
        os.close(fd)  # the file stays: removing it would let two runs lock two files


def read_image_file(path: str | Path, flags: int | None = None) -> Any:
    """
    Return the image in the file ``path`` decoded by OpenCV (None: not a readable image).

    ``flags`` are ``cv2.imdecode``'s (default ``cv2.IMREAD_UNCHANGED``). The bytes are read by
    Python, which takes any file name; ``cv2.imread`` takes the name as UTF-8 text and crashes
    on one that is not (a Linux name may hold any byte).

    Raises
    ------
    XirvioError
        When the file exists but cannot be read (no permission, a folder), naming it.

    """
    import cv2
    import numpy as np

    p = Path(path)
    if not p.exists():
        return None
    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as exc:
        raise XirvioError(f'{p}: cannot be read ({exc.strerror or exc})') from exc
    if data.size == 0:
        return None
    try:
        return cv2.imdecode(data, cv2.IMREAD_UNCHANGED if flags is None else flags)
    except cv2.error:
        return None


def write_image_file(path: str | Path, image: Any) -> None:
    """
    Encode ``image`` in the format its name's suffix gives (``.png``) and write it to ``path``.

    The bytes are written by Python (see :func:`read_image_file`).

    Raises
    ------
    XirvioError
        When OpenCV cannot encode the image, or the file cannot be written, naming it.

    """
    import cv2

    p = Path(path)
    try:
        ok, encoded = cv2.imencode(p.suffix or '.png', image)
    except cv2.error as exc:
        raise XirvioError(f'{p}: the image cannot be encoded ({exc.err or exc})') from exc
    if not ok:
        raise XirvioError(f'{p}: the image cannot be encoded as {p.suffix or ".png"}')
    try:
        p.write_bytes(encoded.tobytes())
    except OSError as exc:
        raise _not_written(p, exc) from exc
