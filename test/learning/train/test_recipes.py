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


"""The named recipes: the paper's exactly, the default, the shipped model's; flags over them."""

from dataclasses import fields
import math
from pathlib import Path

import pytest
from xirvio_ros.app.cli import main
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.learning.checkpoint import read_checkpoint
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.recipes import DEFAULT_RECIPE, RECIPES, train_config


#: Every value the paper fixes (table I, section III-C), as TrainConfig fields.
PAPER = {
    'iterations': 16, 'batch': 64, 'lr': 1e-4, 'betas': [0.5, 0.9], 'weight_decay': 1e-3,
    'patience': 10, 'factor': 0.5, 'seed': 0, 'alpha': 100.0, 'beta': 10.0, 'gamma': 0.8,
    'psi': 10.0, 'critic_steps': 2, 'imu_prior': False, 'critic_rank': 0.0,
    'critic_centre': None, 'critic_stage': 0, 'pose_bias': 0.0, 'pose_norm': False,
    'rotation_scale': 1.0, 'dropout': 0.1, 'critic_dropout': 0.1,
}  # fmt: skip
#: What the tiny runs below override (the fixture data has 9 windows; a few seconds of CPU).
TINY = ['--variant', 'tiny', '--flow', 'dis', '--batch', '4', '--iterations', '2']


def _train(data: Path, out: Path, cache: Path, *flags: str) -> dict:
    args = ['train', '--data', str(data), '--out', str(out), '--cache', str(cache), '--quiet']
    assert main([*args, '--max-steps', '2', *flags]) == 0
    return read_checkpoint(out / 'ckpt.pt')


def test_train_recipe_paper_trains_the_papers_configuration(synth_odometry, tmp_path):
    ckpt = _train(synth_odometry, tmp_path / 'run', tmp_path / 'c', '--recipe', 'paper', *TINY)
    stored, model = ckpt['train'], ckpt['config']
    assert stored['recipe'] == 'paper'
    overridden = {'iterations': 2, 'batch': 4}  # by TINY, as the variant and the flow
    assert {k: stored[k] for k in PAPER} == {**PAPER, **overridden}
    assert (stored['variant'], stored['flow']) == ('tiny', 'dis')
    # The model: p_0 = 0, poses unscaled, the critic's dropout the table's, no pose spread.
    assert model['imu_prior'] is False and model['rotation_scale'] == 1.0
    assert model['critic_dropout'] == 0.1 and model['critic_pose_std'] == []
    assert not ckpt['model']['prior_weight'].any() and not ckpt['model']['prior_bias'].any()
    assert ckpt['state']['stage_step'] == 0
    assert not (tmp_path / 'run' / 'critic_stage.csv').exists()
    assert ckpt['opt_g']['param_groups'][0]['lr'] == ckpt['opt_c']['param_groups'][0]['lr']
    assert ckpt['opt_g']['param_groups'][0]['lr'] == 1e-4


def test_flags_override_the_recipe(synth_odometry, tmp_path):
    flags = ['--recipe', 'paper', *TINY, '--imu-prior', '--critic-rank', '5',
             '--critic-centre', '0.5', '--rotation-scale', '10', '--critic-dropout', '0',
             '--lr', '3e-4', '--critic-stage', '1', '--val-every', '1',
             '--rotation-iterations', '2', '--no-kept-rotation-loss',
             '--gamma', '0.95']  # fmt: skip
    ckpt = _train(synth_odometry, tmp_path / 'run', tmp_path / 'c', *flags)
    stored = ckpt['train']
    assert stored['recipe'] == 'paper' and stored['imu_prior'] is True
    assert (stored['critic_rank'], stored['critic_centre'], stored['lr']) == (5.0, 0.5, 3e-4)
    assert (stored['critic_stage'], stored['val_every']) == (1, 1)
    assert (stored['alpha'], stored['pose_norm'], stored['pose_bias']) == (100.0, False, 0.0)
    assert ckpt['config']['rotation_scale'] == 10.0 and ckpt['config']['critic_dropout'] == 0.0
    assert ckpt['config']['rotation_iterations'] == 2 and stored['kept_rotation_loss'] is False
    assert stored['gamma'] == 0.95
    assert ckpt['model']['prior_weight'].any()  # the gyro start pose was fitted
    assert ckpt['state']['stage_step'] == 1
    # Off switches override a recipe that has them on.
    flags = [*TINY, '--recipe', 'xirvio_ros', '--no-pose-norm', '--no-imu-prior',
             '--critic-centre', 'off', '--critic-stage', '0']  # fmt: skip
    shipped_off = _train(synth_odometry, tmp_path / 'off', tmp_path / 'c', *flags)['train']
    assert (shipped_off['pose_norm'], shipped_off['imu_prior']) == (False, False)
    assert shipped_off['critic_centre'] is None and shipped_off['critic_stage'] == 0
    assert (shipped_off['lr'], shipped_off['rotation_scale']) == (1e-3, 100.0)  # the recipe's


