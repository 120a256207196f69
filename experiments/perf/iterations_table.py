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

r"""
Fixed iteration counts against adaptive iterations: t_rel, r_rel and ms a frame.

    .venv/bin/python experiments/perf/iterations_table.py --model models/xirvio_synth.ts \
        --data runs/learn/data/test/05 runs/learn/data/test/07 runs/learn/data/test/10 \
        --cache runs/learn/flows

Accuracy: for each sequence (``xirvio bench learn``'s held-out 05, 07, 10, flows from the
cache) and each repeat (noise seeds 0, 1, ...), one run of every window at the cap (16) keeps
the poses and critic scores of every iteration (:func:`xirvio_ros.modelfile.infer.infer_windows`).
The refinement is causal and its noise is drawn once a call, so the run at I = k and the
adaptive run are prefixes of it: fixed I = k selects the critic's best of the first k
iterations, adaptive the best of the iterations its rule runs (:class:`Adaptive`, the rule of
``infer_adaptive``; ``test/model/test_xirvio.py`` holds that the model's own adaptive run
stops at the same iteration with the same scores). Every mode is so scored on the same noise.
Trajectories are built as the runtime builds them and scored with the KITTI metrics.

Time: the runtime's inference of a window (``Engine.infer``: the frozen exported model, one
window, one draw), median over ``--timed`` windows of the first sequence for each mode (the
modes in turn on each window, so that a change of load touches them alike); and
the flow and encoding of a frame (DIS and ``encode_flow``, median over the same frames), so
that a frame costs their sum. A file exported before adaptive iterations is exported again
first (the same weights: :func:`xirvio_ros.learning.export.export_model_file`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import tempfile
import time
from typing import Any

from eval_args import add_eval_args
import numpy as np
import torch
from xirvio_ros.core.metrics import evaluate
from xirvio_ros.core.options import Adaptive
from xirvio_ros.learning.evaluate import (
    load_eval_items,
    load_model,
    step_owner,
    trajectory,
)
from xirvio_ros.learning.export import export_model_file
from xirvio_ros.modelfile.infer import has_adaptive, infer_windows
from xirvio_ros.modelfile.load import load_exported
from xirvio_ros.runtime.engine import Engine


def stop_after(scores: np.ndarray, adaptive: Adaptive) -> int:
    """Return the iterations the adaptive rule runs on one row of every iteration's scores."""
    reference, since = scores[0], 0
    for i in range(1, scores.size):
        if scores[i] > reference + adaptive.threshold:
            reference, since = scores[i], 0
        else:
            since += 1
        if since >= adaptive.patience:
            return i + 1
    return int(scores.size)


def choices(scores: np.ndarray, mode: int | Adaptive) -> tuple[np.ndarray, np.ndarray]:
    """Return each window's selected iteration and the iterations run ``[W]``, ``[W]``."""
    if isinstance(mode, int):
        runs = np.full(scores.shape[0], mode)
    else:
        runs = np.array([stop_after(row, mode) for row in scores])
    picked = np.array([int(np.argmax(row[:n])) for row, n in zip(scores, runs, strict=True)])
    return picked, runs


def score(poses: np.ndarray, picked: np.ndarray, seq: Any) -> tuple[float, float]:
    """t_rel [%] and r_rel [deg/100 m] of the windows' ``picked`` iterations (as the runtime)."""
    w_count, steps = poses.shape[0], poses.shape[2]
    owner, index = step_owner(w_count, steps)
    rel = poses[owner, picked[owner], index]  # [N-1, 6]
    gt = seq.poses[: owner.size + 1]
    m = evaluate(gt, trajectory(rel, gt[0]))
    return m.t_rel, m.r_rel


