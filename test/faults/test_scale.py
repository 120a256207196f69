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
Fault classes: scale of bags and duplicated identities (issue 34, item 7).

A bag of the shared 12 images and 100,000 IMU messages at 10 kHz goes through ``xirvio
replay`` and ``xirvio play --rate 1000`` in bounded time and memory (the peak resident memory
of the child process), with progress shown; two ``xirvio play`` of one bag at once both
publish all of it.
"""

from pathlib import Path
import subprocess
import sys
import time

from faultkit import BIN
import pytest
from xirvio_ros.bag.reader import iter_raw
from xirvio_ros.bag.writer import add_topic, open_writer
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts


IMU_TOPIC = '/kitti/oxts/imu'
IMU_COUNT = 100_000
#: The peak of a child process, measured inside it (RUSAGE_SELF, kB).
PEAK = ('import resource, sys; from xirvio_ros.app.cli import main; rc = main(sys.argv[1:]); '
        'print("peak_kb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); '
        'sys.exit(rc)')  # fmt: skip


@pytest.fixture(scope='module')
def big_bag(synth_bag, tmp_path_factory) -> Path:
    """Return ``synth_bag`` with its IMU replaced by 100,000 samples at 10 kHz from its start."""
    from xirvio_ros.bag.reader import bag_topics

    out = tmp_path_factory.mktemp('scale') / 'big'
    have = bag_topics(synth_bag)
    types = m.rosbags_types()
    first = None
    with open_writer(out) as writer:
        conns = {t: add_topic(writer, t, i.msgtype, i.qos) for t, i in have.items()}
        for topic, _, t_log, raw in iter_raw(synth_bag):
            first = t_log if first is None else first
            if topic != IMU_TOPIC:
                writer.write(conns[topic], t_log, raw)
        for i in range(IMU_COUNT):
            t = first + i * 100_000
            msg = m.imu(types, t, 'imu', [0.0, 0.0, 9.81, 0.0, 0.0, 0.0], None)
            writer.write(conns[IMU_TOPIC], t, ts.serialize(msg, ts.IMU))
    return out


def _peak_run(*args: object, timeout: float = 120) -> tuple[subprocess.CompletedProcess, float]:
    began = time.monotonic()
    done = subprocess.run([sys.executable, '-c', PEAK, *(str(a) for a in args)],
                          capture_output=True, text=True, timeout=timeout)  # fmt: skip
    return done, time.monotonic() - began


def _peak_mb(err: str) -> float:
    line = [x for x in err.splitlines() if x.startswith('peak_kb')][-1]
    return int(line.split()[1]) / 1024


@pytest.mark.slow
def test_replay_of_100000_imu_messages_is_bounded_in_time_and_memory(
    big_bag, tiny_model, tmp_path
):
    done, seconds = _peak_run('replay', big_bag, '--model', tiny_model, '-o', tmp_path / 'o',
                              '--plots', tmp_path / 'p')  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert 'Traceback' not in done.stderr
    assert 'replay' in done.stderr and '100%' in done.stderr  # the progress bar
    assert seconds < 90, seconds
    assert _peak_mb(done.stderr) < 2000, done.stderr


@pytest.mark.slow
def test_play_of_100000_imu_messages_at_rate_1000_is_bounded(big_bag, synth_bag):
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    small, _ = _peak_run('play', synth_bag, '--rate', '1000', '--quiet')
    done, seconds = _peak_run('play', big_bag, '--rate', '1000')
    assert done.returncode == 0, done.stderr
    assert f'{IMU_TOPIC}  {IMU_COUNT}' in done.stdout, done.stdout
    assert 'play' in done.stderr and 'msg' in done.stderr  # the progress bar
    assert seconds < 60, seconds
    # the messages stream: 100,000 of them cost less than 200 MB over 111 (torch and rclpy
    # loaded in both)
    assert _peak_mb(done.stderr) - _peak_mb(small.stderr) < 200, done.stderr


@pytest.mark.slow
def test_two_plays_of_one_bag_at_once_both_publish_all_of_it(synth_bag):
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    cmd = [str(BIN / 'xirvio'), 'play', str(synth_bag), '--quiet', '--rate', '4']
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]  # fmt: skip
    outs = [p.communicate(timeout=60) for p in procs]
    for proc, (out, err) in zip(procs, outs, strict=True):
        assert proc.returncode == 0, err
        assert 'Traceback' not in err
        assert out.startswith('played ') and 'stopped' not in out, out
    assert outs[0][0].splitlines()[1:] == outs[1][0].splitlines()[1:]  # the same counts
