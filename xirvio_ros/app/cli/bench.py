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

"""``xirvio bench``: benchmarks that print measured rates (convert, runtime, synth, learn)."""

from __future__ import annotations

import argparse
from pathlib import Path

from xirvio_ros.app.cli.args import parse_size
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.options import (
    IMAGE_SIZE,
    integers,
    LEARNING_RATE,
    positive,
    REPEATS,
    UniqueList,
)
from xirvio_ros.model.config import VARIANTS


def add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('bench', help='benchmarks that print measured rates')
    p.add_argument(
        'what',
        choices=('synth', 'convert', 'learn', 'runtime'),
        help='synth: render-and-write rate on one core; convert: kitti2bag rate beside the '
        'rate of only decoding the same images; learn: train on the synthetic world along the '
        'KITTI trajectories and evaluate on 05, 07, 10; runtime: per-frame flow, encoding and '
        'inference time of a model at its own image size',
    )
    p.add_argument(
        '--frames',
        type=integers(2, 1000),
        default=50,
        help='synth, convert: frames to time (default 50)',
    )
    p.add_argument(
        '--size',
        type=IMAGE_SIZE,
        default='256x512',
        help='synth, convert: image size HxW (default 256x512)',
    )
    p.add_argument(
        '--source',
        type=Path,
        help='convert: a KITTI source (default: a synthetic raw drive of --frames at --size)',
    )
    p.add_argument(
        '--repeats',
        type=REPEATS,
        default=3,
        help='convert, runtime: best of this many; learn: Monte-Carlo repeats (the paper: 10; '
        "3 fit the benchmark's time)",
    )
    p.add_argument(
        '--kitti', type=Path, help='learn: folder with poses/XX.txt and imus/XX.mat (real KITTI)'
    )
    p.add_argument('--out', type=Path, default=Path('runs/learn'), help='learn: output folder')
    p.add_argument(
        '--real',
        type=Path,
        help='learn: an odometry-layout root with real KITTI 00 frames (../shared/data/kitti/'
        'real): its first 160 frames are mixed into training (three times), the rest held out',
    )
    p.add_argument(
        '--minutes', type=positive(100_000.0), default=30.0, help='learn: training wall time'
    )
    p.add_argument(
        '--lr',
        type=LEARNING_RATE,
        help="learn: learning rate (default: the xirvio_ros recipe's, 1e-3)",
    )
    p.add_argument(
        '--variant',
        nargs='+',
        action=UniqueList,
        choices=VARIANTS,
        default=['s'],
        help='runtime: model variants, each reported in turn (default s)',
    )
    p.add_argument(
        '--backends',
        nargs='+',
        action=UniqueList,
        choices=('dis', 'raft_small'),
        default=['dis', 'raft_small'],
        help='runtime: flow backends (default both; the bound is reported with dis)',
    )
    p.set_defaults(func=_run_bench)


def _run_bench(args: argparse.Namespace) -> int:
    if args.what == 'convert':
        return _run_bench_convert(args)
    if args.what == 'runtime':
        from xirvio_ros.app.bench.runtime import bench_backend, bench_warp, lines, warp_lines
        from xirvio_ros.learning.train.config import TrainConfig

        for variant in args.variant:
            results = [
                bench_backend(b, variant, (1, 4, 16), args.frames, args.repeats)
                for b in args.backends
            ]
            print('\n'.join(lines(results, variant)), flush=True)
        view_hw = TrainConfig.view_hw or (128, 256)  # the recipe's canonical view
        print('\n'.join(warp_lines(bench_warp(view_hw, args.repeats), view_hw)), flush=True)
        return 0
    if args.what == 'learn':
        from xirvio_ros.app.bench.learn import run_learning_benchmark

        if args.kitti is None:
            raise XirvioError('bench learn needs --kitti DIR with poses/XX.txt and imus/XX.mat')
        report = run_learning_benchmark(
            args.kitti, args.out, args.minutes, args.lr, args.repeats, real=args.real
        )
        print('\n'.join(report))
        return 0
    return _run_bench_synth(args)


def _run_bench_convert(args: argparse.Namespace) -> int:
    from xirvio_ros.app.bench.convert import bench_convert, bench_convert_synthetic

    if args.source is not None:
        result = bench_convert(args.source, args.repeats)
    else:
        result = bench_convert_synthetic(args.frames, parse_size(args.size), args.repeats)
    print('\n'.join(result.lines()))
    return 0


def _run_bench_synth(args: argparse.Namespace) -> int:
    from xirvio_ros.app.bench.synth import bench_synth

    print('\n'.join(bench_synth(args.frames, parse_size(args.size)).lines()))
    return 0
