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

"""A run lock: one run at a time writes into a folder."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import os
from pathlib import Path
import tempfile

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.checks import resolved_path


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
    key = hashlib.sha1(os.fsencode(resolved_path(path))).hexdigest()[:16]  # any file name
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
