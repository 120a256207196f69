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
Lower-precision weights: dynamic int8 and bfloat16 against float32, speed and accuracy.

    .venv/bin/python experiments/perf/precision.py --model models/xirvio_synth.ts \
        --data runs/learn/data/test/05 runs/learn/data/test/07 runs/learn/data/test/10 \
        --cache runs/learn/flows

The three forms of one network, as an export would write them:

- ``float32``: the network as it is;
- ``int8``: ``torch.ao.quantization.quantize_dynamic`` of every ``nn.Linear`` of G_T and the
  critic (int8 weights, activations quantized on the fly; the attention's own projections are
  parameters of ``nn.MultiheadAttention``, which it leaves in float32);
- ``bfloat16``: the whole network in bfloat16, inputs cast to it and outputs back.

Speed: each form scripted and frozen as the runtime freezes it, ``infer`` of one window at
I = 1 and 16, median of ``--repeats``, for XIRVIO-S (random weights: the time does not depend on
them) and the shipped model; the forms alternate, so that the ratios hold under load.
Accuracy: t_rel and r_rel on the sequences with the shipped model's weights, every window at
I = 16, noise seeds 0, 1, ... (the same noise for every form), critic-selected.
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path
import sys
import time
from typing import Any
import warnings

from eval_args import add_eval_args
import numpy as np
import torch
from torch import nn, Tensor
from xirvio_ros.core.metrics import evaluate
from xirvio_ros.learning.evaluate import load_eval_items, load_model, step_owner, trajectory
from xirvio_ros.model.config import preset, XirvioConfig
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.infer import infer_windows
from xirvio_ros.modelfile.load import load_exported


