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
from dataclasses import dataclass
import os
from pathlib import Path

from xirvio_ros.app.cli.args import parse_size
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.options import (
    HELD_OUT,
    integers,
    ITERATIONS,
    LEARNING_RATE,
    Number,
    positive,
    REPEATS,
    SEED,
    sequence_name,
    Size,
    UniqueList,
)
from xirvio_ros.files.checks import check_not_input
from xirvio_ros.model.config import NORMS, VARIANTS


def add_model_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('model-info', help='parameter counts of the XIRVIO variants')
    p.add_argument('--variant', choices=VARIANTS, help='one variant (default all)')
    p.add_argument(
        '--markdown', action='store_true', help='a Markdown table (as the docs embed it)'
    )
    p.set_defaults(func=_run_model_info)


#: model-info's columns: (text header, Markdown header, text width); the variant's is left.
_INFO_COLUMNS = (
    ('variant', 'variant', 8), ('N_C', 'N_C', 5), ('enc', 'encoder layers', 5),
    ('G_T', 'G_T layers', 5), ('C', 'critic layers', 4), ('hidden', 'hidden width', 8),
    ('flow enc', 'flow encoder', 11), ('IMU enc', 'IMU encoders', 10), ('policy', 'policy', 10),
    ('G_T', 'G_T', 11), ('critic', 'critic', 11), ('total', 'total', 12),
)  # fmt: skip


def _run_model_info(args: argparse.Namespace) -> int:
    from xirvio_ros.model.config import preset
    from xirvio_ros.model.xirvio import parameter_counts, Xirvio

    rows = []
    for v in [args.variant] if args.variant else VARIANTS:
        cfg = preset(v)
        n = parameter_counts(Xirvio(cfg))
        sizes = [cfg.feature_width, cfg.encoder_layers, cfg.transformer_layers]
        sizes += [cfg.critic_layers, cfg.hidden_width]
        parts = ('flow_encoder', 'imu_encoders', 'policy', 'transformer', 'critic', 'total')
        rows.append([v, *map(str, sizes), *(f'{n[k]:,}' for k in parts)])
    if args.markdown:
        print('| ' + ' | '.join(c[1] for c in _INFO_COLUMNS) + ' |')
        print('|' + ' --- |' * len(_INFO_COLUMNS))
        for row in rows:
            print('| ' + ' | '.join(row) + ' |')
        return 0
    for row in [[c[0] for c in _INFO_COLUMNS], *rows]:
        first, *rest = row
        widths = [c[2] for c in _INFO_COLUMNS[1:]]
        print(f'{first:<8}' + ''.join(f'{x:>{w}}' for x, w in zip(rest, widths, strict=True)))
    return 0


@dataclass(frozen=True)
class _NumberOrOff:
    """An argparse ``type``: ``off``, or a number in the range of ``number``."""

    number: Number

    def describe(self) -> str:
        """Return the range as text (for the option's ``--help``)."""
        return f'{self.number.describe()}, or off'

    def __call__(self, text: str) -> int | float | str:
        """Return ``'off'`` or the checked number."""
        return 'off' if text == 'off' else self.number(text)


#: ``--epochs`` when none is given: 10, or (with ``--minutes``) as many as the time allows (a
#: fine-tune of 140 frames stopped after 10 epochs, 10 steps, of its 15 minutes).
DEFAULT_EPOCHS = 10
EPOCHS_UNBOUNDED = 1_000_000

#: The options that override the chosen recipe's values, by TrainConfig field (all default to
#: None: the recipe's value).
_RECIPE_OPTIONS = (
    'variant', 'flow', 'norm', 'iterations', 'batch', 'lr', 'seed', 'dropout', 'critic_dropout',
    'imu_prior', 'rotation_scale', 'rotation_iterations', 'kept_rotation_loss', 'pose_norm',
    'critic_centre', 'critic_rank', 'pose_bias', 'policy_loss', 'critic_stage', 'critic_stage_lr',
    'gamma', 'val_fraction', 'val_every', 'val_windows', 'imu_10hz_fraction',
)  # fmt: skip


