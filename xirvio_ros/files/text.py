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

"""Text inputs and OS errors in one line: the file named, the cause said."""

from __future__ import annotations

import errno
import os
from pathlib import Path
import shutil
import sqlite3

from xirvio_ros.core.errors import XirvioError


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


#: Free space below which a write error without an errno is taken as a full disk [bytes].
LOW_SPACE_BYTES = 1 << 20


def _free_bytes(where: Path) -> int | None:
    for folder in (where, *where.parents):
        try:
            return shutil.disk_usage(folder).free
        except OSError:
            continue
    return None


def write_failure(where: str | Path, exc: OSError | sqlite3.Error) -> str:
    """
    Return why writing at ``where`` failed, in the words a user looks for, as one line.

    ``no space left on the device of PATH``, ``read-only file system: PATH``, ``permission
    denied: PATH``, else :func:`describe_os_error`. A short write without an errno (numpy's
    ``N requested and M written``, sqlite3's disk I/O error) on a nearly full disk is the first.
    """
    path = Path(where)
    code = getattr(exc, 'errno', None)
    if code is None:
        free = _free_bytes(path)
        if free is not None and free < LOW_SPACE_BYTES:
            code = errno.ENOSPC
    if code in (errno.ENOSPC, errno.EDQUOT):
        return f'no space left on the device of {path}'
    if code == errno.EROFS:
        return f'read-only file system: {path}'
    if code in (errno.EACCES, errno.EPERM):
        return f'permission denied: {path}'
    return describe_os_error(exc) if isinstance(exc, OSError | sqlite3.Error) else str(exc)


def not_writable(folder: str | Path) -> str | None:
    """
    Return why files cannot be written in the existing folder ``folder`` (None: they can).

    ``read-only file system: FOLDER`` or ``permission denied: FOLDER``.
    """
    path = Path(folder)
    if os.access(path, os.W_OK | os.X_OK):
        return None
    try:
        if os.statvfs(path).f_flag & os.ST_RDONLY:
            return f'read-only file system: {path}'
    except OSError:
        pass
    return f'permission denied: {path}'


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
