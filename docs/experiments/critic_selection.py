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

The README's critic experiments (attempt 8): the generator of a learning-benchmark checkpoint
is kept, the critic is rebuilt with the current code (poses in units of their spread, own pose
embedding, no dropout) and trained for ``--steps`` batches with the ranking weight ``--rank``,
either alone (generator frozen, eval mode) or, with ``--joint``, together with the generator
(``Trainer.train_step``, generator lr 1.25e-4, ``--pose-bias``). Then every window of the
synthetic 05, 07 and 10 is run and t_rel / r_rel are printed for the critic's choice and the
last iteration, with how often the critic picks each iteration.

    python docs/experiments/critic_selection.py --ckpt runs/learn/run/ckpt.pt --rank 20 \
        --steps 800
"""

import argparse
from pathlib import Path

import numpy as np
import torch
from xirvio_ros.checkpoint import checkpoint_config, read_checkpoint
from xirvio_ros.evaluation import encode_visual, run_windows, step_owner, trajectory
from xirvio_ros.metrics import evaluate
from xirvio_ros.train.flowcache import FlowSettings
from xirvio_ros.train.learnbench import RECIPE, render_learning_data
from xirvio_ros.train.loop import load_data, TrainConfig, Trainer
from xirvio_ros.train.losses import critic_loss
from xirvio_ros.train.windows import load_sequence, split_validation


def _trainer(args: argparse.Namespace, data_root: Path) -> Trainer:
    data = render_learning_data(args.kitti, data_root / 'data')
    recipe = {**RECIPE, 'pose_bias': args.pose_bias}
    cfg = TrainConfig(
        data=data.train, out=Path('/nonexistent'), lr=1e-3, cache_dir=data_root / 'flows',
        progress=False, critic_rank=args.rank, **recipe,
    )  # fmt: skip
    train, val = split_validation(load_data(cfg), cfg.val_fraction)
    ckpt = read_checkpoint(args.ckpt)
    model_cfg = checkpoint_config(ckpt, args.ckpt).with_(critic_pose_std=tuple(train.target_std()))
    trainer = Trainer(cfg, train, model_cfg, val)
    generator = {k: v for k, v in ckpt['model'].items() if not k.startswith('critic.')}
    result = trainer.model.load_state_dict(generator, strict=False)
    stray = [k for k in result.missing_keys if not k.startswith('critic.')]
    if stray or result.unexpected_keys:
        raise SystemExit(
            f'{args.ckpt}: generator weights do not fit: {stray or result.unexpected_keys}'
        )
    for group in trainer.opt_g.param_groups:
        group['lr'] = 1.25e-4  # where the benchmark run's schedule ended
    trainer.state.step = int(ckpt['state']['step'])
    return trainer


def _critic_step(trainer: Trainer, rng: np.random.Generator) -> float:
    model, cfg = trainer.model, trainer.cfg
    idx = rng.choice(len(trainer.data), cfg.batch, replace=False)
    flows, imu, target = trainer.data.batch(idx)
    b, s = flows.shape[:2]
    model.eval()  # the generator is frozen: its BatchNorm statistics stay as trained
    with torch.no_grad():
        visual = model.encode_flow(flows.flatten(0, 1)).view(b, s, -1)
        z = model.noise(b, visual.device)
        fake, _, enc, cond = model.generate(visual, imu, trainer.model_cfg.iterations, z)
    model.critic.train()
    terms = critic_loss(
        model.critic, fake, target, enc, cond, cfg.psi, None, cfg.beta, trainer.pose_scale,
        cfg.critic_centre, cfg.critic_rank,
    )  # fmt: skip
    trainer.opt_c.zero_grad(set_to_none=True)
    terms.loss.backward()
    trainer.opt_c.step()
    return float(terms.rank.detach())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--ckpt', type=Path, required=True)
    parser.add_argument('--kitti', type=Path, default=Path('../shared/data/kitti'))
    parser.add_argument('--learn', type=Path, default=Path('runs/learn'), help='bench data root')
    parser.add_argument('--rank', type=float, default=20.0)
    parser.add_argument('--steps', type=int, default=800)
    parser.add_argument('--joint', action='store_true', help='train the generator too')
    parser.add_argument('--pose-bias', type=float, default=0.0)
    args = parser.parse_args()
    torch.manual_seed(0)
    trainer = _trainer(args, args.learn)
    rng = np.random.default_rng(0)
    for k in range(args.steps):
        if args.joint:
            terms = trainer.train_step()
            trainer.end_step(terms['loss_pose'])
            rank = terms['critic_rank']
        else:
            rank = _critic_step(trainer, rng)
        if k % 100 == 0:
            print(f'step {k}: ranking loss {rank:.4f}', flush=True)
    model = trainer.model.eval()
    data = render_learning_data(args.kitti, args.learn / 'data')
    settings = FlowSettings(out_hw=(64, 128))
    for root in data.test:
        seq = load_sequence(
            root, root.name, settings, cache_dir=args.learn / 'flows', progress=False
        )
        out = run_windows(model, encode_visual(model, seq.flows), seq.imu, 16, 0)
        w, _, s, _ = out.poses.shape
        owner, index = step_owner(w, s)
        gt = seq.poses[: owner.size + 1]
        critic = out.scores.argmax(axis=1)
        row = []
        for name, chosen in (('critic', critic), ('last', np.full(w, 15))):
            rel = out.poses[owner, chosen[owner], index]
            m = evaluate(gt, trajectory(rel, gt[0]))
            row.append(f'{name} {m.t_rel:.2f} % / {m.r_rel:.2f} deg/100m')
        picks = np.bincount(critic, minlength=16).tolist()
        print(f'{root.name}: ' + ' | '.join(row) + f' | picks {picks}', flush=True)


if __name__ == '__main__':
    main()
