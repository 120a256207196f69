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
The fail-fast output checks a writer runs before any work.

:func:`check_output`: the output may not exist (unless overwriting), may not be, contain or
sit inside one of its inputs, and its nearest existing parent must be a folder that can be
written.
"""

from __future__ import annotations

from collections.abc import Iterable
import os
from pathlib import Path
import tempfile

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.ownership import Replaceable
from xirvio_ros.files.text import not_writable, write_failure


def resolved_path(path: str | Path) -> Path:
    try:
        return Path(path).expanduser().resolve()
    except (OSError, RuntimeError):  # a symbolic-link loop: compare the path as written
        return Path(os.path.abspath(Path(path).expanduser()))


def _protected(target: Path) -> str | None:
    """Return why ``target`` may never be replaced: the current folder, above it, or home."""
    path = resolved_path(target)
    if resolved_path(Path.cwd()).is_relative_to(path):
        return 'the current folder or one above it'
    if path == resolved_path(Path.home()):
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
    target = resolved_path(out)
    for given in inputs:
        relation = _relation(target, resolved_path(given))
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
    given = [(opt, p, resolved_path(p)) for opt, p in outputs.items() if p is not None]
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
    reason = not_writable(parent)
    if reason is not None:
        raise XirvioError(f'{path}: cannot be created ({reason})')
    try:  # what stops root too (a read-only file system, /sys, /proc) shows only when trying
        os.rmdir(tempfile.mkdtemp(prefix='.xirvio-probe-', dir=parent))
    except OSError as exc:
        raise XirvioError(f'{path}: cannot be created ({write_failure(parent, exc)})') from exc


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
    elif (reason := not_writable(folder)) is not None:
        raise XirvioError(f'{folder}: cannot be written ({reason})')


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
