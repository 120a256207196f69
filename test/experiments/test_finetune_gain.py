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

"""experiments/finetune_gain.py: its options, the training clock, the row and the figure."""

import importlib.util
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[2]
_SPEC = importlib.util.spec_from_file_location(
    'finetune_gain', ROOT / 'experiments' / 'finetune_gain.py'
)
gain = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(gain)


def _row(label, minutes, **values):
    base = dict.fromkeys(gain.SCORES, float('nan'))
    return {'label': label, 'step': int(minutes * 100), 'minutes': minutes, **base, **values}


def test_the_real_recipe_by_default_and_bags_in_pairs(capsys):
    args = gain.parse_args(['--real', 'kitti/real', '--out', 'runs/x'])
    assert args.name == 'real_kitti00' and args.figure == ROOT / 'docs/finetune_real_kitti00.png'
    assert args.train_frames == (0, 140) and args.heldout_frames == (140, 200)
    walk = gain.parse_args(['--synthetic', '--out', 'o', '--train-arg=--batch=8'])
    assert (walk.name, walk.fps, walk.size, walk.camera) == (
        'handheld',
        20.0,
        [192, 256],
        'hfov:65',
    )
    assert walk.train_arg == ['--batch=8'] and walk.minutes == 15.0
    with pytest.raises(SystemExit):
        gain.parse_args(['--train-bag', 'a', '--out', 'o'])
    assert '--train-bag and --heldout-bag go together' in capsys.readouterr().err


def test_the_fine_tune_minutes_are_the_training_log_clock(tmp_path):
    (tmp_path / 'log.csv').write_text('step,loss_g,seconds\n1,0.5,0.7\n2,0.4,1.2\n10,0.3,6.5\n')
    assert gain.log_seconds(tmp_path / 'log.csv', 'step') == {1: 0.7, 2: 1.2, 10: 6.5}
    assert gain.log_seconds(tmp_path / 'critic_stage.csv', 'stage_step') == {}


def test_the_row_gives_each_error_before_and_after_and_their_ratio():
    before = _row('before', 0.0, path_err_pct=-80.0, yaw_err_deg=4.0, ate_m=2.0)
    after = _row('final', 15.0, path_err_pct=10.0, yaw_err_deg=-1.0, ate_m=0.5)
    data = {'frames': 140, 'minutes': 0.23, 'metres': 101.0}
    text = gain.gain_row('real KITTI 00', data, before, after)
    head, rule, row = text.splitlines()
    assert head.count('|') == rule.count('|') == row.count('|') == 10
    assert '| real KITTI 00 | 140 frames, 0.2 min, 101 m | 15.0 min, 1500 steps |' in row
    assert '80.0 -> 10.0 (0.12x)' in row and '4.0 -> 1.0 (0.25x)' in row  # absolute values
    assert '2.00 -> 0.50 (0.25x)' in row and '| - -> - |' in row  # no t_rel on a short drive
    assert gain.table_line(after).startswith('| final | 1500 | 15.0 | - | - |')


def test_the_figure_is_a_png(tmp_path):
    rows = [_row('before', 0.0, path_err_pct=50.0, yaw_err_deg=3.0, ate_m=1.0, t_rel=9.0)]
    rows += [_row('snap_01', 2.5, path_err_pct=20.0, yaw_err_deg=2.0, ate_m=0.6, t_rel=5.0)]
    rows += [_row('final', 15.0, path_err_pct=5.0, yaw_err_deg=1.0, ate_m=0.3, t_rel=3.0)]
    out = tmp_path / 'docs' / 'finetune_x.png'
    out.parent.mkdir()
    gain.figure(out, 'x', {'frames': 10, 'minutes': 0.1, 'metres': 5.0}, rows)
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
