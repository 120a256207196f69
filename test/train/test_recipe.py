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

"""Training recipe: paper split, held-out windows, plateau schedule, gyro prior, RAFT resize."""

import csv
from pathlib import Path
import time

import numpy as np
import pytest
import torch
from xirvio_ros.checkpoint import read_checkpoint, write_checkpoint
from xirvio_ros.model.config import preset
from xirvio_ros.model.encoders import RaftBackend, resize_flow
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.train.flowcache import _raft_flows, FlowSettings
from xirvio_ros.train.loop import (
    _Log,
    _stage_reserve_s,
    fit_prior,
    LOG_FIELDS,
    model_config,
    STAGE_FIELDS,
    STAGE_SPEED_EDGES_M,
    STAGE_STEP_COST,
    train,
    TrainConfig,
    Trainer,
    training_sequences,
)
from xirvio_ros.train.windows import load_sequence, SequenceSteps, split_validation, WindowSet


def test_paper_split_is_the_default_for_kitti_names():
    names = ['00', '01', '04', '05', '06', '07', '10', '11', 'city']
    keep, notes = training_sequences(names, [])
    assert keep == ['00', '01', '06', 'city']  # 04 never, 05/07/10 held out, 11 not in the split
    assert any('04 05 07 10 11' in n for n in notes)
    assert not any('warning' in n for n in notes)


def test_an_evaluation_sequence_in_training_is_warned_about():
    keep, notes = training_sequences(['00', '05', '07'], ['00', '05'])
    assert keep == ['00', '05']
    assert notes == [
        'warning: sequence 05 is evaluated in the paper split and is in the training set'
    ]


def test_training_refuses_a_root_with_only_held_out_sequences(synth_odometry, tmp_path):
    from xirvio_ros.errors import XirvioError

    root = tmp_path / 'only05'
    (root / 'sequences').mkdir(parents=True)
    (root / 'poses').mkdir()
    (root / 'imus').mkdir()
    (root / 'sequences' / '05').symlink_to(synth_odometry / 'sequences' / '00')
    (root / 'poses' / '05.txt').symlink_to(synth_odometry / 'poses' / '00.txt')
    (root / 'imus' / '05.mat').symlink_to(synth_odometry / 'imus' / '00.mat')
    cfg = TrainConfig(data=[root], out=tmp_path / 'run', progress=False, cache_dir=tmp_path)
    with pytest.raises(XirvioError, match='need --seqs'):
        train(cfg)


def test_validation_windows_share_no_step_with_training(synth_odometry, tmp_path):
    seq = load_sequence(synth_odometry, '00', FlowSettings(out_hw=(16, 32)), cache_dir=tmp_path)
    data = WindowSet([seq, seq])
    train_set, val = split_validation(data, 0.3)
    assert val is not None and len(train_set) + len(val) < len(data)
    cut = round(seq.steps * 0.7)
    assert train_set.index[:, 1].max() + data.steps <= cut <= val.index[:, 1].min()
    assert split_validation(data, 0.0) == (data, None)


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


def _steps(gyro: np.ndarray, targets: np.ndarray) -> SequenceSteps:
    n = gyro.shape[0]
    imu = np.zeros((n, 11, 6), dtype=np.float32)
    imu[..., 3:] = gyro[:, None, :]
    return SequenceSteps(
        name='x/00', sequence='00', t_ns=np.arange(n + 1) * 100_000_000,
        poses=np.tile(np.eye(4), (n + 1, 1, 1)), flows=np.zeros((n, 2, 4, 8), np.float16),
        imu=imu, targets=targets.astype(np.float32), degraded_visual=np.zeros(n, bool),
        degraded_imu=np.zeros(n, bool),
    )  # fmt: skip


def test_prior_fit_recovers_the_gyro_to_camera_rotation():
    rng = np.random.default_rng(0)
    gyro = rng.normal(0, [0.02, 0.02, 0.3], size=(400, 3))  # small roll/pitch, large yaw
    r_cam_imu = np.array([[0.0, -1, 0], [0, 0, -1], [1, 0, 0]])  # KITTI: x fwd, y left, z up
    targets = np.zeros((400, 6))
    targets[:, 2] = 1.0
    targets[:, 3:] = 0.1 * gyro @ r_cam_imu.T + rng.normal(0, 2e-4, size=(400, 3))
    model = Xirvio(preset('tiny'))
    fit_prior(model, WindowSet([_steps(gyro, targets)]))
    w = model.prior_weight.numpy()
    np.testing.assert_allclose(w[3:], 0.1 * r_cam_imu, atol=2e-3)  # no shrinking on any axis
    np.testing.assert_allclose(w[:3], 0.0)
    assert 'prior_weight' not in dict(model.named_parameters())  # fixed, not trained
    np.testing.assert_allclose(model.prior_bias.numpy()[:3], [0, 0, 1], atol=1e-6)