def add_train(sub: argparse._SubParsersAction) -> None:
    from xirvio_ros.learning.train.recipes import DEFAULT_RECIPE, RECIPES

    p = sub.add_parser(
        'train',
        help='train XIRVIO on KITTI-format data',
        description='Train XIRVIO on odometry-layout roots with a named recipe, any option '
        "below overriding the recipe's value; run under torchrun for several processes. "
        'Departures from the paper, and why: docs/deviations.md.',
    )
    p.add_argument(
        '--data', type=Path, nargs='+', action=UniqueList, required=True,
        help='odometry-layout roots',
    )  # fmt: skip
    p.add_argument('--out', type=Path, required=True, help='run folder (ckpt.pt, log.csv)')
    p.add_argument(
        '--recipe',
        choices=tuple(RECIPES),
        default=DEFAULT_RECIPE,
        help='paper: exactly the paper (XIRVIO-S, RAFT-S flow, p_0 = 0, the plain WGAN-GP '
        'critic; lr 1e-4, batch 64, I 16); ranked (the default, what xirvio train ran before '
        'recipes had names): XIRVIO-tiny, DIS flow, the gyro start pose, the centred critic that '
        'ranks the iterations; xirvio_ros (the shipped model, xirvio bench learn): ranked with '
        '--pose-norm, --rotation-scale 100, --lr 1e-3, --critic-stage 400; finetune (needs '
        "--init): a user's fine-tune of a trained model, its variant, flow and view, at lr 1e-4 "
        'with a 200-step critic stage (docs/training.md)',
    )
    p.add_argument(
        '--seqs',
        nargs='*',
        type=sequence_name,
        action=UniqueList,
        default=[],
        help='only these sequence names (default: KITTI names follow the paper split, '
        '00 01 02 06 08 09)',
    )
    recipe = " (default: the recipe's)"
    p.add_argument('--variant', choices=VARIANTS, help='model size' + recipe)
    p.add_argument('--flow', choices=('dis', 'raft_small'), help='flow backend' + recipe)
    p.add_argument('--dis-preset', default='medium', help='ultrafast, fast or medium')
    p.add_argument(
        '--flow-size', type=Size(8, 1024), default='64x128', help='flow grid fed to the ResNet'
    )
    p.add_argument('--norm', choices=NORMS, help='encoder and policy norm' + recipe)
    p.add_argument('--iterations', type=ITERATIONS, help='I' + recipe)
    p.add_argument('--batch', type=integers(1, 4096), help='global batch' + recipe)
    p.add_argument('--lr', type=LEARNING_RATE, help='AdamW rate of both networks' + recipe)
    p.add_argument('--seed', type=SEED, help='seed' + recipe)
    p.add_argument(
        '--dropout', type=Number(float, 0.0, 0.95), help="G_T dropout (default: the recipe's, "
        "or the variant's)",
    )  # fmt: skip
    p.add_argument(
        '--critic-dropout', type=Number(float, 0.0, 0.95), help="the critic's dropout" + recipe
    )
    p.add_argument(
        '--imu-prior',
        action=argparse.BooleanOptionalAction,
        help='start the refinement from a pose linear in the mean gyro (the paper: from 0)'
        + recipe,
    )
    p.add_argument(
        '--rotation-scale',
        type=Number(float, 1e-3, 1e6),
        help='factor of the rotation where poses enter the networks (the paper: 1)' + recipe,
    )
    p.add_argument(
        '--rotation-iterations',
        type=Number(int, 0, 1000),
        help='how many first iterations refine the rotation; the later ones keep it and '
        'refine the translation (0: all, the paper; with --init it may change the '
        "checkpoint's)" + recipe,
    )
    p.add_argument(
        '--kept-rotation-loss',
        action=argparse.BooleanOptionalAction,
        help='with --rotation-iterations: count the rotation error of the iterations that keep '
        'it in the pose loss (--no-kept-rotation-loss: only the rotating iterations, at their '
        'own weights)' + recipe,
    )
    p.add_argument(
        '--pose-norm',
        action=argparse.BooleanOptionalAction,
        help='divide each pose error by its training std' + recipe,
    )
    p.add_argument(
        '--critic-centre',
        type=_NumberOrOff(Number(float, 0.0, 1e6)),
        help="weight of the centred critic's squared mean score; off: the paper's plain "
        'scores' + recipe,
    )
    p.add_argument(
        '--critic-rank',
        type=Number(float, 0.0, 1e6),
        help="weight of the critic's ranking of each window's iterations by their error "
        '(0: off)' + recipe,
    )
    p.add_argument(
        '--pose-bias',
        type=Number(float, 0.0, 1e6),
        help='weight of the batch-mean pose error (0: off)' + recipe,
    )
    p.add_argument(
        '--policy-loss',
        type=Number(float, 0.0, 1e6),
        help="weight of a hinge on the flow weight of the training data's degraded camera steps "
        "(blackout and frozen under 0.4x the clean steps' mean, other kinds under 0.8x; 0: off, "
        'the paper: the policy learns only from the pose loss)' + recipe,
    )
    p.add_argument(
        '--gamma',
        type=Number(float, 0.5, 1.0),
        help='base of the iteration weights gamma^(I - i): nearer 1 weighs the early '
        'iterations more, so that they converge sooner (the paper: 0.8)' + recipe,
    )
    p.add_argument(
        '--critic-stage',
        type=integers(0, 1_000_000),
        help='critic-only steps on the frozen generator (eval mode) after training (0: none)'
        + recipe,
    )
    p.add_argument(
        '--imu-10hz-fraction',
        type=Number(float, 0.0, 1.0),
        help='share of the training windows whose IMU is subsampled to 10 Hz and interpolated '
        '(KITTI raw synced drives; default 0.25)',
    )
    p.add_argument(
        '--critic-stage-lr',
        type=LEARNING_RATE,
        help="the critic stage's first learning rate (falls linearly to 0 over the stage; "
        'default 1e-3)',
    )
    p.add_argument(
        '--val-fraction',
        type=Number(float, 0.0, 0.5),
        help='last part of every sequence held out for the plateau scheduler (0: none; '
        'default 0.1)',
    )
    p.add_argument(
        '--val-every',
        type=integers(1, 1_000_000),
        help='steps between validation rounds, when the schedulers step (default 50)',
    )
    p.add_argument(
        '--val-windows',
        type=integers(1, 1_000_000),
        help='held-out windows a validation round scores at most (default 512)',
    )
    p.add_argument(
        '--epochs',
        type=integers(1, 1_000_000),
        help='stop after this many epochs (default 10; with --minutes and no --epochs, the time '
        'limit alone stops the run)',
    )
    p.add_argument(
        '--max-steps', type=integers(1, 1_000_000_000), help='stop after this many steps'
    )
    p.add_argument('--minutes', type=positive(1_000_000.0), help='stop after this much wall time')
    p.add_argument(
        '--checkpoint-every',
        type=integers(1, 1_000_000_000),
        default=100,
        help='steps between checkpoints',
    )
    p.add_argument('--cache', type=Path, help='flow cache folder (default ~/.cache/xirvio/flows)')
    p.add_argument('--resume', action='store_true', help='continue the run in --out')
    p.add_argument(
        '--init',
        type=Path,
        help='a fine-tune: start a new run from the networks and model configuration of this '
        'checkpoint or exported model file (MODEL.ts, e.g. models/xirvio_synth.ts; checked as '
        'every model file is); optimisers and schedules start afresh',
    )
    p.add_argument('--device', default='auto', help='auto (CUDA if any), cpu or cuda')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.set_defaults(func=_run_train)


