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

"""The training loop: exact resume, a fine-tune, the CSV log, a run folder in use, gloo."""

import csv
import os
from pathlib import Path
import subprocess
import sys
import zipfile

import numpy as np
import pytest
import torch
from xirvio_ros.app.cli import main
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.learning.checkpoint import model_from_checkpoint
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.logs import LOG_FIELDS
from xirvio_ros.learning.train.loop import train


def _cfg(data: Path, out: Path, cache: Path, **kw) -> TrainConfig:
    base = {
        'batch': 4,
        'iterations': 3,
        'progress': False,
        'cache_dir': cache,
        'checkpoint_every': 1,
    }
    return TrainConfig(data=[data], out=out, **{**base, **kw})


def test_resume_is_exact(synth_odometry, tmp_path):
    straight = tmp_path / 'straight'
    train(_cfg(synth_odometry, straight, tmp_path / 'c', max_steps=4))
    split = tmp_path / 'split'
    train(_cfg(synth_odometry, split, tmp_path / 'c', max_steps=2))
    train(_cfg(synth_odometry, split, tmp_path / 'c', max_steps=4), resume=True)
    a, _ = model_from_checkpoint(straight / 'ckpt.pt')
    b, ckpt = model_from_checkpoint(split / 'ckpt.pt')
    assert ckpt['state']['step'] == 4
    for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0, msg=name)
    rows = list(csv.DictReader((split / 'log.csv').open()))
    assert [int(r['step']) for r in rows] == [0, 1, 2, 3]
    assert set(rows[0]) == set(LOG_FIELDS)
    straight_rows = list(csv.DictReader((straight / 'log.csv').open()))
    assert [r['loss_g'] for r in rows] == [r['loss_g'] for r in straight_rows]


def test_init_fine_tunes_a_trained_network(synth_odometry, tmp_path):
    first = tmp_path / 'first'
    train(_cfg(synth_odometry, first, tmp_path / 'c', max_steps=3, imu_10hz_fraction=0.0))
    base, base_ckpt = model_from_checkpoint(first / 'ckpt.pt')
    # A fine-tune at a vanishing rate starts from the checkpoint's networks and stays there; a
    # new run at the same rate does not (its weights are new), nor does a fine-tune that learns.
    for name, lr in (('tune', 1e-12), ('tune_fast', 1e-2)):
        cfg = _cfg(synth_odometry, tmp_path / name, tmp_path / 'c', max_steps=2, lr=lr,
                   imu_10hz_fraction=0.0, init=first / 'ckpt.pt')  # fmt: skip
        train(cfg)
    train(_cfg(synth_odometry, tmp_path / 'new', tmp_path / 'c', max_steps=2, lr=1e-12, seed=5))
    tuned, ckpt = model_from_checkpoint(tmp_path / 'tune' / 'ckpt.pt')
    assert ckpt['state']['step'] == 2  # the step count started afresh
    assert ckpt['config'] == base_ckpt['config']  # the model configuration is the checkpoint's
    weights = [n for n, _ in base.named_parameters()]
    fast = model_from_checkpoint(tmp_path / 'tune_fast' / 'ckpt.pt')[0].state_dict()
    new = model_from_checkpoint(tmp_path / 'new' / 'ckpt.pt')[0].state_dict()
    for name in weights:
        torch.testing.assert_close(tuned.state_dict()[name], base.state_dict()[name], msg=name)
    assert any(not torch.allclose(fast[n], base.state_dict()[n]) for n in weights)
    assert any(not torch.allclose(new[n], base.state_dict()[n]) for n in weights)


