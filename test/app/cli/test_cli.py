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

import subprocess
import sys

import pytest
from xirvio_ros.app.cli import main
from xirvio_ros.app.cli.args import parse_size
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.raw import read_raw_drive


def test_synth_raw_layout_and_summary(tmp_path, capsys):
    rc = main(
        [
            'synth',
            '--frames',
            '4',
            '--size',
            '32x64',
            '--layout',
            'raw',
            '--gray',
            '--out',
            str(tmp_path / 'r'),
            '--quiet',
            '--start',
            '2012-01-02 03:04:05.5',
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert 'wrote raw layout' in out and 'frames      4 at 32x64' in out
    drive = read_raw_drive(tmp_path / 'r/2011_09_26/2011_09_26_drive_0001_sync')
    assert set(drive.cameras) == {0, 2}
    assert drive.cameras[2].t_ns[0] % 10**9 == 500_000_000


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (['--size', 'big'], 'expected HEIGHTxWIDTH'),
        (['--frames', '1'], '--frames: must be 2..100000'),
        (['--degrade', 'fog:1-2'], 'expected KIND:START-END'),
        (['--trajectory', 'missing.txt'], 'pose file not found'),
        (['--start', 'noon'], 'expected a stamp like'),
    ],
)
def test_bad_input_exits_1_with_one_line(tmp_path, capsys, args, message):
    rc = main(['synth', '--out', str(tmp_path / 'o'), '--quiet', *args])
    err = capsys.readouterr().err
    assert rc == 1 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'o').exists()


def test_bench_synth_prints_a_rate(capsys):
    assert main(['bench', 'synth', '--frames', '3', '--size', '32x64']) == 0
    assert 'frames/s' in capsys.readouterr().out


def test_bench_convert_prints_the_synthetic_source_then_the_rates(capsys):
    args = ['bench', 'convert', '--frames', '3', '--size', '32x64', '--repeats', '1']
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[:3] == [
        'source: a synthetic raw drive (3 colour frames at 32x64)',
        'bench convert: 3 frames at 32x64',
        lines[2],
    ]
    assert lines[2].startswith('  decode only (the floor): ') and len(lines) == 6


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (['eval', '--seqs', '00', '--repeats', '101'], '--repeats: must be 1..100, got 101'),
        (['bench', 'learn', '--repeats', '101'], '--repeats: must be 1..100, got 101'),
        (['train', '--data', 'd', '--out', 'o', '--lr', '2'], '--lr: must be > 0 and <= 1, got 2'),
        (['bench', 'learn', '--lr', '2'], '--lr: must be > 0 and <= 1, got 2'),
    ],
)
def test_repeats_and_learning_rate_have_one_range_everywhere(capsys, args, message):
    assert main(args) == 1
    assert message in capsys.readouterr().err


def test_parse_size():
    assert parse_size('256x512') == (256, 512)
    with pytest.raises(XirvioError):
        parse_size('256')


def test_module_help_runs():
    out = subprocess.run(
        [sys.executable, '-m', 'xirvio_ros.app.cli', 'synth', '--help'],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert '--trajectory' in out and '--degrade' in out


@pytest.mark.parametrize(
    'command',
    [
        'synth',
        'kitti2bag',
        'model-info',
        'train',
        'export',
        'eval',
        'replay',
        'play',
        'demo',
        'bench',
    ],
)
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main([command, '--help'])
    assert stop.value.code == 0
    assert 'usage: xirvio ' + command in capsys.readouterr().out
