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
Train a fresh critic on a trained generator and measure the critic's selection.

The critic experiments (attempt 8 in README.md): the generator of a learning-benchmark checkpoint
is kept, the critic is rebuilt with the current code (poses in units of their spread, own pose
embedding, no dropout) and trained for ``--steps`` batches with the ranking weight ``--rank``,
either alone (generator frozen, eval mode: ``Trainer.critic_stage_step``, the recipe's
critic stage) or, with ``--joint``, together with the generator
(``Trainer.train_step``, generator lr 1.25e-4, ``--pose-bias``). Then every window of the
synthetic 05, 07 and 10 is run and t_rel / r_rel are printed for the critic's choice and the
last iteration, with how often the critic picks each iteration. ``--keep-critic`` trains the
checkpoint's own critic on instead of a fresh one (attempt 11); ``--ckpt`` may be an exported
model (``.ts``), whose weights and configuration are read back; ``--save`` writes the result
as a checkpoint that ``xirvio bench learn`` evaluates and ``xirvio export`` exports.

    python experiments/critic_selection.py --ckpt runs/learn/run/ckpt.pt --rank 20 \
        --steps 800
    python experiments/critic_selection.py --ckpt models/xirvio_synth.ts --keep-critic \
        --steps 400 --save runs/learn3/run/ckpt.pt
"""

import argparse
from pathlib import Path

import torch
from xirvio_ros.app.bench.learn import RECIPE, render_learning_data
from xirvio_ros.learning.checkpoint import checkpoint_config, read_checkpoint
from xirvio_ros.learning.evaluate import evaluate_sequence
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.train.recipes import train_config
from xirvio_ros.learning.train.trainer import load_data, Trainer
from xirvio_ros.learning.windows import load_sequence, split_validation
from xirvio_ros.modelfile.load import read_metadata


def _read(path: Path) -> dict:
    """Return the checkpoint parts this script needs, from a checkpoint or an exported model."""
    if path.suffix != '.ts':
        return read_checkpoint(path)
    module, meta = read_metadata(path)
    state = {k: v.clone() for k, v in module.model.state_dict().items()}
    return {
        'config': meta['config'],
        'model': state,
        'state': {'step': meta['training']['steps']},
    }


def _trainer(args: argparse.Namespace, data_root: Path) -> Trainer:
    data = render_learning_data(args.kitti, data_root / 'data')
    cfg = train_config(
        RECIPE, data=data.train, out=Path('/nonexistent'), cache_dir=data_root / 'flows',
        progress=False, critic_rank=args.rank, critic_stage_lr=args.stage_lr,
        pose_bias=args.pose_bias, critic_stage=args.steps,
    )  # fmt: skip
    train, val = split_validation(load_data(cfg), cfg.val_fraction)
    ckpt = _read(args.ckpt)
    model_cfg = checkpoint_config(ckpt, args.ckpt)
    if not args.keep_critic:
        model_cfg = model_cfg.with_(critic_pose_std=tuple(train.target_std()))
    trainer = Trainer(cfg, train, model_cfg, val)
    state = ckpt['model']
    kept = {k: v for k, v in state.items() if args.keep_critic or not k.startswith('critic.')}
    result = trainer.model.load_state_dict(kept, strict=False)
    stray = [k for k in result.missing_keys if args.keep_critic or not k.startswith('critic.')]
    if stray or result.unexpected_keys:
        raise SystemExit(
            f'{args.ckpt}: generator weights do not fit: {stray or result.unexpected_keys}'
        )
    for group in trainer.opt_g.param_groups:
        group['lr'] = 1.25e-4  # where the benchmark run's schedule ended
    trainer.state.step = int(ckpt['state']['step'])
    return trainer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--ckpt', type=Path, required=True)
    parser.add_argument('--kitti', type=Path, default=Path('../shared/data/kitti'))
    parser.add_argument('--learn', type=Path, default=Path('runs/learn'), help='bench data root')
    parser.add_argument('--rank', type=float, default=20.0)
    parser.add_argument('--steps', type=int, default=800)
    parser.add_argument('--joint', action='store_true', help='train the generator too')
    parser.add_argument('--pose-bias', type=float, default=0.0)
    parser.add_argument('--stage-lr', type=float, default=1e-3, help='critic-only: first lr')
    parser.add_argument('--keep-critic', action='store_true', help="train the model's critic on")
    parser.add_argument('--save', type=Path, help='write the result as a checkpoint here')
    args = parser.parse_args()
    torch.manual_seed(0)
    trainer = _trainer(args, args.learn)
    for k in range(args.steps):
        if args.joint:
            terms = trainer.train_step()
            trainer.end_step(terms['loss_pose'])
            rank = terms['critic_rank']
        else:
            rank = trainer.critic_stage_step()['critic_rank']  # the recipe's critic stage
        if k % 100 == 0:
            print(f'step {k}: ranking loss {rank:.4f}', flush=True)
    if args.save is not None:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        trainer.save(args.save)
        print(f'wrote {args.save}', flush=True)
    model = trainer.model.eval()
    data = render_learning_data(args.kitti, args.learn / 'data')
    settings = FlowSettings(out_hw=(64, 128))
    for root in data.test:
        seq = load_sequence(
            root, root.name, settings, cache_dir=args.learn / 'flows', progress=False
        )
        result = evaluate_sequence(model, seq, trainer.model_cfg.iterations, seed=0)
        row = [
            f'{name} {result.metrics[name].t_rel:.2f} % / {result.metrics[name].r_rel:.2f} '
            'deg/100m'
            for name in ('critic', 'last')
        ]
        picks = result.selected_hist.tolist()
        print(f'{root.name}: ' + ' | '.join(row) + f' | picks {picks}', flush=True)


if __name__ == '__main__':
    main()