def test_init_may_change_the_rotation_iterations(synth_odometry, tmp_path):
    # The one model setting a fine-tune may change: the networks' shapes do not depend on it.
    first = tmp_path / 'first'
    train(_cfg(synth_odometry, first, tmp_path / 'c', max_steps=1, imu_10hz_fraction=0.0))
    cfg = _cfg(synth_odometry, tmp_path / 'tune', tmp_path / 'c', max_steps=1, lr=1e-12,
               imu_10hz_fraction=0.0, rotation_iterations=1, init=first / 'ckpt.pt')  # fmt: skip
    train(cfg)
    base, base_ckpt = model_from_checkpoint(first / 'ckpt.pt')
    tuned, ckpt = model_from_checkpoint(tmp_path / 'tune' / 'ckpt.pt')
    assert (base_ckpt['config']['rotation_iterations'], ckpt['config']['rotation_iterations']) == (
        0,
        1,
    )
    assert tuned.transformer.rotation_iterations == 1
    assert {k: v for k, v in ckpt['config'].items() if k != 'rotation_iterations'} == {
        k: v for k, v in base_ckpt['config'].items() if k != 'rotation_iterations'
    }


def test_init_refuses_another_flow(synth_odometry, tmp_path):
    first = tmp_path / 'first'
    train(_cfg(synth_odometry, first, tmp_path / 'c', max_steps=1))
    cfg = _cfg(synth_odometry, tmp_path / 'tune', tmp_path / 'c', max_steps=1,
               flow_hw=(32, 64), init=first / 'ckpt.pt')  # fmt: skip
    with pytest.raises(
        XirvioError,
        match=r'flow_input_hw \(64, 128\), this run \(32, 64\); give the same --flow-size',
    ):
        train(cfg)
    assert not (tmp_path / 'tune').exists()  # nothing written


def test_finetune_starts_from_an_exported_model_file_and_takes_its_settings(
    synth_odometry, tmp_path
):
    # A model file is all a user has (the shipped one): the fine-tune reads its networks and
    # configuration through the model file's checks, and its flow grid (32x64 here, not the
    # recipe's 64x128) without being told.
    first = tmp_path / 'first'
    train(_cfg(synth_odometry, first, tmp_path / 'c', max_steps=2, flow_hw=(32, 64),
               imu_10hz_fraction=0.0))  # fmt: skip
    model_file = tmp_path / 'model.ts'
    assert main(['export', str(first / 'ckpt.pt'), '-o', str(model_file)]) == 0
    base, base_ckpt = model_from_checkpoint(first / 'ckpt.pt')
    tune = tmp_path / 'tune'
    args = ['train', '--recipe', 'finetune', '--init', str(model_file), '--data',
            str(synth_odometry), '--out', str(tune), '--max-steps', '2', '--batch', '4',
            '--iterations', '3', '--lr', '1e-12', '--critic-stage', '0', '--cache',
            str(tmp_path / 'c'), '--quiet', '--imu-10hz-fraction', '0']  # fmt: skip
    assert main(args) == 0
    tuned, ckpt = model_from_checkpoint(tune / 'ckpt.pt')
    assert ckpt['config'] == base_ckpt['config'] and ckpt['train']['recipe'] == 'finetune'
    assert ckpt['train']['flow_hw'] in ([32, 64], (32, 64))
    for name, value in base.named_parameters():  # (BatchNorm's running statistics move)
        torch.testing.assert_close(tuned.state_dict()[name], value, msg=name)


def test_a_finetune_run_resumes_with_its_own_model_settings(synth_odometry, tmp_path):
    first = tmp_path / 'first'
    train(_cfg(synth_odometry, first, tmp_path / 'c', max_steps=1, flow_hw=(32, 64),
               imu_10hz_fraction=0.0))  # fmt: skip
    tune = tmp_path / 'tune'
    args = ['train', '--recipe', 'finetune', '--data', str(synth_odometry), '--out', str(tune),
            '--max-steps', '1', '--batch', '4', '--iterations', '3', '--critic-stage', '0',
            '--cache', str(tmp_path / 'c'), '--quiet', '--imu-10hz-fraction', '0']  # fmt: skip
    assert main([*args, '--init', str(first / 'ckpt.pt')]) == 0
    resumed = [a if a != '1' else '2' for a in args]  # --max-steps 2, no --init
    assert main([*resumed, '--resume']) == 0  # the flows at the run's 32x64, not the recipe's
    _, ckpt = model_from_checkpoint(tune / 'ckpt.pt')
    assert ckpt['state']['step'] == 2 and ckpt['train']['flow_hw'] in ([32, 64], (32, 64))


