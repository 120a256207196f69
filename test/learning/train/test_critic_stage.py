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


"""The critic stage: the critic alone, speed-balanced batches, its schedule, exact resumes."""

import csv
from pathlib import Path

import numpy as np
import pytest
import torch
from xirvio_ros.learning.checkpoint import read_checkpoint, write_checkpoint
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.critic_stage import (
    SpeedBalancedBatches,
    stage_changes,
    stage_lr,
    stage_reserve_s,
    STAGE_SPEED_EDGES_M,
)
from xirvio_ros.learning.train.logs import STAGE_FIELDS
from xirvio_ros.learning.train.loop import train
from xirvio_ros.learning.windows import WindowSet


def _stage_cfg(data: Path, out: Path, cache: Path, **kw) -> TrainConfig:
    base = {
        'batch': 4, 'iterations': 3, 'progress': False, 'cache_dir': cache, 'max_steps': 2,
        'checkpoint_every': 1, 'pose_norm': True,
    }  # fmt: skip
    return TrainConfig(data=[data], out=out, **{**base, **kw})


def _split_state(path: Path) -> tuple[dict, dict]:
    state = read_checkpoint(path)['model']
    critic = {k: v for k, v in state.items() if k.startswith('critic.')}
    return {k: v for k, v in state.items() if k not in critic}, critic


def test_the_critic_stage_trains_the_critic_alone(synth_odometry, tmp_path):
    cache = tmp_path / 'c'
    train(_stage_cfg(synth_odometry, tmp_path / 'joint', cache))
    summary = train(_stage_cfg(synth_odometry, tmp_path / 'staged', cache, critic_stage=3))
    assert summary.steps == 2 and summary.stage_steps == 3
    assert 'and 3 critic-stage steps' in summary.lines()[0]
    gen_a, critic_a = _split_state(tmp_path / 'joint' / 'ckpt.pt')
    gen_b, critic_b = _split_state(tmp_path / 'staged' / 'ckpt.pt')
    for name, value in gen_a.items():  # weights and BatchNorm statistics: untouched
        torch.testing.assert_close(gen_b[name], value, rtol=0, atol=0, msg=name)
    assert any(not torch.equal(critic_a[k], critic_b[k]) for k in critic_a)
    staged = read_checkpoint(tmp_path / 'staged' / 'ckpt.pt')
    assert staged['state']['stage_step'] == 3
    # The rate falls linearly from critic_stage_lr: 1, 2/3, 1/3 of it at the three steps.
    assert staged['opt_c']['param_groups'][0]['lr'] == pytest.approx(1e-3 / 3)
    rows = list(csv.DictReader((tmp_path / 'staged' / 'critic_stage.csv').open()))
    assert [int(r['stage_step']) for r in rows] == [1, 2, 3]
    assert list(rows[0]) == list(STAGE_FIELDS)
    assert all(np.isfinite(float(r[f])) for r in rows for f in STAGE_FIELDS)
    assert not (tmp_path / 'joint' / 'critic_stage.csv').exists()


def test_the_stage_rate_falls_linearly_to_zero():
    assert [stage_lr(k, 4, 1e-3) for k in range(5)] == pytest.approx(
        [1e-3, 7.5e-4, 5e-4, 2.5e-4, 0.0]
    )
    assert stage_lr(9, 4, 1e-3) == 0.0


def test_a_resumed_critic_stage_continues_exactly(synth_odometry, tmp_path, capsys):
    cache = tmp_path / 'c'
    train(_stage_cfg(synth_odometry, tmp_path / 'straight', cache, critic_stage=3))
    split = tmp_path / 'split'
    train(_stage_cfg(synth_odometry, split, cache, critic_stage=1))
    # Resumed with more joint steps allowed: a started stage means the generator is final.
    train(_stage_cfg(synth_odometry, split, cache, critic_stage=3, max_steps=5), resume=True)
    out = capsys.readouterr().out
    assert 'critic stage begun with --critic-stage 1; resuming it with 3' in out
    a = read_checkpoint(tmp_path / 'straight' / 'ckpt.pt')
    b = read_checkpoint(split / 'ckpt.pt')
    assert b['state']['step'] == 2 and b['state']['stage_step'] == 3
    for name, value in a['model'].items():
        torch.testing.assert_close(b['model'][name], value, rtol=0, atol=0, msg=name)
    rows = list(csv.DictReader((split / 'critic_stage.csv').open()))
    straight = list(csv.DictReader((tmp_path / 'straight' / 'critic_stage.csv').open()))
    assert [r['loss_c'] for r in rows] == [r['loss_c'] for r in straight]


