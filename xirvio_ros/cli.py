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
The ``xirvio`` command: a thin parser over library functions.

Each subcommand calls one library function. Every numeric option is range-checked and every
error (a :class:`XirvioError`, an ``OSError``, a bad argument) becomes one line on stderr and exit
status 1, without a traceback; see :mod:`xirvio_ros.cliargs`.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import os
from pathlib import Path
import sys
import tempfile
import time

from xirvio_ros import __version__, cliargs
from xirvio_ros.errors import XirvioError


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``HxW`` (e.g. ``256x512``) into ``(height, width)``."""
    parts = text.lower().split('x')
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise XirvioError(f'size {text!r}: expected HEIGHTxWIDTH such as 256x512')
    return int(parts[0]), int(parts[1])


def _add_synth(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'synth',
        help='write a synthetic KITTI-format sequence',
        description='Render a synthetic world along a procedural or KITTI trajectory and write '
        'it in the KITTI odometry or raw layout.',
    )
    p.add_argument(
        '--frames', type=int, default=100, help='number of images at 10 Hz (default 100)'
    )
    p.add_argument(
        '--out', type=Path, required=True, help='output folder (created whole, or not at all)'
    )
    p.add_argument('--size', default='256x512', help='image size HxW (default 256x512)')
    p.add_argument('--seed', type=int, default=0, help='seed of path, world, noise (default 0)')
    p.add_argument(
        '--layout',
        choices=('odometry', 'raw'),
        default='odometry',
        help='KITTI layout (default odometry)',
    )
    p.add_argument('--sequence', default='00', help='odometry sequence name (default 00)')
    p.add_argument('--date', default='2011_09_26', help='raw-layout date YYYY_MM_DD')
    p.add_argument('--drive', default='0001', help='raw-layout four-digit drive number')
    p.add_argument('--trajectory', type=Path, help='drive along this KITTI pose file')
    p.add_argument('--imu', type=Path, help='the VSVIO .mat IMU of --trajectory (else simulated)')
    p.add_argument('--first-frame', type=int, default=0, help='first frame of --trajectory to use')
    p.add_argument(
        '--degrade',
        action='append',
        default=[],
        metavar='KIND:START-END[:STRENGTH]',
        help='degradation by frame range (repeatable): dark, blur, blackout, frozen, occluder, '
        'imu_spike, imu_dropout',
    )
    p.add_argument(
        '--random-degradations', type=int, default=0, help='number of extra random degradations'
    )
    p.add_argument('--gray', action='store_true', help='also write the grayscale camera 0')
    p.add_argument(
        '--depth', action='store_true', help='also write depth PNGs (KITTI depth format)'
    )
    p.add_argument('--start', help="UTC stamp of the first frame, 'YYYY-MM-DD HH:MM:SS[.f]'")
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_synth)


def _run_synth(args: argparse.Namespace) -> int:
    from xirvio_ros.kitti.timestamps import DEFAULT_START_NS, parse_utc_stamp
    from xirvio_ros.synth.degrade import parse_degradation
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    height, width = parse_size(args.size)
    cfg = SynthConfig(
        frames=args.frames,
        height=height,
        width=width,
        seed=args.seed,
        layout=args.layout,
        sequence=args.sequence,
        date=args.date,
        drive=args.drive,
        trajectory=args.trajectory,
        imu_mat=args.imu,
        first_frame=args.first_frame,
        degradations=tuple(parse_degradation(d) for d in args.degrade),
        random_degradations=args.random_degradations,
        gray=args.gray,
        depth=args.depth,
        start_ns=parse_utc_stamp(args.start) if args.start else DEFAULT_START_NS,
    )
    summary = synthesize(cfg, args.out, overwrite=args.overwrite, progress=not args.quiet)
    print('\n'.join(summary.lines()))
    return 0


def parse_frame_range(text: str) -> tuple[int | None, int | None]:
    """Parse ``START:STOP`` (Python slice; either may be empty, STOP exclusive)."""
    start, sep, stop = text.partition(':')
    try:
        if not sep:
            raise ValueError(text)
        return (int(start) if start else None, int(stop) if stop else None)
    except ValueError as exc:
        raise XirvioError(
            f'frame range {text!r}: expected START:STOP such as 0:100 or 50: (STOP exclusive)'
        ) from exc


def _add_kitti2bag(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'kitti2bag',
        help='convert KITTI (raw, odometry or synth) to a ROS 2 Jazzy bag',
        description='Convert a KITTI raw drive, an odometry sequence or a synthetic sequence to '
        'a rosbag2 (Jazzy) with images, camera info, IMU, ground truth and static TF.',
    )
    p.add_argument(
        'source',
        type=Path,
        help='raw drive folder (DATE_drive_NNNN_sync), odometry root or sequences/XX folder',
    )
    p.add_argument('-o', '--out', type=Path, required=True, help='bag folder to create')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='default mcap')
    p.add_argument('--compress', action='store_true', help='zstd chunk compression (mcap)')
    p.add_argument(
        '--camera',
        type=int,
        choices=range(4),
        help='KITTI camera: 0, 1 gray; 2, 3 colour (default 2 if present, else 0)',
    )
    p.add_argument('--resize', metavar='HxW', help='downscale images, e.g. 256x512')
    p.add_argument('--frames', metavar='START:STOP', help='frame range, Python slice (e.g. 0:100)')
    p.add_argument('--sequence', help='odometry sequence when the root holds several')
    p.add_argument(
        '--raw-root', type=Path, help='KITTI raw root: odometry stamps and OXTS from the raw drive'
    )
    p.add_argument('--imu-calib', type=Path, help="an odometry sequence's calib_imu_to_velo.txt")
    p.add_argument(
        '--start',
        help="UTC start of an odometry times.txt, 'YYYY-MM-DD HH:MM:SS[.f]' "
        '(default 2011-09-26 12:00:00)',
    )
    p.add_argument('--overwrite', action='store_true', help='replace an existing bag')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_kitti2bag)


def _run_kitti2bag(args: argparse.Namespace) -> int:
    from xirvio_ros.bag.kitti2bag import BagOptions, convert
    from xirvio_ros.bag.sources import open_source, select_frames
    from xirvio_ros.kitti.timestamps import parse_utc_stamp

    options = BagOptions(
        storage=args.storage,
        compress=args.compress,
        resize_hw=parse_size(args.resize) if args.resize else None,
    )
    options.check()
    first, stop = parse_frame_range(args.frames) if args.frames else (None, None)
    source = open_source(
        args.source,
        camera=args.camera,
        sequence=args.sequence,
        raw_root=args.raw_root,
        imu_calib=args.imu_calib,
        start_ns=parse_utc_stamp(args.start) if args.start else None,
    )
    source = select_frames(source, first, stop)
    summary = convert(source, args.out, options, args.overwrite, progress=not args.quiet)
    print('\n'.join(summary.lines()))
    return 0


def _add_model_info(sub: argparse._SubParsersAction) -> None:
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


def _add_train(sub: argparse._SubParsersAction) -> None:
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
        type=float,
        default=20.0,
        help="weight of the critic's ranking of each window's iterations by their error (0: off)",
    )
    p.add_argument(
        '--pose-bias', type=float, default=0.0, help='weight of the batch-mean pose error (0: off)'
    )
    p.add_argument(
        '--critic-stage',
        type=int,
        default=0,
        help='critic-only steps on the frozen generator (eval mode) after training (0: none)',
    )
    p.add_argument(
        '--critic-stage-lr',
        type=float,
        default=1e-3,
        help="the critic stage's first learning rate (falls linearly to 0 over the stage)",
    )
    p.add_argument('--flow', choices=('dis', 'raft_small'), default='dis', help='flow backend')
    p.add_argument('--dis-preset', default='medium', help='ultrafast, fast or medium')
    p.add_argument('--flow-size', default='64x128', help='flow grid fed to the ResNet')
    p.add_argument('--out', type=Path, required=True, help='run folder (ckpt.pt, log.csv)')
    p.add_argument('--iterations', type=int, default=16, help='I (default 16)')
    p.add_argument('--batch', type=int, default=64, help='global batch (default 64)')
    p.add_argument('--lr', type=float, default=1e-4)
    p.add_argument('--dropout', type=float, help="override the variant's dropout")
    p.add_argument('--epochs', type=int, default=10)
    p.add_argument('--max-steps', type=int, help='stop after this many steps')
    p.add_argument('--minutes', type=float, help='stop after this much wall time')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--checkpoint-every', type=int, default=100, help='steps between checkpoints')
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


def _add_export(sub: argparse._SubParsersAction) -> None:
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


def _add_eval(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument('--iterations', type=int, help='I at inference (default: as trained)')
    p.add_argument('--repeats', type=int, default=3, help='Monte-Carlo repeats (default 3)')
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
        from xirvio_ros.export import load_exported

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
    from xirvio_ros.metrics import score_files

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


def _add_replay(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'replay',
        help='replay a bag through the node runtime (no ROS) and score it',
        description='Read BAG in stamp order through the same runtime as vio_node, write '
        '/xirvio/odom, /xirvio/policy_weights and /tf to a new bag, and print t_rel/r_rel '
        "against the bag's ground truth.",
    )
    p.add_argument('bag', type=Path, help='a rosbag2 folder (e.g. from xirvio kitti2bag)')
    p.add_argument('--model', type=Path, required=True, help='an exported .ts model')
    p.add_argument('-o', '--out', type=Path, help='output bag folder')
    p.add_argument('--iterations', type=int, help='I (default: as trained)')
    p.add_argument('--samples', type=int, default=1, help='Monte-Carlo samples per frame')
    p.add_argument('--device', default='auto', help='auto, cpu or cuda')
    p.add_argument('--image-topic', help='default: the one sensor_msgs/Image topic')
    p.add_argument('--imu-topic', help='default: the one sensor_msgs/Imu topic')
    p.add_argument(
        '--gt-topic',
        default='/kitti/ground_truth/odom',
        help="ground truth (nav_msgs/Odometry or a pose topic; default: kitti2bag's)",
    )
    p.add_argument(
        '--extrinsic', type=float, nargs=7, metavar=('X', 'Y', 'Z', 'QX', 'QY', 'QZ', 'QW'),
        help='camera pose in base_link (default: from /tf_static, else identity)',
    )  # fmt: skip
    p.add_argument(
        '--imu-extrinsic', type=float, nargs=7, metavar=('X', 'Y', 'Z', 'QX', 'QY', 'QZ', 'QW'),
        help='IMU pose in base_link; its rotation turns the samples into x forward, y left, '
        'z up (default: from /tf_static, else identity)',
    )  # fmt: skip
    p.add_argument(
        '--plots', type=Path, default=Path('replay_plots'), help='plots folder (replay_plots)'
    )
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    p.add_argument(
        '--seed',
        type=int,
        default=0,
        help='noise seed, as vio_node -p seed:=N (default 0; -1: random), so both agree',
    )
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_replay)


def _run_replay(args: argparse.Namespace) -> int:
    from xirvio_ros.bag.replay import pose_from_list, replay
    from xirvio_ros.plots import plot_replay

    imu_pose = None if args.imu_extrinsic is None else pose_from_list(args.imu_extrinsic)
    summary = replay(
        args.bag,
        args.model,
        args.out,
        iterations=args.iterations,
        samples=args.samples,
        device=args.device,
        image_topic=args.image_topic,
        imu_topic=args.imu_topic,
        truth_topic=args.gt_topic,
        t_base_cam=None if args.extrinsic is None else pose_from_list(args.extrinsic),
        r_base_imu=None if imu_pose is None else imu_pose[:3, :3],
        overwrite=args.overwrite,
        progress=not args.quiet,
        seed=None if args.seed < 0 else args.seed,
    )
    print('\n'.join(summary.lines()))
    if args.plots is not None and summary.estimates and summary.truth:
        args.plots.mkdir(parents=True, exist_ok=True)
        plot_replay(args.plots, summary)
        print(f'  plots in {args.plots}')
    return 0


def _add_play(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'play',
        help='publish a bag through rclpy (for machines without ros2 bag play)',
        description="Publish BAG over DDS as the recorded CDR bytes, with each topic's recorded "
        'QoS and timing. Needs rclpy (a Jazzy install or pip install -r requirements-ros.txt).',
    )
    p.add_argument('bag', type=Path, help='a rosbag2 folder (mcap or sqlite3)')
    p.add_argument('--rate', type=float, default=1.0, help='speed factor in [0.01, 1000] (1.0)')
    p.add_argument('--clock', action='store_true', help='publish /clock (for use_sim_time)')
    p.add_argument('--loop', action='store_true', help='play again from the start until stopped')
    p.add_argument('--topics', nargs='+', default=[], help='play only these topics')
    p.add_argument(
        '--wait-for-subscribers',
        type=int,
        default=0,
        metavar='N',
        help='start once the played topics together have N matched subscriptions '
        '(vio_node counts 2: image and imu)',
    )
    p.add_argument(
        '--wait-timeout', type=float, default=30.0, help='seconds to wait for them (30)'
    )
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_play)


def _run_play(args: argparse.Namespace) -> int:
    from xirvio_ros.play import PlayOptions, require_rclpy, run

    options = PlayOptions(
        rate=args.rate,
        clock=args.clock,
        loop=args.loop,
        topics=tuple(args.topics),
        wait_for_subscribers=args.wait_for_subscribers,
        wait_timeout_s=args.wait_timeout,
        progress=not args.quiet,
    )
    require_rclpy('xirvio play')
    return run(args.bag, options)


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'demo',
        help='synthesise, convert, train, export and replay, end to end (a few minutes)',
    )
    p.add_argument('--out', type=Path, default=Path('demo_out'), help='data, run and plots')
    p.add_argument('--minutes', type=float, default=3.0, help='training wall time (default 3)')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.set_defaults(func=_run_demo)


def _run_demo(args: argparse.Namespace) -> int:
    from xirvio_ros.demo import DemoConfig, run_demo

    cfg = DemoConfig(out=args.out, train_minutes=args.minutes, progress=not args.quiet)
    print('\n'.join(run_demo(cfg)))
    return 0


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('bench', help='benchmarks that print measured rates')
    p.add_argument(
        'what',
        choices=('synth', 'convert', 'learn', 'runtime'),
        help='synth: render-and-write rate on one core; convert: kitti2bag rate beside the '
        'rate of only decoding the same images; learn: train on the synthetic world along the '
        'KITTI trajectories and evaluate on 05, 07, 10',
    )
    p.add_argument('--frames', type=int, default=50, help='frames to time (default 50)')
    p.add_argument('--size', default='256x512', help='image size HxW (default 256x512)')
    p.add_argument(
        '--source',
        type=Path,
        help='convert: a KITTI source (default: a synthetic raw drive of --frames at --size)',
    )
    p.add_argument(
        '--repeats', type=int, default=3, help='convert: best of this many; learn: MC repeats'
    )
    p.add_argument(
        '--kitti', type=Path, help='learn: folder with poses/XX.txt and imus/XX.mat (real KITTI)'
    )
    p.add_argument('--out', type=Path, default=Path('runs/learn'), help='learn: output folder')
    p.add_argument('--minutes', type=float, default=30.0, help='learn: training wall time')
    p.add_argument('--lr', type=float, default=1e-3, help='learn: learning rate')
    p.add_argument('--variant', default='s', help='runtime: model variant (default s)')
    p.set_defaults(func=_run_bench)


def _run_bench(args: argparse.Namespace) -> int:
    if args.what == 'convert':
        return _run_bench_convert(args)
    if args.what == 'runtime':
        from xirvio_ros.runtime.bench import bench_backend, lines

        variant = args.variant
        results = [
            bench_backend(b, variant, (1, 4, 16), args.frames, args.repeats)
            for b in ('dis', 'raft_small')
        ]
        print('\n'.join(lines(results, variant)))
        return 0
    if args.what == 'learn':
        from xirvio_ros.train.learnbench import run_learning_benchmark

        if args.kitti is None:
            raise XirvioError('bench learn needs --kitti DIR with poses/XX.txt and imus/XX.mat')
        lines = run_learning_benchmark(args.kitti, args.out, args.minutes, args.lr, args.repeats)
        print('\n'.join(lines))
        return 0
    return _run_bench_synth(args)


def _run_bench_convert(args: argparse.Namespace) -> int:
    from xirvio_ros.bag.bench import bench_convert
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    if args.source is not None:
        print('\n'.join(bench_convert(args.source, args.repeats).lines()))
        return 0
    height, width = parse_size(args.size)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = SynthConfig(frames=args.frames, height=height, width=width, layout='raw')
        synthesize(cfg, Path(tmp) / 'raw', progress=False)
        drive = Path(tmp) / 'raw' / cfg.date / f'{cfg.date}_drive_{cfg.drive}_sync'
        print(f'source: a synthetic raw drive ({args.frames} colour frames at {args.size})')
        print('\n'.join(bench_convert(drive, args.repeats).lines()))
    return 0


def _run_bench_synth(args: argparse.Namespace) -> int:
    import cv2
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    pinned = hasattr(os, 'sched_setaffinity')
    cores = os.sched_getaffinity(0) if pinned else set()
    threads = cv2.getNumThreads()
    height, width = parse_size(args.size)
    try:
        if pinned:
            os.sched_setaffinity(0, {min(cores)})
        cv2.setNumThreads(1)
        with tempfile.TemporaryDirectory() as tmp:
            began = time.perf_counter()
            cfg = SynthConfig(frames=args.frames, height=height, width=width)
            summary = synthesize(cfg, Path(tmp) / 'seq', progress=False)
            total = time.perf_counter() - began
    finally:
        if pinned:
            os.sched_setaffinity(0, cores)
        cv2.setNumThreads(threads)
    print(
        f'bench synth: {args.frames} frames at {height}x{width} on one core: '
        f'{args.frames / total:.1f} frames/s (world build, render, PNG write, IMU; '
        f'{summary.walls} walls)'
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the ``xirvio`` argument parser."""
    parser = cliargs.Parser(prog='xirvio', description='XIRVIO visual-inertial odometry tools')
    parser.add_argument('--version', action='version', version=f'xirvio {__version__}')
    sub = parser.add_subparsers(dest='command', required=True)
    _add_synth(sub)
    _add_kitti2bag(sub)
    _add_model_info(sub)
    _add_train(sub)
    _add_export(sub)
    _add_eval(sub)
    _add_replay(sub)
    _add_play(sub)
    _add_demo(sub)
    _add_bench(sub)
    cliargs.apply_limits(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``xirvio``; returns the exit status (see :func:`xirvio_ros.cliargs.run`)."""
    return cliargs.main(build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())
