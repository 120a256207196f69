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

from pathlib import Path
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