def test_raft_cache_and_runtime_give_the_encoder_equal_inputs(synth_odometry):
    images = sorted((synth_odometry / 'sequences' / '00' / 'image_0').glob('*.png'))[:3]
    cfg = preset('tiny').with_(flow_backend='raft_small', image_hw=(128, 256))
    torch.manual_seed(0)
    raft = RaftBackend(cfg, weights=None)
    settings = FlowSettings('raft_small', out_hw=cfg.flow_input_hw, image_hw=cfg.image_hw)
    cached = _raft_flows(images, settings, False, raft)  # what training reads
    import cv2

    def rgb(p: Path) -> torch.Tensor:
        img = cv2.cvtColor(cv2.imread(str(p), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return torch.from_numpy(img).permute(2, 0, 1)[None]

    model = Xirvio(cfg).eval()
    for i in range(2):
        with torch.no_grad():
            full = raft(rgb(images[i]), rgb(images[i + 1]))  # what the runtime gets
            runtime_input = resize_flow(full, *cfg.flow_input_hw)
            cache_input = torch.from_numpy(np.asarray(cached[i], np.float32))[None]
            torch.testing.assert_close(cache_input, runtime_input, atol=2e-3, rtol=2e-3)
            torch.testing.assert_close(
                model.encode_flow(cache_input), model.encode_flow(full), atol=1e-3, rtol=1e-3
            )


def test_pose_normalisation_gives_the_critic_the_target_spread(synth_odometry, tmp_path):
    seq = load_sequence(synth_odometry, '00', FlowSettings(out_hw=(16, 32)), cache_dir=tmp_path)
    data = WindowSet([seq])
    plain = model_config(TrainConfig(data=[synth_odometry], out=tmp_path / 'r'), data)
    normed = model_config(
        TrainConfig(data=[synth_odometry], out=tmp_path / 'r', pose_norm=True), data
    )
    assert plain.critic_pose_std == ()
    assert normed.critic_pose_std == pytest.approx(tuple(data.target_std()))


def test_a_resumed_log_keeps_the_columns_it_was_started_with(tmp_path):
    # A log.csv from a version without the newer loss terms: new rows follow its header.
    old = [f for f in LOG_FIELDS if f not in ('loss_bias', 'critic_rank')]
    (tmp_path / 'log.csv').write_text(','.join(old) + '\n' + ','.join('0' for _ in old) + '\n')
    log = _Log(tmp_path, enabled=True)
    log.write({f: float(i) for i, f in enumerate(LOG_FIELDS)})
    log.close()
    rows = list(csv.DictReader((tmp_path / 'log.csv').open()))
    assert list(rows[1]) == old and len(rows) == 2
    assert all(float(rows[1][f]) == LOG_FIELDS.index(f) for f in old)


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


def test_a_time_limit_keeps_room_for_the_critic_stage(synth_odometry, tmp_path):
    seq = load_sequence(synth_odometry, '00', FlowSettings(out_hw=(64, 128)), cache_dir=tmp_path)
    data = WindowSet([seq])
    cfg = TrainConfig(
        data=[synth_odometry], out=tmp_path / 'r', batch=4, minutes=1.0, critic_stage=40
    )
    trainer = Trainer(cfg, data, model_config(cfg, data))
    assert _stage_reserve_s(cfg, trainer, time.perf_counter()) == 0.0  # no step timed yet
    trainer.state.step = 10
    began = time.perf_counter() - 5.0  # 10 joint steps in 5 s: 0.5 s a step
    reserve = _stage_reserve_s(cfg, trainer, began)
    assert reserve == pytest.approx(40 * STAGE_STEP_COST * 0.5, rel=0.05)
    trainer.state.stage_step = 30
    assert _stage_reserve_s(cfg, trainer, began) == pytest.approx(reserve / 4, rel=0.05)
    untimed = TrainConfig(data=[synth_odometry], out=tmp_path / 'r', critic_stage=40)
    assert _stage_reserve_s(untimed, trainer, began) == 0.0


def test_the_critic_stage_balances_its_batches_over_speed(tmp_path):
    # 400 steps at 1 m a step and 20 at rest (KITTI's training split, roughly): uniform batches
    # would hold about 4 % windows at rest, the stage's a quarter (one of 4 non-empty bins).
    targets = np.zeros((420, 6))
    targets[:400, 2] = 1.2
    gyro = np.zeros((420, 3))
    data = WindowSet([_steps(gyro, targets)])
    speeds = data.window_speeds_m()
    assert speeds.shape == (len(data),) and speeds[0] == pytest.approx(1.2)
    assert speeds[-1] == 0.0
    cfg = TrainConfig(data=[tmp_path], out=tmp_path / 'r', batch=64, imu_prior=False)
    trainer = Trainer(cfg, data, preset('tiny').with_(flow_input_hw=(4, 8), imu_prior=False))
    draws = np.concatenate([trainer._stage_indices(k) for k in range(20)])
    bins = np.digitize(speeds, STAGE_SPEED_EDGES_M)  # at rest, the 2 windows into the stop, moving
    assert np.unique(bins).tolist() == [0, 2, 3, 4]
    shares = np.bincount(bins[draws], minlength=5)[[0, 2, 3, 4]] / draws.size
    np.testing.assert_allclose(shares, 0.25, atol=0.06)
    assert np.array_equal(trainer._stage_indices(3), trainer._stage_indices(3))
    assert not np.array_equal(trainer._stage_indices(3), trainer._stage_indices(4))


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


def test_a_time_limit_ends_the_joint_stage_early_for_the_critic_stage(
    synth_odometry, tmp_path, monkeypatch
):
    from xirvio_ros.train import loop

    monkeypatch.setattr(loop, 'STAGE_STEP_COST', 1e6)  # the stage would need all the time
    cfg = _stage_cfg(
        synth_odometry, tmp_path / 'run', tmp_path / 'c', critic_stage=2, max_steps=50,
        minutes=10.0,
    )  # fmt: skip
    summary = train(cfg)
    assert summary.steps == 1 and summary.stage_steps == 2
