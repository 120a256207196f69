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
Fault class: tracebacks. Every subcommand that writes, on a target it cannot write: one line.

Two targets stop even root (the tests run as root in CI, and ``chmod`` does not stop root):

- a parent that is a regular file (``FILE/out``: ENOTDIR for everyone);
- a folder under ``/sys`` (sysfs refuses ``mkdir`` with EPERM, root included): a read-only
  target.

A full disk is a small tmpfs, mounted where the test may (skipped elsewhere).
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest


READ_ONLY = Path('/sys/xirvio-fault-test/out')


def _sys_refuses() -> bool:
    try:
        READ_ONLY.parent.mkdir()
    except OSError:
        return True
    READ_ONLY.parent.rmdir()
    return False


def _commands(target, synth_odometry, fault_ckpt, fault_model, fault_bag, cache, tmp_path):
    return {
        'synth': ['synth', '--frames', 2, '--size', '32x64', '--out', target, '--quiet'],
        'kitti2bag': ['kitti2bag', synth_odometry, '-o', target, '--quiet'],
        'train': ['train', '--data', synth_odometry, '--out', target, '--batch', 2,
                  '--max-steps', 1, '--cache', cache, '--quiet'],
        'export': ['export', fault_ckpt, '-o', target],
        'eval': ['eval', '--model', fault_model, '--data', synth_odometry, '--seqs', '00',
                 '--repeats', 1, '--out', target, '--cache', cache, '--quiet'],
        'replay': ['replay', fault_bag, '--model', fault_model, '-o', target, '--quiet',
                   '--plots', tmp_path / 'plots'],
        'replay --plots': ['replay', fault_bag, '--model', fault_model, '--quiet', '--plots',
                           target],
        'demo': ['demo', '--out', target, '--minutes', 0.01, '--quiet'],
        'bench learn': ['bench', 'learn', '--kitti', tmp_path, '--out', target, '--minutes', 0.01],
    }  # fmt: skip


COMMANDS = [
    'synth', 'kitti2bag', 'train', 'export', 'eval', 'replay', 'replay --plots', 'demo',
    'bench learn',
]  # fmt: skip


@pytest.mark.parametrize('where', ['parent-is-a-file', 'read-only'])
@pytest.mark.parametrize('command', COMMANDS)
def test_unwritable_target_is_one_line(
    xirvio, synth_odometry, fault_ckpt, fault_model, fault_bag, flow_cache, tmp_path, command,
    where,
):  # fmt: skip
    if where == 'read-only':
        if not _sys_refuses():
            pytest.skip('/sys accepts mkdir here; no read-only target that stops this user')
        target = READ_ONLY
    else:
        (tmp_path / 'a-file').write_text('not a folder\n')
        target = tmp_path / 'a-file' / 'out'
    args = _commands(target, synth_odometry, fault_ckpt, fault_model, fault_bag, flow_cache,
                     tmp_path)[command]  # fmt: skip
    line = xirvio.fails(*args)
    assert str(target.parent) in line, line
    assert (tmp_path / 'a-file').read_text() == 'not a folder\n' if where != 'read-only' else True


def test_no_traceback_reaches_the_terminal(tmp_path):
    (tmp_path / 'a-file').write_text('x')
    cmd = [sys.executable, '-m', 'xirvio_ros.app.cli', 'synth', '--frames', '2', '--out',
           str(tmp_path / 'a-file' / 'out'), '--quiet']  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and proc.stderr.count('\n') == 1, proc.stderr
    assert 'Traceback' not in proc.stderr and 'is a file, not a folder' in proc.stderr


@pytest.fixture
def full_disk(tmp_path):
    mount = tmp_path / 'small'
    mount.mkdir()
    if os.geteuid() != 0:
        pytest.skip('mounting a small tmpfs needs root')
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=96k', 'tmpfs', str(mount)],
                          capture_output=True)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.decode().strip()}')
    try:
        yield mount
    finally:
        if subprocess.run(['umount', str(mount)]).returncode != 0:
            subprocess.run(['umount', '-l', str(mount)], check=True)  # busy: detach it lazily


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_full_disk_is_one_line_and_leaves_nothing(xirvio, synth_odometry, full_disk, storage):
    line = xirvio.fails('kitti2bag', synth_odometry, '-o', full_disk / 'bag', '--storage',
                        storage, '--quiet')  # fmt: skip
    assert 'free some space' in line, line
    assert os.listdir(full_disk) == []


def test_full_disk_export_is_one_line_and_leaves_nothing(fault_ckpt, full_disk):
    # In a child process: torch's own file writer aborts the process on a full disk.
    cmd = [sys.executable, '-m', 'xirvio_ros.app.cli', 'export', str(fault_ckpt), '-o',
           str(full_disk / 'm.ts')]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and proc.stderr.count('\n') == 1, proc.stderr[-2000:]
    assert 'no space left on the device of' in proc.stderr
    assert os.listdir(full_disk) == []