def test_train_without_a_recipe_is_the_ranked_recipe(synth_odometry, tmp_path, capsys):
    ckpt = _train(synth_odometry, tmp_path / 'run', tmp_path / 'c', '--batch', '4')
    assert DEFAULT_RECIPE == 'ranked' and ckpt['train']['recipe'] == 'ranked'
    defaults = TrainConfig(data=[], out=Path('x')).to_dict()
    method = set(RECIPES['ranked']) - {'batch'}
    assert {k: ckpt['train'][k] for k in method} == {k: defaults[k] for k in method}
    with pytest.raises(SystemExit):
        main(['train', '--help'])
    assert 'ranked (the default' in ' '.join(capsys.readouterr().out.split())


def test_the_ranked_recipe_is_train_configs_defaults():
    # TrainConfig's own defaults are the ranked recipe, so library callers get what the CLI does.
    defaults = {f.name: f.default for f in fields(TrainConfig)}
    assert {k: defaults[k] for k in RECIPES['ranked']} == dict(RECIPES['ranked'])


def test_the_shipped_recipe_is_ranked_with_four_changes():
    ranked, shipped = RECIPES['ranked'], RECIPES['xirvio_ros']
    changed = {k: v for k, v in shipped.items() if ranked[k] != v}
    assert changed == {'pose_norm': True, 'rotation_scale': 100.0, 'lr': 1e-3, 'critic_stage': 400}
    assert set(shipped) == set(ranked)


def test_the_finetune_recipe_is_the_shipped_one_at_the_rate_of_its_fine_tunes():
    shipped, tune = RECIPES['xirvio_ros'], RECIPES['finetune']
    changed = {k: v for k, v in tune.items() if shipped[k] != v}
    assert changed == {
        'lr': 1e-4, 'gamma': 0.95, 'policy_loss': 1.0, 'patience': 4, 'critic_stage': 200,
    }  # fmt: skip
    with pytest.raises(XirvioError, match='give --init MODEL.ts'):
        train_config('finetune', data=[Path('d')], out=Path('o'))
    cfg = train_config('finetune', data=[Path('d')], out=Path('o'), init=Path('m.ts'))
    assert (cfg.recipe, cfg.lr, cfg.init) == ('finetune', 1e-4, Path('m.ts'))


def test_every_recipe_sets_the_same_fields_and_only_fields():
    names = {f.name for f in fields(TrainConfig)}
    for name, recipe in RECIPES.items():
        assert set(recipe) <= names, name
        assert set(recipe) == set(RECIPES['paper']), name
        assert all(not isinstance(v, float) or math.isfinite(v) for v in recipe.values())


def test_train_config_applies_values_over_the_recipe_and_names_it():
    cfg = train_config('paper', data=[Path('d')], out=Path('o'), critic_rank=3.0)
    assert (cfg.recipe, cfg.critic_rank, cfg.imu_prior, cfg.variant) == ('paper', 3.0, False, 's')
    with pytest.raises(XirvioError, match='expected one of paper, ranked, xirvio_ros'):
        train_config('papers', data=[], out=Path('o'))