def test_a_changed_stage_is_warned_about_only_once_begun():
    before = {'critic_stage': 1, 'critic_stage_lr': 1e-3}
    after = {'critic_stage': 3, 'critic_stage_lr': 1e-3}
    assert stage_changes(before, after, 0) == []
    (note,) = stage_changes(before, after, 1)
    assert note.startswith('1 steps into a critic stage begun with --critic-stage 1')
    assert stage_changes(before, before, 1) == []


def test_the_time_limit_keeps_room_for_the_stages_steps():
    assert stage_reserve_s(40, 0.5) == pytest.approx(20.0)
    assert stage_reserve_s(10, 0.5) == pytest.approx(5.0)
    assert stage_reserve_s(0, 0.5) == 0.0  # the stage is done
    assert stage_reserve_s(40, None) == 0.0  # no joint step timed yet


def test_a_time_limit_leaves_both_stages_their_steps(synth_odometry, tmp_path):
    cfg = _stage_cfg(
        synth_odometry, tmp_path / 'run', tmp_path / 'c', critic_stage=2, max_steps=3,
        minutes=10.0,
    )  # fmt: skip
    summary = train(cfg)
    assert summary.steps == 3 and summary.stage_steps == 2


def test_the_critic_stage_balances_its_batches_over_speed(steps_of):
    # 400 steps at 1 m a step and 20 at rest (KITTI's training split, roughly): uniform batches
    # would hold about 4 % windows at rest, the stage's a quarter (one of 4 non-empty bins).
    targets = np.zeros((420, 6))
    targets[:400, 2] = 1.2
    speeds = WindowSet([steps_of(np.zeros((420, 3)), targets)]).window_speeds_m()
    batches = SpeedBalancedBatches(speeds, seed=0, batch=64)
    draws = np.concatenate([batches.indices(k) for k in range(20)])
    bins = np.digitize(speeds, STAGE_SPEED_EDGES_M)  # at rest, the 2 windows into the stop, moving
    assert np.unique(bins).tolist() == [0, 2, 3, 4]
    shares = np.bincount(bins[draws], minlength=5)[[0, 2, 3, 4]] / draws.size
    np.testing.assert_allclose(shares, 0.25, atol=0.06)
    assert np.array_equal(batches.indices(3), batches.indices(3))
    assert not np.array_equal(batches.indices(3), batches.indices(4))


def test_a_stage_cut_before_its_first_checkpoint_resumes_as_a_stage(synth_odometry, tmp_path):
    run = tmp_path / 'run'
    train(_stage_cfg(synth_odometry, run, tmp_path / 'c', critic_stage=3))
    done = read_checkpoint(run / 'ckpt.pt')
    assert done['state']['joint_done'] is True
    # The checkpoint as written when the stage began (killed before its first save).
    cut = {**done, 'state': {**done['state'], 'stage_step': 0}}
    write_checkpoint(cut, run / 'ckpt.pt')
    train(_stage_cfg(synth_odometry, run, tmp_path / 'c', critic_stage=3, max_steps=5), True)
    again = read_checkpoint(run / 'ckpt.pt')
    assert again['state']['step'] == 2 and again['state']['stage_step'] == 3  # no joint step
    gen_a, _ = _split_state(run / 'ckpt.pt')
    for name, value in done['model'].items():
        if not name.startswith('critic.'):
            torch.testing.assert_close(gen_a[name], value, rtol=0, atol=0, msg=name)
    rows = list(csv.DictReader((run / 'critic_stage.csv').open()))
    assert [int(r['stage_step']) for r in rows] == [1, 2, 3]  # the rows past the cut replaced


def test_a_stage_longer_than_the_time_limit_takes_a_quarter_of_it(synth_odometry, tmp_path):
    # A stage of 100,000 steps cannot fit 30 s: the joint stage keeps three quarters of the
    # time (it trained 2 steps of a 15-minute fine-tune when the reserve had no cap), and the
    # stage stops at the limit.
    cfg = _stage_cfg(
        synth_odometry, tmp_path / 'run', tmp_path / 'c', critic_stage=100_000, minutes=0.5,
        epochs=1_000_000, max_steps=None,
    )  # fmt: skip
    summary = train(cfg)
    # (The stage may get no step at all when the joint stage's last step and checkpoint run
    # past its start on a loaded machine: 14 joint steps and 0 stage steps in a fresh clone.)
    assert summary.steps >= 3 and summary.stage_steps < 100_000
    assert summary.seconds < 0.5 * 60 + 30  # the limit, and one step and a calibration over
