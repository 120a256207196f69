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

"""Offline evaluation: step ownership, the IMU-only baseline, and ``xirvio eval --model``."""

import json
import os
import shutil

import numpy as np
import pytest
import torch
from xirvio_ros.app.cli import main
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.imu import integrated_gyro
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.learning.evaluate import (
    EvalModel,
    gyro_follow,
    gyro_in_camera,
    imu_only_baseline,
    load_eval_items,
    step_owner,
)
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.loop import train


def test_step_owner_is_the_runtime_order():
    window, index = step_owner(windows=5, steps=3)
    # Steps 0-2 from the first window, then each later window's newest step.
    assert window.tolist() == [0, 0, 0, 1, 2, 3, 4]
    assert index.tolist() == [0, 1, 2, 2, 2, 2, 2]
    assert (window + index).tolist() == list(range(7))


def test_imu_only_baseline_tracks_a_short_synthetic_drive(synth_odometry):
    metrics, traj = imu_only_baseline(synth_odometry, '00')
    gt = read_poses(synth_odometry / 'poses' / '00.txt').poses_w_cam
    drift = np.linalg.norm(traj[:, :3, 3] - gt[:, :3, 3], axis=1)
    # 1.1 s of simulated IMU (noise and bias included) from the true initial state.
    assert drift[0] < 1e-9 and drift.max() < 0.1
    assert np.isfinite(metrics.t_rmse)


def _count_loads(monkeypatch, module, name):
    """Record the first argument of every ``module.name`` call (a file being loaded)."""
    calls, real = [], getattr(module, name)

    def counted(*args, **kwargs):
        what = args[0]
        calls.append(str(what if isinstance(what, str | os.PathLike) else what.name))  # or a file
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


def test_eval_cli_writes_table_plots_and_results(synth_odometry, tmp_path, capsys, monkeypatch):
    run = tmp_path / 'run'
    train(
        TrainConfig(
            data=[synth_odometry], out=run, batch=4, iterations=3, max_steps=2, progress=False,
            cache_dir=tmp_path / 'c',
        )
    )  # fmt: skip
    out = tmp_path / 'eval'
    args = ['eval', '--model', str(run / 'ckpt.pt'), '--data', str(synth_odometry), '--seqs', '00']
    args += ['--repeats', '2', '--out', str(out), '--cache', str(tmp_path / 'c'), '--quiet']
    loads = _count_loads(monkeypatch, torch, 'load')
    assert main(args) == 0
    assert loads.count(str(run / 'ckpt.pt')) == 1  # the checkpoint is read once
    text = capsys.readouterr().out
    assert 'critic' in text and 'oracle' in text and 'IMU only' in text
    assert 'r_rel [deg/100m] by iteration choice and baselines' in text
    assert 'rotation against the integrated gyro' in text
    for name in ('trajectory_00.png', 'policy_00.png', 'iterations.png', 'per_iteration.png'):
        assert (out / name).stat().st_size > 1000
    assert read_poses(out / 'results' / '00.txt').poses_w_cam.shape == (12, 4, 4)
    report = json.loads((out / 'report.json').read_text())
    assert set(report['rows']['00']) == {'t_rel', 'r_rel', 't_rmse', 'r_rmse'}
    assert len(report['iteration_ms']) == len(report['iteration_counts'])
    assert sum(report['selected']['00']) == 9  # one selection per window
    assert 'imu_only' in report['baselines_r']['00']  # NaN here: no 100 m segment
    assert set(report['gyro']['00']) == {'x', 'y', 'z'}
    # The ground truth's own correlation with the gyro, printed under the model's.
    assert set(report['gyro_truth']['00']) == {'x', 'y', 'z'}
    assert '(the ground truth)' in text


def _tiny_model(flow_input_hw=(16, 32)):
    from dataclasses import replace

    from xirvio_ros.model.config import preset
    from xirvio_ros.model.xirvio import Xirvio

    cfg = replace(preset('tiny'), flow_input_hw=flow_input_hw)
    return EvalModel(Xirvio(cfg), cfg.to_dict(), 'ultrafast', None)


def test_eval_items_follow_the_model_and_label_by_root(synth_odometry, tmp_path):
    model = _tiny_model()
    items = load_eval_items(model, [synth_odometry], ['00'], tmp_path / 'c', False)
    assert [(label, root) for label, _, root in items] == [('00', synth_odometry)]
    seq = items[0][1]
    assert seq.sequence == '00' and seq.flows.shape[0] == 11  # 12 frames
    assert seq.flows.shape[-2:] == (16, 32)  # the model's flow_input_hw
    # With several roots, a label names the root's folder too.
    twice = load_eval_items(model, [synth_odometry, synth_odometry], ['00'], tmp_path / 'c', False)
    assert [label for label, _, _ in twice] == [f'{synth_odometry.name}/00'] * 2


