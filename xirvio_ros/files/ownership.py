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
Ownership marks: which tool wrote an output folder, and may ``--overwrite`` replace it.

Every output folder carries :data:`MANIFEST` (:func:`write_manifest`), naming the tool that
wrote it and the files it wrote; ``--overwrite`` replaces a folder only when :func:`not_owned`
finds that tool's mark and no file the manifest does not list.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import json
import os
from pathlib import Path

from xirvio_ros.files.atomic import write_bytes_atomic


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
