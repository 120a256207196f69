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

"""Output folders that appear whole or not at all."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
import shutil
import tempfile

from xirvio_ros.errors import XirvioError


@contextmanager
def atomic_dir(final: str | Path, overwrite: bool = False, create: bool = True) -> Iterator[Path]:
    """
    Yield a temporary path that is renamed to ``final`` on success.

    The path is ``.NAME.partial-XXXX/NAME`` beside ``final``, so it already carries the final
    name (rosbag2 names its storage file after its folder). On any exception, Ctrl-C included,
    the temporary folder is removed and ``final`` is untouched.

    Parameters
    ----------
    final
        The folder to create.
    overwrite
        Replace an existing ``final``.
    create
        Create the yielded folder; False leaves it to the caller (for writers that insist
        on creating their folder themselves).

    Raises
    ------
        XirvioError: if ``final`` exists and ``overwrite`` is False.

    """
    target = Path(final)
    if target.exists() and not overwrite:
        raise XirvioError(f'{target} already exists; pass --overwrite to replace it')
    target.parent.mkdir(parents=True, exist_ok=True)
    holder = Path(tempfile.mkdtemp(prefix=f'.{target.name}.partial-', dir=target.parent))
    work = holder / target.name
    try:
        if create:
            work.mkdir()
        yield work
        if not target.exists():
            work.rename(target)
            return
        old = holder / f'{target.name}.old'
        target.rename(old)
        try:
            work.rename(target)
        except OSError:
            old.rename(target)
            raise
    finally:
        shutil.rmtree(holder, ignore_errors=True)