def test_eval_items_name_what_is_missing(synth_odometry, tmp_path):
    model = _tiny_model()
    with pytest.raises(XirvioError, match='--seqs: sequence 05 is not complete under --data'):
        load_eval_items(model, [synth_odometry], ['05', '07'], tmp_path / 'c', False)
    with pytest.raises(XirvioError, match='has no sequences/05'):  # none is dropped silently
        load_eval_items(model, [synth_odometry], ['00', '05'], tmp_path / 'c', False)
    with pytest.raises(XirvioError, match='not an odometry-layout root'):
        load_eval_items(model, [tmp_path], ['00'], tmp_path / 'c', False)


def test_eval_needs_a_mode(capsys):
    assert main(['eval', '--seqs', '00']) == 1
    assert '--gt' in capsys.readouterr().err


def _report(out):
    report = json.loads((out / 'report.json').read_text())
    report.pop('iteration_ms')  # a timing
    return report


def test_eval_cli_takes_an_exported_model(synth_odometry, tmp_path, capsys, monkeypatch):
    from xirvio_ros.learning.export import export_checkpoint

    run = tmp_path / 'run'
    cfg = TrainConfig(data=[synth_odometry], out=run, batch=4, iterations=2, max_steps=1,
                      progress=False, cache_dir=tmp_path / 'c')  # fmt: skip
    train(cfg)
    model = tmp_path / 'm.ts'
    export_checkpoint(run / 'ckpt.pt', model)
    args = ['eval', '--model', str(model), '--data', str(synth_odometry), '--seqs', '00']
    args += ['--cache', str(tmp_path / 'c'), '--quiet']
    loads = _count_loads(monkeypatch, torch.jit, 'load')
    assert main(args + ['--out', str(tmp_path / 'default')]) == 0
    assert loads == [str(model)]  # loaded (and checked) once
    assert 'critic' in capsys.readouterr().out
    report = _report(tmp_path / 'default')
    assert report['selected']['00']
    # Without --repeats: the paper's 10 Monte-Carlo repeats.
    assert main(args + ['--repeats', '10', '--out', str(tmp_path / 'ten')]) == 0
    assert main(args + ['--repeats', '3', '--out', str(tmp_path / 'three')]) == 0
    assert _report(tmp_path / 'ten') == report != _report(tmp_path / 'three')


def test_gyro_follow_measures_correlation_and_slope():
    rng = np.random.default_rng(0)
    gyro = rng.normal(0, [0.001, 0.03, 0.002], size=(500, 3))
    exact = gyro_follow(np.concatenate([np.zeros((500, 3)), 2 * gyro], axis=1), gyro)
    for corr, slope in exact.values():
        assert corr == pytest.approx(1.0) and slope == pytest.approx(2.0)
    noisy = np.concatenate([np.zeros((500, 3)), gyro + rng.normal(0, 0.001, (500, 3))], axis=1)
    follow = gyro_follow(noisy.astype(np.float32), gyro)
    assert follow['y'][0] > 0.99 and follow['x'][0] < 0.9  # the same noise hides a small axis


def test_integrated_gyro_of_the_synthetic_drive_matches_its_rotation(synth_odometry):
    from xirvio_ros.core.geometry import pose6_from_matrix, relative_poses
    from xirvio_ros.learning.flowcache import FlowSettings
    from xirvio_ros.learning.windows import load_sequence

    seq = load_sequence(synth_odometry, '00', FlowSettings(out_hw=(16, 32)), progress=False)
    gyro = gyro_in_camera(synth_odometry, '00', seq)
    assert gyro.shape == (11, 3)
    np.testing.assert_allclose(integrated_gyro(seq.imu, seq.t_ns).shape, (11, 3))
    rel = pose6_from_matrix(relative_poses(seq.poses))[:, 3:]
    # Simulated gyro noise and bias aside, the gyro's integral is the camera's rotation.
    np.testing.assert_allclose(gyro, rel, atol=2e-3)


def test_eval_of_several_roots_writes_one_file_per_labelled_sequence(
    synth_odometry, tiny_model, tmp_path
):
    from xirvio_ros.learning.evaluate import load_model, run_eval

    other = tmp_path / 'odo'  # a second root of the same folder name: labels odo/00 twice
    shutil.copytree(synth_odometry, other)
    model = load_model(tiny_model)
    items = load_eval_items(model, [synth_odometry, other], ['00'], tmp_path / 'c', False)
    run_eval(model, items, tmp_path / 'ev', iterations=2, repeats=1, iteration_counts=(1,))
    # ROOT/NAME labels become ROOT_NAME file names (a '/' there named a missing folder)
    assert (tmp_path / 'ev' / 'results' / 'odo_00.txt').is_file()
    assert (tmp_path / 'ev' / 'trajectory_odo_00.png').is_file()