def test_finetune_needs_a_model_and_refuses_a_file_that_is_not_one(
    synth_odometry, tmp_path, capsys
):
    args = ['train', '--recipe', 'finetune', '--data', str(synth_odometry), '--out',
            str(tmp_path / 'tune'), '--max-steps', '1', '--quiet']  # fmt: skip
    assert main(args) == 1
    assert 'give --init MODEL.ts' in capsys.readouterr().err
    fake = tmp_path / 'fake.ts'
    with zipfile.ZipFile(fake, 'w') as z:  # a zip, as a .ts is, holding no model
        z.writestr('fake/data.txt', 'nothing')
    assert main([*args, '--init', str(fake)]) == 1
    err = capsys.readouterr().err
    assert str(fake) in err and 'Traceback' not in err
    assert not (tmp_path / 'tune').exists()


def test_training_lowers_pose_loss(synth_odometry, tmp_path):
    out = tmp_path / 'run'
    train(_cfg(synth_odometry, out, tmp_path / 'c', max_steps=40, lr=3e-3, batch=8))
    rows = list(csv.DictReader((out / 'log.csv').open()))
    first = np.mean([float(r['loss_pose']) for r in rows[:5]])
    last = np.mean([float(r['loss_pose']) for r in rows[-5:]])
    assert last < 0.5 * first


def test_existing_run_needs_resume(synth_odometry, tmp_path, capsys):
    args = ['train', '--data', str(synth_odometry), '--out', str(tmp_path / 'r'), '--quiet']
    args += [
        '--max-steps',
        '1',
        '--batch',
        '2',
        '--iterations',
        '2',
        '--cache',
        str(tmp_path / 'c'),
    ]
    assert main(args) == 0
    assert main(args) == 1
    assert '--resume' in capsys.readouterr().err


def _gloo_run(data: Path, out: Path, cache: Path, nproc: int) -> tuple[list[float], list[float]]:
    cmd = [sys.executable, '-m', 'torch.distributed.run', '--nproc_per_node', str(nproc)]
    cmd += ['--master_port', str(29500 + os.getpid() % 1000 + nproc), '-m', 'xirvio_ros.app.cli']
    cmd += ['train', '--data', str(data), '--out', str(out), '--quiet', '--max-steps', '5']
    cmd += ['--batch', '4', '--iterations', '3', '--dropout', '0', '--cache', str(cache)]
    cmd += ['--norm', 'group']  # BatchNorm would normalise each rank's slice on its own
    cmd += ['--critic-stage', '3']
    env = {**os.environ, 'OMP_NUM_THREADS': '1'}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    joint = [float(r['loss_g']) for r in csv.DictReader((out / 'log.csv').open())]
    stage = [float(r['loss_c']) for r in csv.DictReader((out / 'critic_stage.csv').open())]
    return joint, stage


@pytest.mark.slow
def test_two_gloo_processes_match_one(synth_odometry, tmp_path):
    cache = tmp_path / 'c'
    one, one_stage = _gloo_run(synth_odometry, tmp_path / 'one', cache, 1)
    two, two_stage = _gloo_run(synth_odometry, tmp_path / 'two', cache, 2)
    assert len(one) == len(two) == 5
    np.testing.assert_allclose(two, one, rtol=1e-4)
    assert len(one_stage) == len(two_stage) == 3  # the critic stage splits its batches alike
    np.testing.assert_allclose(two_stage, one_stage, rtol=1e-4)
