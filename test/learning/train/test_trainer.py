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


"""The Trainer: its model configuration, the plateau schedule, the critic stage's timing."""

import csv
from dataclasses import replace
from pathlib import Path
import time

import numpy as np
import pytest
import torch
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.loop import train
from xirvio_ros.learning.train.trainer import model_config, Trainer
from xirvio_ros.learning.windows import load_sequence, WindowSet


def _lr_column(out: Path) -> list[float]:
    return [float(r['lr']) for r in csv.DictReader((out / 'log.csv').open())]


def test_a_plateau_of_the_validation_loss_halves_the_rate(synth_odometry, tmp_path):
    # A rate too small to change anything: the validation loss is flat, so after `patience`
    # rounds without improvement the plateau scheduler halves the rate.
    cfg = TrainConfig(
        data=[synth_odometry], out=tmp_path / 'run', batch=4, iterations=2, lr=4e-8,
        dropout=0.0, norm='group', patience=1, val_every=1, max_steps=5, epochs=100,
        progress=False, cache_dir=tmp_path / 'c', val_fraction=0.3,
    )  # fmt: skip
    train(cfg)
    lrs = _lr_column(tmp_path / 'run')
    assert lrs[:3] == [4e-8] * 3
    assert lrs[3] == pytest.approx(2e-8) and lrs[4] == pytest.approx(2e-8)
    rows = list(csv.DictReader((tmp_path / 'run' / 'log.csv').open()))
    assert all(np.isfinite(float(r['val_pose'])) for r in rows)


def _windows(root: Path, cache: Path) -> WindowSet:
    return WindowSet([load_sequence(root, '00', FlowSettings(out_hw=(64, 128)), cache_dir=cache)])


def test_pose_normalisation_gives_the_critic_the_target_spread(synth_odometry, tmp_path):
    data = _windows(synth_odometry, tmp_path)
    plain = model_config(TrainConfig(data=[synth_odometry], out=tmp_path / 'r'), data)
    normed = model_config(
        TrainConfig(data=[synth_odometry], out=tmp_path / 'r', pose_norm=True), data
    )
    assert plain.critic_pose_std == ()
    assert normed.critic_pose_std == pytest.approx(tuple(data.target_std()))


def test_the_model_takes_the_runs_model_options(synth_odometry, tmp_path):
    data = _windows(synth_odometry, tmp_path)
    cfg = TrainConfig(
        data=[synth_odometry], out=tmp_path / 'r', imu_prior=False, rotation_scale=1.0,
        critic_dropout=0.1, dropout=0.2, iterations=5, norm='group',
    )  # fmt: skip
    model = model_config(cfg, data)
    assert (model.imu_prior, model.rotation_scale, model.critic_dropout) == (False, 1.0, 0.1)
    assert (model.dropout, model.iterations, model.norm) == (0.2, 5, 'group')
    default = model_config(TrainConfig(data=[synth_odometry], out=tmp_path / 'r'), data)
    assert (default.imu_prior, default.rotation_scale, default.critic_dropout) == (True, 10.0, 0)


def test_the_critic_stage_time_is_measured_on_the_joint_steps(synth_odometry, tmp_path):
    data = _windows(synth_odometry, tmp_path)
    timed = TrainConfig(
        data=[synth_odometry], out=tmp_path / 'r', batch=4, iterations=3, minutes=1.0,
        critic_stage=40,
    )  # fmt: skip
    trainer = Trainer(timed, data, model_config(timed, data))
    assert trainer.stage_step_s is None  # no joint step timed yet
    began = time.perf_counter()
    for k in range(3):
        trainer.train_step()
        trainer.end_step(0.0)
        if k == 0:  # the first step warms up: no estimate from it alone
            assert trainer.stage_step_s is None
    joint_s = (time.perf_counter() - began) / 3
    # A stage step repeats a batch, a forward pass and one of the two critic updates.
    assert 0.0 < trainer.stage_step_s < joint_s
    for untimed in ({'minutes': None}, {'critic_stage': 0}):  # nothing to keep time for
        cfg = replace(timed, **untimed)
        other = Trainer(cfg, data, model_config(cfg, data))
        other.train_step()
        assert other.stage_step_s is None


def test_named_sequences_that_are_not_there_are_named(synth_odometry, tmp_path):
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.learning.train.trainer import load_data

    cfg = TrainConfig(data=[synth_odometry], out=tmp_path / 'r', sequences=['07'], progress=False)
    with pytest.raises(XirvioError, match=r'none of the sequences 07 .* found under .*--seqs'):
        load_data(cfg)


def _flow_weights(trainer: Trainer) -> torch.Tensor:
    """Return the policy's flow weight ``[N, S]`` of every window, in eval mode."""
    trainer.model.eval()
    with torch.no_grad():
        flows, imu, _ = trainer.data.batch(np.arange(len(trainer.data)))
        b, s = flows.shape[:2]
        visual = trainer.model.encode_flow(flows.flatten(0, 1)).view(b, s, -1)
        return trainer.model.condition(visual, imu)[1][:, 0, :]


def test_the_policy_loss_lowers_the_flow_weight_of_blind_steps(tmp_path):
    from xirvio_ros.synth.degrade import Degradation
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    degs = (Degradation('blackout', 4, 5), Degradation('frozen', 9, 10))
    synthesize(
        SynthConfig(frames=14, height=32, width=64, seed=6, gray=True, degradations=degs),
        tmp_path / 'odo', progress=False,
    )  # fmt: skip
    seq = load_sequence(tmp_path / 'odo', '00', FlowSettings(out_hw=(16, 32)), cache_dir=tmp_path)
    data = WindowSet([seq])
    ratios = {}
    for weight in (0.0, 1.0):
        cfg = TrainConfig(
            data=[tmp_path / 'odo'], out=tmp_path / 'r', batch=8, iterations=2, lr=3e-3,
            policy_loss=weight, val_fraction=0.0,
        )  # fmt: skip
        trainer = Trainer(cfg, data, model_config(cfg, data))
        first = trainer.train_step()
        trainer.end_step(first['loss_pose'])
        assert (first['loss_policy'] > 0) == (weight > 0)  # off: not computed
        for _ in range(14):
            terms = trainer.train_step()
            trainer.end_step(terms['loss_pose'])
        _, blind = data.step_flags(np.arange(len(data)))
        flow = _flow_weights(trainer)
        ratios[weight] = float(flow[blind].mean() / flow[~blind].mean())
    assert ratios[1.0] < 0.6 and ratios[1.0] < ratios[0.0] - 0.2, ratios