def timing(
    engine: Engine, seq: Any, images: list[Path], modes: list, windows: int
) -> tuple[dict, float]:
    """Median ms of one window's inference per mode, and of a frame's flow and encoding."""
    import cv2

    flows = torch.from_numpy(seq.flows[: windows + 3].astype(np.float32))
    with torch.no_grad():
        enc = engine.module.encode_flow(flows)  # [N, N_C]
    imu = seq.imu
    ms: dict[str, list[float]] = {label(m): [] for m in modes}
    for w in range(windows):  # the modes in turn on each window: a change of load hits all
        for mode in modes:
            adaptive = mode if isinstance(mode, Adaptive) else None
            cap = 16 if adaptive is not None else mode
            t0 = time.perf_counter()
            window = slice(w, w + 3)
            engine.infer(enc[window], imu[window], cap, 1, adaptive)
            ms[label(mode)].append(1e3 * (time.perf_counter() - t0))
    out = {key: float(np.median(v)) for key, v in ms.items()}
    frames = [cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in images[:51]]
    pair = []
    for a, b in zip(frames[:-1], frames[1:], strict=True):
        t0 = time.perf_counter()
        engine.encode_pair(a, b)  # DIS and encode_flow, as the runtime runs them
        pair.append(1e3 * (time.perf_counter() - t0))
    return out, float(np.median(pair))


def label(mode: int | Adaptive) -> str:
    """Return the table's name of a mode."""
    return f'I = {mode}' if isinstance(mode, int) else f'adaptive ({mode.describe()}), cap 16'


def main() -> int:
    """Print the table (module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    add_eval_args(parser)
    parser.add_argument('--counts', type=int, nargs='+', default=[1, 2, 4, 8, 16])
    parser.add_argument(
        '--adaptive', nargs='+', default=['0:2'], help='THRESHOLD:PATIENCE settings to score'
    )
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--timed', type=int, default=300, help='windows timed a mode')
    parser.add_argument('--threads', type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings = [Adaptive(float(t), int(k)) for t, k in (a.split(':') for a in args.adaptive)]
    modes: list = [*args.counts, *settings]
    with tempfile.TemporaryDirectory() as tmp:
        path = args.model
        module, _ = load_exported(path)
        if not has_adaptive(module):
            path = Path(tmp) / 'again.ts'
            export_model_file(args.model, path)
            print(f'{args.model} has no infer_adaptive: exported again (same weights) to time it')
        model = load_model(path)
        items = load_eval_items(model, args.data, args.seqs, args.cache, progress=False)
        rows: dict[str, dict[str, list[tuple[float, float]]]] = {label(m): {} for m in modes}
        runs: dict[str, list[np.ndarray]] = {label(m): [] for m in modes}
        for name, seq, _ in items:
            with torch.no_grad():
                visual = model.network.encode_flow(torch.from_numpy(seq.flows.astype(np.float32)))
            imu = torch.from_numpy(np.ascontiguousarray(seq.imu))
            for repeat in range(args.repeats):
                torch.manual_seed(repeat)
                draws = infer_windows(model.network, visual, imu, 3, 16, every_iteration=True)
                poses, scores = draws.iteration_poses[:, 0], draws.scores[:, 0]
                for mode in modes:
                    picked, ran = choices(scores, mode)
                    rows[label(mode)].setdefault(name, []).append(score(poses, picked, seq))
                    runs[label(mode)].append(ran)
        engine = Engine(path, 'cpu')
        name, seq, root = items[0]
        images = sorted((root / 'sequences' / seq.sequence / 'image_2').glob('*.png'))
        ms, flow_ms = timing(engine, seq, images, modes, args.timed)
    names = [name for name, _, _ in items]
    head = '| mode | iterations (mean) | ' + ' | '.join(f'{n} t_rel / r_rel' for n in names)
    print(f'{head} | mean t_rel / r_rel | ms a frame (inference + flow and encoding) |')
    print('|' + ' --- |' * (len(names) + 4))
    for mode in modes:
        key = label(mode)
        cells, means = [], []
        for n in names:
            vals = np.array(rows[key][n])  # [repeats, 2]
            means.append(vals.mean(axis=0))
            cells.append(f'{vals[:, 0].mean():.2f} / {vals[:, 1].mean():.2f}')
        t, r = np.mean(means, axis=0)
        used = np.concatenate(runs[key]).mean()
        print(
            f'| {key} | {used:.2f} | ' + ' | '.join(cells) + f' | {t:.2f} / {r:.2f} | '
            f'{ms[key]:.2f} + {flow_ms:.2f} |'
        )
    print(
        f'({args.repeats} noise seeds; {args.threads} torch threads; inference ms: median of '
        f'{args.timed} windows of {names[0]}, the runtime frozen model, one draw; flow and '
        f'encoding: DIS and encode_flow on 50 frame pairs of {names[0]} at their size)'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
