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
What the policy weights show: per degradation kind, and against speed and turn rate.

On the synthetic 07 with degradations (``xirvio bench learn``'s ``test_degraded/07``): the mean
weight of each modality on the steps each kind of degradation touches, against the clean steps.
Along the clean 07: the three weights against speed and turn rate (binned means), the kind of
plot of the paper's figure 7, written to ``--plot``.

    python experiments/weights.py runs/learn6/run/ckpt.pt --data runs/learn6/data
        --cache runs/learn6/flows --plot experiments/figures/weights_07.png   (one line)
"""

import argparse
from pathlib import Path

import numpy as np
from xirvio_ros.core.names import MODALITIES
from xirvio_ros.learning.evaluate import evaluate_sequence, load_model
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.windows import load_sequence
from xirvio_ros.synth.degrade import read_sidecar, SIDECAR


def _weights(model, root: Path, cache: Path):
    settings = FlowSettings.of_model(model.config, model.flow_preset)
    seq = load_sequence(root, '07', settings, cache_dir=cache, progress=False)
    result = evaluate_sequence(
        model.network, seq, int(model.config['iterations']), seed=0
    )  # fmt: skip
    return seq, result.weights_per_step  # [N-1, C]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('checkpoint', type=Path)
    parser.add_argument('--data', type=Path, required=True, help="bench learn's data folder")
    parser.add_argument('--cache', type=Path, required=True)
    parser.add_argument('--plot', type=Path, help='PNG of the weights against speed and turn')
    args = parser.parse_args()
    model = load_model(args.checkpoint)
    root = args.data / 'test_degraded' / '07'
    seq, w = _weights(model, root, args.cache)
    degs, _ = read_sidecar(root / 'sequences' / '07' / SIDECAR)
    touched = np.zeros(w.shape[0], dtype=bool)
    rows = []
    for kind in sorted({d.kind for d in degs}):
        mask = np.zeros(w.shape[0], dtype=bool)
        for d in (d for d in degs if d.kind == kind):
            mask[max(d.start_frame - 1, 0) : min(d.end_frame + 1, w.shape[0])] = True
        touched |= mask
        rows.append((kind, mask))
    clean = ~touched
    print('| steps | count | ' + ' | '.join(f'{m} weight' for m in MODALITIES) + ' |')
    print('| --- | --- |' + ' --- |' * len(MODALITIES))
    print(f'| clean | {clean.sum()} | ' + ' | '.join(f'{v:.3f}' for v in w[clean].mean(0)) + ' |')
    for kind, mask in rows:
        ratio = w[mask, 0].mean() / w[clean, 0].mean()
        print(
            f'| {kind} | {mask.sum()} | '
            + ' | '.join(f'{v:.3f}' for v in w[mask].mean(0))
            + f' | (flow {ratio:.2f}x clean)'
        )
    if args.plot is not None:
        _plot(model, args.data / 'test' / '07', args.cache, args.plot)


def _plot(model, root: Path, cache: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    seq, w = _weights(model, root, cache)
    dt = np.diff(seq.t_ns * 1e-9)[: w.shape[0]]
    speed = np.linalg.norm(seq.targets[: w.shape[0], :3], axis=1) / dt
    turn = np.degrees(np.linalg.norm(seq.targets[: w.shape[0], 3:], axis=1)) / dt
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, x, label in ((axes[0], speed, 'speed [m/s]'), (axes[1], turn, 'turn rate [deg/s]')):
        edges = np.quantile(x, np.linspace(0, 1, 11))
        mid = 0.5 * (edges[1:] + edges[:-1])
        which = np.clip(np.searchsorted(edges, x, side='right') - 1, 0, 9)
        for c, name in enumerate(MODALITIES):
            means = [w[which == b, c].mean() if (which == b).any() else np.nan for b in range(10)]
            ax.plot(mid, means, marker='o', label=name)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel('mean policy weight (deciles)')
    axes[0].legend()
    fig.suptitle('policy weights along the clean synthetic 07')
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
