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
import os
from pathlib import Path
import tempfile
import time

from xirvio_ros.cli.args import parse_size
from xirvio_ros.errors import XirvioError
from xirvio_ros.options import IMAGE_SIZE, integers, positive


def add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser('bench', help='benchmarks that print measured rates')
    p.add_argument(
        'what',
        choices=('synth', 'convert', 'learn', 'runtime'),
        help='synth: render-and-write rate on one core; convert: kitti2bag rate beside the '
        'rate of only decoding the same images; learn: train on the synthetic world along the '
        'KITTI trajectories and evaluate on 05, 07, 10',
    )
    p.add_argument(
        '--frames', type=integers(2, 1000), default=50, help='frames to time (default 50)'
    )
    p.add_argument(
        '--size', type=IMAGE_SIZE, default='256x512', help='image size HxW (default 256x512)'
    )
    p.add_argument(
        '--source',
        type=Path,
        help='convert: a KITTI source (default: a synthetic raw drive of --frames at --size)',
    )
    p.add_argument(
        '--repeats',
        type=integers(1, 100),
        default=3,
        help='convert: best of this many; learn: Monte-Carlo repeats (the paper: 10; 3 fit '
        "the benchmark's time)",
    )
    p.add_argument(
        '--kitti', type=Path, help='learn: folder with poses/XX.txt and imus/XX.mat (real KITTI)'
    )
    p.add_argument('--out', type=Path, default=Path('runs/learn'), help='learn: output folder')
    p.add_argument(
        '--minutes', type=positive(100_000.0), default=30.0, help='learn: training wall time'
    )
    p.add_argument(
        '--lr',
        type=positive(1.0),
        help="learn: learning rate (default: the xirvio_ros recipe's, 1e-3)",
    )
    p.add_argument('--variant', default='s', help='runtime: model variant (default s)')
    p.set_defaults(func=_run_bench)


def _run_bench(args: argparse.Namespace) -> int:
    if args.what == 'convert':
        return _run_bench_convert(args)
    if args.what == 'runtime':
        from xirvio_ros.bench.runtime import bench_backend, lines

        variant = args.variant
        results = [
            bench_backend(b, variant, (1, 4, 16), args.frames, args.repeats)
            for b in ('dis', 'raft_small')
        ]
        print('\n'.join(lines(results, variant)))
        return 0
    if args.what == 'learn':
        from xirvio_ros.bench.learn import run_learning_benchmark

        if args.kitti is None:
            raise XirvioError('bench learn needs --kitti DIR with poses/XX.txt and imus/XX.mat')
        lines = run_learning_benchmark(args.kitti, args.out, args.minutes, args.lr, args.repeats)
        print('\n'.join(lines))
        return 0
    return _run_bench_synth(args)


def _run_bench_convert(args: argparse.Namespace) -> int:
    from xirvio_ros.bench.convert import bench_convert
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