def _run_train(args: argparse.Namespace) -> int:
    from xirvio_ros.kitti.odometry import require_sequences
    from xirvio_ros.learning.train.loop import train
    from xirvio_ros.learning.train.recipes import train_config

    if args.seqs:  # each name asked for is trained on, or refused: none is dropped silently
        require_sequences(list(args.data), list(args.seqs))
    given = {k: getattr(args, k) for k in _RECIPE_OPTIONS if getattr(args, k) is not None}
    if given.get('critic_centre') == 'off':
        given['critic_centre'] = None
    cfg = train_config(
        args.recipe,
        resuming=args.resume,
        data=args.data,
        out=args.out,
        dis_preset=args.dis_preset,
        flow_hw=parse_size(args.flow_size),
        epochs=_epochs(args.epochs, args.minutes),
        max_steps=args.max_steps,
        minutes=args.minutes,
        checkpoint_every=args.checkpoint_every,
        cache_dir=args.cache,
        progress=not args.quiet,
        sequences=list(args.seqs),
        device=args.device,
        init=args.init,
        **given,
    )
    if args.init is not None and args.resume:
        raise XirvioError('--init starts a new run and --resume continues one: give one of them')
    if args.cache is not None:  # the cache is written: never into the data it is made of
        check_not_input(args.cache, args.data)
    if args.resume and 'variant' in given:
        _check_resumed_variant(args.out, given['variant'])
    summary = train(cfg, resume=args.resume)
    if int(os.environ.get('RANK', '0')) == 0:
        print('\n'.join(summary.lines()))
    return 0


def _epochs(epochs: int | None, minutes: float | None) -> int:
    """Return the epoch limit: the given one, else 10, else none with a time limit."""
    if epochs is not None:
        return epochs
    return EPOCHS_UNBOUNDED if minutes else DEFAULT_EPOCHS


def _check_resumed_variant(out: Path, variant: str) -> None:
    """Refuse ``--resume --variant V`` when the run's checkpoint is of another variant."""
    from xirvio_ros.learning.checkpoint import checkpoint_config, read_checkpoint

    ckpt_path = Path(out) / 'ckpt.pt'
    if not ckpt_path.is_file():
        return  # train says that there is nothing to resume
    trained = checkpoint_config(read_checkpoint(ckpt_path), ckpt_path).variant
    if trained != variant:
        raise XirvioError(
            f'--variant {variant}: {ckpt_path} is a run of XIRVIO-{trained}, and --resume '
            f'continues it as it is; drop --variant (or pass {trained}), or start a new run '
            'with another --out'
        )


