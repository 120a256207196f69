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
Fault class: silent wrong results from the command line (issue 20).

A list option that names a set (sequences, data roots, topics, degradations) refuses a repeated
entry instead of counting it twice; every sequence asked for is evaluated (or trained on) or
refused, never dropped without a word (B03-B05 of issue 20's table); an empty text option is
refused instead of meaning its default; ``kitti2bag --resize`` only downscales; ``xirvio play``
ends on a stop signal with the documented exit status.
"""

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from faultkit import eval_command
import numpy as np
import pytest
from xirvio_ros.app.cli import build_parser
from xirvio_ros.app.cli.args import subcommand_options


def _poses(path: Path, frames: int, scale: float = 1.0) -> None:
    """Write a KITTI pose file: a gentle left curve, 1 m a frame (``scale``: of the steps)."""
    rows = []
    for k in range(frames):
        yaw = 0.002 * k
        rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
        t = np.array([np.sin(yaw), 0.0, np.cos(yaw)]) * k * scale
        rows.append(np.hstack([rot, t[:, None]]).reshape(-1))
    np.savetxt(path, np.array(rows), fmt='%.9e')


@pytest.fixture
def pose_files(tmp_path: Path) -> tuple[Path, Path]:
    """Return ``(gt, results)`` folders with sequences 09 and 10 (results 2 % too long)."""
    gt, results = tmp_path / 'gt', tmp_path / 'results'
    gt.mkdir()
    results.mkdir()
    for seq, frames in (('09', 300), ('10', 250)):
        _poses(gt / f'{seq}.txt', frames)
        _poses(results / f'{seq}.txt', frames, scale=1.02)
    return gt, results


@pytest.mark.parametrize('seqs', [['09', '09'], ['09', '09', '10']], ids=['09-09', '09-09-10'])
def test_eval_refuses_a_sequence_given_twice(xirvio, pose_files, seqs):
    # Was: an 'all' row over twice the segments of 09, and 09 pooled twice with 10.
    gt, results = pose_files
    line = xirvio.fails('eval', '--gt', gt, '--results', results, '--seqs', *seqs,
                        match='--seqs')  # fmt: skip
    assert '09 is given twice' in line


def test_eval_of_distinct_sequences_still_pools_them(xirvio, pose_files):
    gt, results = pose_files
    rc, out, err = xirvio('eval', '--gt', gt, '--results', results, '--seqs', '09', '10')
    assert rc == 0, err
    rows = {ln.split()[0]: ln.split() for ln in out.splitlines()[1:]}
    assert set(rows) == {'09', '10', 'all'}
    assert int(rows['all'][-1]) == int(rows['09'][-1]) + int(rows['10'][-1])


@pytest.mark.parametrize(
    ('seq', 'said'),
    [
        ('01', 'has no sequences/01 (it has 00)'),  # B05
        ('0', 'has no sequences/0 (it has 00)'),  # B04
        ('../00', "'../00' is a path, not a sequence name"),  # B03
    ],
)
def test_every_sequence_asked_for_is_evaluated_or_refused(
    xirvio, tiny_model, synth_odometry, flow_cache, tmp_path, seq, said
):
    # B03-B05: eval --seqs 00 01 evaluated 00 and dropped 01 without a word.
    args = eval_command(tiny_model, synth_odometry, flow_cache, tmp_path / 'e', '00', seq)
    xirvio.fails(*args, match=said)
    assert list(tmp_path.iterdir()) == []


def test_train_refuses_a_sequence_it_would_drop(xirvio, synth_odometry, flow_cache, tmp_path):
    # As B05 for training: --seqs 00 01 trained on 00 alone without a word.
    xirvio.fails('train', '--data', synth_odometry, '--out', tmp_path / 'run', '--cache',
                 flow_cache, '--max-steps', 1, '--quiet', '--seqs', '00', '01',
                 match='--seqs: sequence 01 is not complete under --data')  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def _list_cases(tmp: Path) -> dict[str, list[object]]:
    data, model, bag = tmp / 'data', tmp / 'm.ts', tmp / 'bag'
    synth = ['synth', '--out', tmp / 'out', '--frames', '4', '--size', '32x64', '--quiet']
    return {
        'train --data': ['train', '--data', data, data, '--out', tmp / 'run'],
        'train --seqs': ['train', '--data', data, '--seqs', '00', '01', '00', '--out', tmp / 'r'],
        'calibrate --data': ['calibrate', model, '--data', data, data, '--seqs', '00', '-o',
                             tmp / 'c.ts'],
        'calibrate --seqs': ['calibrate', model, '--data', data, '--seqs', '00', '00', '-o',
                             tmp / 'c.ts'],
        'eval --data': ['eval', '--model', model, '--data', data, data, '--seqs', '00',
                        '--out', tmp / 'e'],
        'eval --seqs': ['eval', '--model', model, '--data', data, '--seqs', '05', '05',
                        '--out', tmp / 'e'],
        'play --topics': ['play', bag, '--topics', '/kitti/oxts/imu', '/kitti/oxts/imu'],
        'synth --degrade': [*synth, '--degrade', 'dark:0-1', '--degrade', 'dark:0-1'],
    }  # fmt: skip


@pytest.mark.parametrize('case', list(_list_cases(Path())))
def test_every_set_option_refuses_a_repeated_entry(xirvio, tmp_path, case):
    argv = _list_cases(tmp_path)[case]
    option = case.split()[1]
    line = xirvio.fails(*argv, match=f'argument {option}')
    assert 'given twice' in line and 'give each once' in line
    assert not (tmp_path / 'out').exists()  # synth wrote nothing


def test_paths_are_the_same_when_they_resolve_to_the_same_folder(xirvio, tmp_path):
    root = tmp_path / 'root'
    root.mkdir()
    (tmp_path / 'link').symlink_to(root, target_is_directory=True)
    for again in (tmp_path / 'link', tmp_path / 'root' / '..' / 'root', Path(f'{root}/')):
        line = xirvio.fails('train', '--data', root, again, '--out', tmp_path / 'run',
                            match='argument --data')  # fmt: skip
        assert 'give each once' in line
    assert not (tmp_path / 'run').exists()


def test_every_list_option_of_every_subcommand_is_a_set():
    # One rule for all: a list option (nargs + or *, or repeatable) takes each entry once.
    # Fixed-length vectors (replay --extrinsic: nargs=7) are numbers, not sets.
    from xirvio_ros.core.options import UniqueList

    append = type(argparse.ArgumentParser().add_argument('--x', action='append'))  # its class
    lists = set()
    for name, strings, action in subcommand_options(build_parser()):
        repeatable = isinstance(action, append | UniqueList)
        if action.nargs in ('+', '*') or repeatable:
            lists.add(f'{name} {strings[0]}')
            assert isinstance(action, UniqueList), f'{name} {list(strings)}'
    expected = {f'{c} {o}' for c in ('train', 'calibrate', 'eval') for o in ('--data', '--seqs')}
    assert lists == expected | {'play --topics', 'synth --degrade', 'bench --variant',
                                'bench --backends'}  # fmt: skip


def test_check_unique_names_the_option_for_library_callers():
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.core.options import check_unique
    from xirvio_ros.ros.play import PlayOptions

    check_unique(['00', '01'], '--seqs')
    with pytest.raises(XirvioError, match='--seqs: 01 is given twice'):
        check_unique(['00', '01', '01'], '--seqs')
    with pytest.raises(XirvioError, match='--topics: /a is given twice'):
        PlayOptions(topics=('/a', '/a')).check()


@pytest.mark.parametrize(
    'argv',
    [
        ['kitti2bag', '{src}', '-o', '{out}', '--start', ''],
        ['kitti2bag', '{src}', '-o', '{out}', '--frames', ''],
        ['synth', '--out', '{out}', '--frames', '4', '--size', '32x64', '--start', ''],
    ],
    ids=['kitti2bag --start', 'kitti2bag --frames', 'synth --start'],
)  # fmt: skip
def test_an_empty_value_is_refused_not_the_default(xirvio, synth_odometry, tmp_path, argv):
    # Was: kitti2bag --start '' wrote a bag with the default start stamp, --frames '' all frames.
    out = tmp_path / 'out'
    argv = [str(a).format(src=synth_odometry, out=out) for a in argv]
    option = next(a for a, b in zip(argv, argv[1:], strict=False) if b == '')
    line = xirvio.fails(*argv, '--quiet', match=f'argument {option}: must not be empty')
    assert 'default' in line
    assert not out.exists()


@pytest.mark.parametrize('size', ['128x256', '64x256', '128x128'])
def test_kitti2bag_resize_never_upscales(xirvio, synth_odometry, tmp_path, size):
    # The fixture's images are 64x128: a larger side (either one) would be upscaled.
    out = tmp_path / 'bag'
    line = xirvio.fails('kitti2bag', synth_odometry, '-o', out, '--resize', size, '--quiet',
                        match=f'--resize {size} would upscale')  # fmt: skip
    assert '(64x128)' in line and 'only downscales' in line
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_kitti2bag_resize_downscales(xirvio, synth_odometry, tmp_path):
    from xirvio_ros.bag.reader import bag_topics

    rc, _, err = xirvio('kitti2bag', synth_odometry, '-o', tmp_path / 'bag', '--resize',
                        '32x64', '--quiet')  # fmt: skip
    assert rc == 0, err
    assert bag_topics(tmp_path / 'bag')


def test_play_wait_timeout_range_is_the_same_in_help_and_check(xirvio, capsys):
    # The issue saw --wait-timeout 5000 pass the parser (its help said <= 86400) and then be
    # refused as (0, 3600]: the parser, --help and PlayOptions now share options.WAIT_TIMEOUT_S.
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.core.options import WAIT_TIMEOUT_S
    from xirvio_ros.ros.play import PlayOptions

    line = xirvio.fails('play', 'bag', '--wait-timeout', '5000', match='--wait-timeout')
    assert WAIT_TIMEOUT_S.describe() in line
    with pytest.raises(SystemExit):
        build_parser().parse_args(['play', '--help'])
    assert f'(30); {WAIT_TIMEOUT_S.describe()}' in ' '.join(capsys.readouterr().out.split())
    PlayOptions(wait_timeout_s=WAIT_TIMEOUT_S.hi).check()
    with pytest.raises(XirvioError, match='--wait-timeout'):
        PlayOptions(wait_timeout_s=5000.0).check()


def _default_signals() -> None:
    """Give the child the default SIGINT and SIGHUP (a test runner may ignore them)."""
    for sig in (signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


@pytest.mark.parametrize(
    'signum', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=['SIGINT', 'SIGTERM', 'SIGHUP']
)
def test_play_stopped_by_a_signal_exits_as_documented(live_bag, signum):
    # docs/reliability.md: a stop signal is how `xirvio play --loop` ends (as `ros2 bag play`):
    # it prints what it published and exits 0, within 2 s, without a traceback.
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    from xirvio_ros.ros.recorder import Recorder

    imu = '/kitti/oxts/imu'
    cmd = [str(Path(sys.executable).parent / 'xirvio'), 'play', str(live_bag), '--quiet',
           '--loop', '--topics', imu, '--wait-for-subscribers', '1']  # fmt: skip
    with Recorder({imu: 'sensor_msgs/msg/Imu'}) as rec:
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env=dict(os.environ, PYTHONUNBUFFERED='1'),
            preexec_fn=_default_signals,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 60.0
            while rec.count(imu) < 5 and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.05)
            assert rec.count(imu) >= 5, 'xirvio play published nothing'
            began = time.monotonic()
            proc.send_signal(signum)
            out, _ = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 0, out
    assert time.monotonic() - began < 2.0, out
    assert 'Traceback' not in out and 'stopped after' in out, out
