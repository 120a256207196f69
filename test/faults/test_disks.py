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


"""Fault class: full disks and read-only places: one line naming the path and the cause."""

import contextlib
import os
from pathlib import Path
import subprocess
import sys

import pytest


@contextlib.contextmanager
def _mounted(where: Path, options: str):
    where.mkdir()
    done = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(where)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here (needs root): {done.stderr.decode().strip()}')
    try:
        yield where
    finally:
        subprocess.run(['umount', str(where)], capture_output=True)


needs_root = pytest.mark.skipif(
    sys.platform != 'linux' or os.geteuid() != 0, reason='mounting a small tmpfs needs root'
)


@needs_root
def test_a_read_only_file_system_is_named(xirvio, synth_odometry, tmp_path):
    with _mounted(tmp_path / 'ro', 'ro,size=1m') as ro:
        xirvio.fails(
            'kitti2bag', synth_odometry / 'sequences' / '00', '-o', ro / 'bag', '--quiet',
            match=f'read-only file system: {ro}',
        )  # fmt: skip


@needs_root
def test_a_full_disk_is_named_and_nothing_is_left(xirvio, synth_odometry, tmp_path):
    with _mounted(tmp_path / 'full', 'size=64k') as full:
        xirvio.fails(
            'kitti2bag', synth_odometry / 'sequences' / '00', '-o', full / 'bag', '--quiet',
            match=f'no space left on the device of {full}',
        )  # fmt: skip
        assert list(full.iterdir()) == []


@needs_root
def test_a_full_flow_cache_is_named_and_nothing_is_left(xirvio, synth_odometry, tmp_path):
    with _mounted(tmp_path / 'full', 'size=64k') as full:
        xirvio.fails(
            'train', '--data', synth_odometry, '--out', tmp_path / 'run', '--cache', full / 'c',
            '--max-steps', '1', '--variant', 'tiny', '--quiet',
            match=f'flow cache {full / "c"}: not written (no space left on the device of',
        )  # fmt: skip
        assert [p.name for p in (full / 'c').iterdir() if p.suffix == '.npy'] == []