def add_export(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('export', help='a training checkpoint to a TorchScript model file')
    p.add_argument(
        'checkpoint',
        type=Path,
        help='RUN_DIR/ckpt.pt, or an exported .ts to export again with this version (same '
        'weights and metadata; gains adaptive iterations)',
    )
    p.add_argument('-o', '--out', type=Path, required=True, help='models/NAME.ts')
    p.add_argument(
        '--raft-weights',
        default='default',
        help="raft_small models: 'default' (torchvision's cache), a .pth file, or 'random'",
    )
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out file')
    p.set_defaults(func=_run_export)


def _run_export(args: argparse.Namespace) -> int:
    from xirvio_ros.learning.export import export_checkpoint

    weights = None if args.raft_weights == 'random' else args.raft_weights
    meta = export_checkpoint(args.checkpoint, args.out, weights, overwrite=args.overwrite)
    print(
        f'wrote {args.out}: XIRVIO-{meta["variant"]} ({meta["flow_backend"]["name"]} flow), '
        f'trained {meta["training"]["steps"]} steps with I = {meta["iterations_trained"]}'
    )
    return 0


def add_calibrate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'calibrate',
        help="fit a model file's uncertainty (the published covariance) to held-out data",
        description='Run MODEL over the last --fraction of each sequence (data it was not '
        'trained on), fit the per-step uncertainty and the drive terms to its errors, and write '
        'the model again with them (the network unchanged). Training does this by itself; '
        'use it for a model trained elsewhere or on other held-out data.',
    )
    p.add_argument('model', type=Path, help='an exported .ts model')
    p.add_argument(
        '--data', type=Path, nargs='+', action=UniqueList, required=True,
        help='odometry-layout roots',
    )  # fmt: skip
    p.add_argument(
        '--seqs', nargs='+', type=sequence_name, action=UniqueList, required=True,
        help='sequence names, e.g. 00 01',
    )  # fmt: skip
    p.add_argument(
        '--fraction', type=HELD_OUT, default=0.1, help='the held-out last part of each sequence'
    )
    p.add_argument('-o', '--out', type=Path, required=True, help='models/NAME.ts')
    p.add_argument('--cache', type=Path, help='flow cache folder')
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out file')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.set_defaults(func=_run_calibrate)


def _run_calibrate(args: argparse.Namespace) -> int:
    from xirvio_ros.learning.calibrate import calibrate
    from xirvio_ros.learning.evaluate import load_eval_items, load_model
    from xirvio_ros.learning.export import calibrate_model_file

    model = load_model(args.model)
    items = load_eval_items(model, args.data, args.seqs, args.cache, not args.quiet)
    cal = calibrate(model, items, fraction=args.fraction)
    calibrate_model_file(args.model, cal.to_meta(), args.out, args.overwrite)
    print(
        f'wrote {args.out}: uncertainty fitted on {cal.steps} held-out steps of {cal.pieces} '
        f'sequences; scale std {cal.scale_std:.3f}, rotation bias std '
        f'{cal.rotation_bias_std_rad:.1e} rad a step'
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
    p.add_argument(
        '--data', type=Path, nargs='*', action=UniqueList, default=[],
        help='odometry-layout roots',
    )  # fmt: skip
    p.add_argument(
        '--seqs', nargs='+', type=sequence_name, action=UniqueList, required=True,
        help='sequence names, e.g. 05 07 10',
    )  # fmt: skip
    p.add_argument('--iterations', type=ITERATIONS, help='I at inference (default: as trained)')
    p.add_argument(
        '--repeats',
        type=REPEATS,
        help='Monte-Carlo repeats: noise seeds 0, 1, ... (default 10, as in the paper)',
    )
    p.add_argument('--out', type=Path, default=Path('eval_out'), help='plots and report folder')
    p.add_argument(
        '--overwrite', action='store_true', help='replace an existing --out written by eval'
    )
    p.add_argument('--cache', type=Path, help='flow cache folder')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.set_defaults(func=_run_eval)


def _run_eval(args: argparse.Namespace) -> int:
    if args.gt is not None or args.results is not None:
        return _score_files(args)
    if args.model is None or not args.data:
        raise XirvioError('give --gt and --results to score files, or --model and --data')
    from xirvio_ros.core.iterations import as_trained
    from xirvio_ros.learning.evaluate import DEFAULT_REPEATS, load_eval_items, load_model, run_eval

    model = load_model(args.model)  # the only load: run_eval takes the loaded model
    items = load_eval_items(
        model, args.data, args.seqs, cache_dir=args.cache, progress=not args.quiet
    )
    report = run_eval(
        model,
        items,
        args.out,
        iterations=as_trained(args.iterations, model.config['iterations']),
        repeats=args.repeats or DEFAULT_REPEATS,
        mean_motion=model.mean_motion,
        overwrite=args.overwrite,
        inputs=tuple(p for p in (*args.data, args.model, args.cache) if p is not None),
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
