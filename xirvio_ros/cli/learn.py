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

"""Learning commands: ``xirvio model-info``, ``train``, ``export`` and ``eval``."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from xirvio_ros.cli.args import parse_size
from xirvio_ros.errors import XirvioError
from xirvio_ros.options import integers, ITERATIONS, Number, positive, SEED, Size


def add_model_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('model-info', help='parameter counts of the XIRVIO variants')
    p.add_argument('--variant', choices=('tiny', 's', 'm', 'l'), help='one variant (default all)')
    p.set_defaults(func=_run_model_info)


def _run_model_info(args: argparse.Namespace) -> int:
    from xirvio_ros.model.config import preset
    from xirvio_ros.model.xirvio import parameter_counts, Xirvio

    variants = [args.variant] if args.variant else ['tiny', 's', 'm', 'l']
    heads = ('N_C', 'enc', 'G_T', 'C', 'hidden', 'flow enc', 'IMU enc', 'policy', 'G_T', 'critic')
    widths = (5, 5, 5, 4, 8, 11, 10, 10, 11, 11)
    print(
        'variant '
        + ''.join(f'{h:>{w}}' for h, w in zip(heads, widths, strict=True))
        + '       total'
    )
    for v in variants:
        cfg = preset(v)
        n = parameter_counts(Xirvio(cfg))
        print(
            f'{v:<8}{cfg.feature_width:>5}{cfg.encoder_layers:>5}{cfg.transformer_layers:>5}'
            f'{cfg.critic_layers:>4}{cfg.hidden_width:>8}{n["flow_encoder"]:>11,}'
            f'{n["imu_encoders"]:>10,}{n["policy"]:>10,}{n["transformer"]:>11,}'
            f'{n["critic"]:>11,}{n["total"]:>12,}'
        )
    return 0


def add_train(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'train',
        help='train XIRVIO on KITTI-format data',
        description='Train XIRVIO (paper defaults) on odometry-layout roots; run under torchrun '
        'for several processes.',
    )
    p.add_argument('--data', type=Path, nargs='+', required=True, help='odometry-layout roots')
    p.add_argument(
        '--seqs',
        nargs='*',
        default=[],
        help='only these sequence names (default: KITTI names follow the paper split, '
        '00 01 02 06 08 09)',
    )
    p.add_argument('--variant', choices=('tiny', 's', 'm', 'l'), default='tiny')
    p.add_argument(
        '--norm', choices=('batch', 'group', 'none'), default='batch', help='encoder norm'
    )
    p.add_argument(
        '--pose-norm', action='store_true', help='divide each pose error by its training std'
    )
    p.add_argument(
        '--critic-rank',
        type=Number(float, 0.0, 1e6),
        default=20.0,
        help="weight of the critic's ranking of each window's iterations by their error (0: off)",
    )
    p.add_argument(
        '--pose-bias',
        type=Number(float, 0.0, 1e6),
        default=0.0,
        help='weight of the batch-mean pose error (0: off)',
    )
    p.add_argument(
        '--critic-stage',
        type=integers(0, 1_000_000),
        default=0,
        help='critic-only steps on the frozen generator (eval mode) after training (0: none)',
    )
    p.add_argument(
        '--critic-stage-lr',
        type=positive(1.0),
        default=1e-3,
        help="the critic stage's first learning rate (falls linearly to 0 over the stage)",
    )
    p.add_argument('--flow', choices=('dis', 'raft_small'), default='dis', help='flow backend')
    p.add_argument('--dis-preset', default='medium', help='ultrafast, fast or medium')
    p.add_argument(
        '--flow-size', type=Size(8, 1024), default='64x128', help='flow grid fed to the ResNet'
    )
    p.add_argument('--out', type=Path, required=True, help='run folder (ckpt.pt, log.csv)')
    p.add_argument('--iterations', type=ITERATIONS, default=16, help='I (default 16)')
    p.add_argument('--batch', type=integers(1, 4096), default=64, help='global batch (default 64)')
    p.add_argument('--lr', type=positive(1.0), default=1e-4)
    p.add_argument(
        '--dropout', type=Number(float, 0.0, 0.95), help="override the variant's dropout"
    )
    p.add_argument('--epochs', type=integers(1, 1_000_000), default=10)
    p.add_argument(
        '--max-steps', type=integers(1, 1_000_000_000), help='stop after this many steps'
    )
    p.add_argument('--minutes', type=positive(1_000_000.0), help='stop after this much wall time')
    p.add_argument('--seed', type=SEED, default=0)
    p.add_argument(
        '--checkpoint-every',
        type=integers(1, 1_000_000_000),
        default=100,
        help='steps between checkpoints',
    )
    p.add_argument('--cache', type=Path, help='flow cache folder (default ~/.cache/xirvio/flows)')
    p.add_argument('--resume', action='store_true', help='continue the run in --out')
    p.add_argument('--device', default='auto', help='auto (CUDA if any), cpu or cuda')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.set_defaults(func=_run_train)


def _run_train(args: argparse.Namespace) -> int:
    from xirvio_ros.train.loop import train, TrainConfig

    cfg = TrainConfig(
        data=args.data,
        out=args.out,
        variant=args.variant,
        flow=args.flow,
        dis_preset=args.dis_preset,
        flow_hw=parse_size(args.flow_size),
        iterations=args.iterations,
        dropout=args.dropout,
        batch=args.batch,
        lr=args.lr,
        seed=args.seed,
        epochs=args.epochs,
        max_steps=args.max_steps,
        minutes=args.minutes,
        checkpoint_every=args.checkpoint_every,
        cache_dir=args.cache,
        progress=not args.quiet,
        sequences=list(args.seqs),
        device=args.device,
        norm=args.norm,
        pose_norm=args.pose_norm,
        critic_rank=args.critic_rank,
        pose_bias=args.pose_bias,
        critic_stage=args.critic_stage,
        critic_stage_lr=args.critic_stage_lr,
    )
    summary = train(cfg, resume=args.resume)
    if int(os.environ.get('RANK', '0')) == 0:
        print('\n'.join(summary.lines()))
    return 0


def add_export(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('export', help='a training checkpoint to a TorchScript model file')
    p.add_argument('checkpoint', type=Path, help='RUN_DIR/ckpt.pt')
    p.add_argument('-o', '--out', type=Path, required=True, help='models/NAME.ts')
    p.add_argument(
        '--raft-weights',
        default='default',
        help="raft_small models: 'default' (torchvision's cache), a .pth file, or 'random'",
    )
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out file')
    p.set_defaults(func=_run_export)


def _run_export(args: argparse.Namespace) -> int:
    from xirvio_ros.export import export_checkpoint

    weights = None if args.raft_weights == 'random' else args.raft_weights
    meta = export_checkpoint(args.checkpoint, args.out, weights, overwrite=args.overwrite)
    print(
        f'wrote {args.out}: XIRVIO-{meta["variant"]} ({meta["flow_backend"]["name"]} flow), '
        f'trained {meta["training"]["steps"]} steps with I = {meta["iterations_trained"]}'
    )
    return 0


def add_eval(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'eval',
        help='score pose files, or evaluate a model, with the KITTI metrics',
        description='With --gt/--results: score KITTI pose files (either format) devkit-exactly. '
        'With --model/--data: run a checkpoint over sequences and write the table and plots.',
    )
    p.add_argument('--gt', type=Path, help='folder of ground-truth pose files XX.txt')
    p.add_argument('--results', type=Path, help='folder of result pose files XX.txt')
    p.add_argument('--model', type=Path, help='a training checkpoint (ckpt.pt) or an exported .ts')
    p.add_argument('--data', type=Path, nargs='*', default=[], help='odometry-layout roots')
    p.add_argument('--seqs', nargs='+', required=True, help='sequence names, e.g. 05 07 10')
    p.add_argument('--iterations', type=ITERATIONS, help='I at inference (default: as trained)')
    p.add_argument(
        '--repeats', type=integers(1, 100), default=3, help='Monte-Carlo repeats (default 3)'
    )
    p.add_argument('--out', type=Path, default=Path('eval_out'), help='plots and report folder')
    p.add_argument('--cache', type=Path, help='flow cache folder')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.set_defaults(func=_run_eval)


def _run_eval(args: argparse.Namespace) -> int:
    if args.gt is not None or args.results is not None:
        return _score_files(args)
    if args.model is None or not args.data:
        raise XirvioError('give --gt and --results to score files, or --model and --data')
    from xirvio_ros.checkpoint import read_checkpoint
    from xirvio_ros.evaluation import run_eval
    from xirvio_ros.train.flowcache import FlowSettings
    from xirvio_ros.train.windows import list_sequences, load_sequence

    if args.model.suffix == '.ts':
        from xirvio_ros.modelfile import load_exported

        _, meta = load_exported(args.model)
        cfg = meta['config']
        preset_name, mean_motion = meta['flow_backend'].get('preset', 'medium'), None
    else:
        ckpt = read_checkpoint(args.model)
        cfg = ckpt['config']
        preset_name, mean_motion = (
            ckpt['train'].get('dis_preset', 'medium'),
            ckpt.get('target_mean'),
        )
    settings = FlowSettings(cfg['flow_backend'], preset_name, tuple(cfg['flow_input_hw']))
    items = []
    for root in args.data:
        for name in list_sequences(root):
            if name in args.seqs:
                seq = load_sequence(
                    root, name, settings, cache_dir=args.cache, progress=not args.quiet
                )
                items.append((name if len(args.data) == 1 else f'{root.name}/{name}', seq, root))
    if not items:
        raise XirvioError(f'none of the sequences {" ".join(args.seqs)} found under --data')
    report = run_eval(
        args.model,
        items,
        args.out,
        iterations=args.iterations or cfg['iterations'],
        repeats=args.repeats,
        mean_motion=mean_motion,
    )
    print('\n'.join(report.lines()))
    print(f'plots, result pose files and report.txt in {args.out}')
    return 0


def _score_files(args: argparse.Namespace) -> int:
    from xirvio_ros.kitti.scoring import score_files

    if args.gt is None or args.results is None:
        raise XirvioError('scoring pose files needs both --gt and --results')
    scores = score_files(args.gt, args.results, args.seqs)
    print('seq    t_rel [%] r_rel [deg/100m] t_rmse [m] r_rmse [deg] segments')
    for seq, m in scores.items():
        print(
            f'{seq:<6} {m.t_rel:9.2f} {m.r_rel:16.2f} {m.t_rmse:10.4f} {m.r_rmse:12.4f} '
            f'{m.segments:8d}'
        )
    return 0