class Bf16:
    """A network in bfloat16 behind float32 inputs and outputs (evaluation's methods)."""

    def __init__(self, model: Xirvio) -> None:
        self.model = model.to(torch.bfloat16)
        self.steps = model.steps
        self.critic = _Bf16Critic(self.model)

    def noise(self, batch: int, device: torch.device) -> Tensor:
        return self.model.noise(batch, device)

    def encode_flow(self, flow: Tensor) -> Tensor:
        return self.model.encode_flow(flow.to(torch.bfloat16)).float()

    def generate(
        self, visual: Tensor, imu: Tensor, iterations: int, z: Tensor
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        out = self.model.generate(
            visual.to(torch.bfloat16), imu.to(torch.bfloat16), iterations, z.to(torch.bfloat16)
        )
        return out[0].float(), out[1].float(), out[2], out[3]


class _Bf16Critic:
    """``score_iterations`` of a bfloat16 network on float32 poses (evaluation's path)."""

    def __init__(self, model: Xirvio) -> None:
        self.model = model

    def score_iterations(self, poses: Tensor, encodings: Tensor, cond: Tensor) -> Tensor:
        return self.model.critic.score_iterations(
            poses.to(torch.bfloat16), encodings, cond
        ).float()


def int8(model: Xirvio) -> Xirvio:
    """Return a copy with G_T's and the critic's ``nn.Linear`` layers dynamic-int8."""
    q = copy.deepcopy(model).eval()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        q.transformer = torch.ao.quantization.quantize_dynamic(
            q.transformer, {nn.Linear}, dtype=torch.qint8
        )
        q.critic = torch.ao.quantization.quantize_dynamic(q.critic, {nn.Linear}, dtype=torch.qint8)
    return q


def forms(model: Xirvio) -> dict[str, Any]:
    """Return the three forms of ``model`` (module doc)."""
    return {
        'float32': model,
        'int8': int8(model),
        'bfloat16': Bf16(copy.deepcopy(model)),
    }


def frozen(module: nn.Module) -> Any:
    """Scripted and frozen, as the runtime's ``Engine`` freezes a loaded file."""
    return torch.jit.freeze(torch.jit.script(module.eval()), preserved_attrs=['infer'])


def speed(model: Xirvio, repeats: int) -> dict[str, dict[int, float]]:
    """Median ms of ``infer`` of one window at I = 1 and 16 for each form (alternating)."""
    half = copy.deepcopy(model).to(torch.bfloat16)
    mods = {'float32': frozen(model), 'int8': frozen(int8(model)), 'bfloat16': frozen(half)}
    vis = torch.randn(1, model.steps, model.feature_width)
    imu = torch.zeros(1, model.steps, model.imu_samples, 6)
    imu[..., 2] = 9.81
    inputs = dict.fromkeys(mods, (vis, imu))
    inputs['bfloat16'] = (vis.to(torch.bfloat16), imu.to(torch.bfloat16))
    out: dict[str, dict[int, list[float]]] = {n: {1: [], 16: []} for n in mods}
    with torch.no_grad():
        for name, m in mods.items():
            for _ in range(3):
                m.infer(*inputs[name], 16, 1)
        for _ in range(repeats):
            for name, m in mods.items():
                for count in (1, 16):
                    t0 = time.perf_counter()
                    m.infer(*inputs[name], count, 1)
                    out[name][count].append(1e3 * (time.perf_counter() - t0))
    return {n: {c: float(np.median(v)) for c, v in d.items()} for n, d in out.items()}


def accuracy(model: Xirvio, items: list, repeats: int) -> dict[str, list[tuple[float, float]]]:
    """``(t_rel, r_rel)`` per sequence (mean over the seeds) for each form."""
    out: dict[str, list[tuple[float, float]]] = {}
    for name, form in forms(model).items():
        rows = []
        for _, seq, _ in items:
            with torch.no_grad():
                visual = form.encode_flow(torch.from_numpy(seq.flows.astype(np.float32)))
            imu = torch.from_numpy(np.ascontiguousarray(seq.imu))
            vals = []
            for seed in range(repeats):
                torch.manual_seed(seed)
                draws = infer_windows(form, visual, imu, 3, 16, every_iteration=True)
                poses, scores = draws.iteration_poses[:, 0], draws.scores[:, 0]
                owner, index = step_owner(poses.shape[0], poses.shape[2])
                picked = scores.argmax(axis=1)
                rel = poses[owner, picked[owner], index]
                gt = seq.poses[: owner.size + 1]
                m = evaluate(gt, trajectory(rel.astype(np.float32), gt[0]))
                vals.append((m.t_rel, m.r_rel))
            rows.append(tuple(np.mean(vals, axis=0)))
        out[name] = rows
    return out


def shipped(path: Path) -> Xirvio:
    """Return the eager network with the weights of the exported ``path``."""
    module, meta = load_exported(path)
    model = Xirvio(XirvioConfig.from_dict(meta['config'])).eval()
    model.load_state_dict(module.model.state_dict())
    return model


def main() -> int:
    """Print the speed and accuracy tables (module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    add_eval_args(parser)
    parser.add_argument('--repeats', type=int, default=3, help='noise seeds of the accuracy')
    parser.add_argument('--timed', type=int, default=20, help='timed calls of each form')
    parser.add_argument('--threads', type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ours = shipped(args.model)
    torch.manual_seed(0)
    print(f'speed: median ms of infer of one window, {args.threads} threads, frozen')
    for label, model in (('XIRVIO-S (random)', Xirvio(preset('s')).eval()), ('shipped', ours)):
        res = speed(model, args.timed)
        base = res['float32']
        for name, r in res.items():
            print(
                f'  {label:<18} {name:<9} I=1 {r[1]:7.2f} ms ({r[1] / base[1]:.2f}x)   '
                f'I=16 {r[16]:7.2f} ms ({r[16] / base[16]:.2f}x)'
            )
    items = load_eval_items(load_model(args.model), args.data, args.seqs, args.cache, False)
    acc = accuracy(ours, items, args.repeats)
    names = [n for n, _, _ in items]
    print(f'accuracy: shipped weights, I = 16, {args.repeats} noise seeds, t_rel [%] / r_rel')
    base = np.mean(acc['float32'], axis=0)
    for name, rows in acc.items():
        mean = np.mean(rows, axis=0)
        cells = '   '.join(f'{n} {t:.2f} / {r:.2f}' for n, (t, r) in zip(names, rows, strict=True))
        print(
            f'  {name:<9} {cells}   mean {mean[0]:.2f} / {mean[1]:.2f} '
            f'({100 * (mean[0] / base[0] - 1):+.1f} % / {100 * (mean[1] / base[1] - 1):+.1f} %)'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
