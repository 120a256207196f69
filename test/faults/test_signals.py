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
Fault class: left behind. SIGTERM and SIGHUP (``timeout``, a closed shell) clean up too.

What a SIGKILL leaves (a temporary folder) the next run of the same tool removes, unless it is
in use or another tool's (S03 of issue 20's table).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest


def _stop_midway(args, partial_glob, folder, signum):
    """Start ``xirvio ARGS``, wait for its partial output, send ``signum``; return the process."""
    proc = subprocess.Popen(
        [sys.executable, '-m', 'xirvio_ros.app.cli', *map(str, args)],
        stderr=subprocess.PIPE,
        text=True,
        # A background job may be started with signals ignored; give the child the defaults.
        preexec_fn=lambda: [signal.signal(s, signal.SIG_DFL) for s in (signal.SIGHUP,)],
    )
    deadline = time.time() + 60
    while not list(folder.glob(partial_glob)) and time.time() < deadline:
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    return proc, err


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGHUP], ids=['SIGTERM', 'SIGHUP'])
def test_synth_cleans_up_on_signal(tmp_path, signum):
    args = ['synth', '--frames', 150, '--size', '32x64', '--out', tmp_path / 'big', '--quiet']
    proc, err = _stop_midway(args, '.big.partial-*/big/sequences/00/image_2/*.png', tmp_path,
                             signum)  # fmt: skip
    assert proc.returncode == 128 + signum, err
    assert signal.Signals(signum).name in err and 'Traceback' not in err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGHUP], ids=['SIGTERM', 'SIGHUP'])
def test_kitti2bag_cleans_up_on_signal(big_odometry, tmp_path, signum):
    src = tmp_path / 'src'
    big_odometry(src, 3000)
    out = tmp_path / 'out'
    out.mkdir()
    args = ['kitti2bag', src, '-o', out / 'b', '--quiet']
    proc, err = _stop_midway(args, '.b.partial-*/b/*.mcap', out, signum)
    assert proc.returncode == 128 + signum, err
    assert 'Traceback' not in err
    assert os.listdir(out) == []


def test_export_onto_a_folder_leaves_no_temporary_file(xirvio, fault_ckpt, tmp_path):
    for name, match in (('models', 'NAME.ts'), ('models.ts', 'is a folder')):
        (tmp_path / name).mkdir()
        xirvio.fails('export', fault_ckpt, '-o', tmp_path / name, '--overwrite', match=match)
        assert os.listdir(tmp_path / name) == []
    assert sorted(os.listdir(tmp_path)) == ['models', 'models.ts']


# A killed run (S03) ------------------------------------------------------------------------


_KILLED_WRITER = """
import os, signal, sys
from xirvio_ros.files.folders import atomic_dir
with atomic_dir(sys.argv[1], tool=sys.argv[2]) as work:
    (work / 'half.mcap').write_bytes(b'half a bag')
    os.kill(os.getpid(), signal.SIGKILL)
"""


def _killed_run(out: Path, tool: str) -> Path:
    """Leave what a SIGKILLed ``xirvio TOOL`` writing ``out`` leaves; return its folder."""
    before = set(out.parent.glob(f'.{out.name}.partial-*'))
    done = subprocess.run([sys.executable, '-c', _KILLED_WRITER, str(out), tool], timeout=60)
    assert done.returncode == -9
    (partial,) = set(out.parent.glob(f'.{out.name}.partial-*')) - before
    return partial


def test_the_next_run_removes_what_a_killed_run_left(xirvio, synth_odometry, tmp_path, caplog):
    # S03: the temporary folder of a SIGKILLed kitti2bag stayed, and more piled up.
    out = tmp_path / 'bag'
    partial = _killed_run(out, 'kitti2bag')
    other = _killed_run(tmp_path / 'other', 'kitti2bag')  # another output's: not this run's
    rc, _, err = xirvio('kitti2bag', synth_odometry, '-o', out, '--quiet')
    assert rc == 0, err
    assert not partial.exists() and other.exists()
    assert f'removed {partial}, left by an earlier run that was killed' in caplog.text


def test_a_temporary_folder_in_use_or_of_another_tool_is_kept(tmp_path, caplog):
    import fcntl

    from xirvio_ros.files.folders import PARTIAL_MARK, remove_stale_partials

    replay = _killed_run(tmp_path / 'bag', 'replay')
    running = _killed_run(tmp_path / 'bag', 'kitti2bag')  # a second one; held as if running
    fd = os.open(running / PARTIAL_MARK, os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        assert remove_stale_partials(tmp_path / 'bag', 'kitti2bag') == []
    finally:
        os.close(fd)
    assert replay.exists() and running.exists()
    assert remove_stale_partials(tmp_path / 'bag', 'kitti2bag') == [running]
    old = tmp_path / '.bag.partial-old12345'  # an earlier version's: no mark, only named
    (old / 'bag').mkdir(parents=True)
    assert remove_stale_partials(tmp_path / 'bag', 'kitti2bag') == [] and old.exists()
    assert f'{old} looks like the temporary folder' in caplog.text


def test_eval_on_sigterm_exits_143_and_leaves_no_output(fault_ckpt, synth_odometry, tmp_path):
    # Round 2's case: eval --model exited -15 and left its output folder.
    out = tmp_path / 'out'
    args = ['eval', '--model', fault_ckpt, '--data', synth_odometry, '--seqs', '00',
            '--repeats', '100', '--iterations', '64', '--out', out, '--quiet']  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, '-m', 'xirvio_ros.app.cli', *map(str, args)],
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(4.0)  # imports, the model, the first repeats
    assert proc.poll() is None, 'eval ended before the signal: give it more work'
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert 'SIGTERM' in err and 'Traceback' not in err
    assert os.listdir(tmp_path) == []
