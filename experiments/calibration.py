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
Fit a model's uncertainty on the learning benchmark's held-out pieces; measure its consistency.

    python experiments/calibration.py MODEL.ts runs/learn [--real ../shared/data/kitti/real]

``runs/learn`` is a ``xirvio bench learn`` output (``data/`` and ``flows/``). The calibration is
fitted on the last 10 % of every training piece (the windows the training held out) and
checked on the whole of 05, 07, 10 and 07 with degradations (and optionally a real root's
sequences): per-step NEES (6 dof), position and rotation NEES over the drive (3 dof), the
fractions inside the 68 % and 95 % ellipsoids, and the step standard deviation on degraded
steps against clean ones. Prints one block per sequence.
"""

import argparse
import json
from pathlib import Path
import sys

import numpy as np
from xirvio_ros.learning.calibrate import calibrate
from xirvio_ros.learning.evaluate import (
    evaluate_sequence,
    load_eval_items,
    load_model,
    sequence_consistency,
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('model', type=Path)
    parser.add_argument('learn', type=Path)
    parser.add_argument('--real', type=Path, action='append', default=[])
    parser.add_argument('--save', type=Path, help='write the calibration as JSON here')
    parser.add_argument(
        '--real-fit',
        action='store_true',
        help='fit on the second half of the --real roots too; check the first',
    )
    parser.add_argument(
        '--real-only', action='store_true', help='with --real-fit: fit on the real pieces alone'
    )
    parser.add_argument(
        '--real-weight',
        type=int,
        default=1,
        help='with --real-fit: count each real piece this many times',
    )
    args = parser.parse_args()
    model = load_model(args.model)
    cache = args.learn / 'flows'
    train = sorted((args.learn / 'data' / 'train').iterdir())
    items = []
    for root in train:
        items += load_eval_items(model, [root], [root.name.split('_')[0]], cache, False)
    items = [(f'{r.name}', s, r) for (_, s, r) in items]
    fraction_of = {}
    if args.real_only:
        items = []
    if args.real_fit:
        for root in args.real:
            ((_, seq, _),) = load_eval_items(model, [root], ['00'], None, False)
            for copy in range(args.real_weight):
                items.append((f'real {root} {copy}', seq, root))
                fraction_of[f'real {root} {copy}'] = 0.5
    cal = calibrate(model, items, fraction_of=fraction_of)
    print(
        f'calibration: {cal.steps} steps of {cal.pieces} pieces; scale std '
        f'{cal.scale_std:.4f}, rotation bias std {cal.rotation_bias_std_rad:.2e} rad'
    )
    if args.save:
        args.save.write_text(json.dumps(cal.to_meta(), indent=1))
    data = args.learn / 'data'
    tests = [(r, [r.name], 'test') for r in sorted((data / 'test').iterdir())]
    tests += [(r, [r.name], 'degraded') for r in sorted((data / 'test_degraded').iterdir())]
    tests += [(r, ['00'], 'real') for r in args.real]
    iters = int(model.config['iterations'])
    for root, seqs, tag in tests:
        for label, seq, _ in load_eval_items(
            model, [root], seqs, cache if tag != 'real' else None, False
        ):
            res = evaluate_sequence(model.network, seq, iters, seed=0)
            half = res.relative.shape[0] // 2 if tag == 'real' and args.real_fit else None
            cons = sequence_consistency(cal, seq, res, end_step=half)
            print(
                f'{label} ({tag}): t_rel {res.metrics["critic"].t_rel:.2f} %'
                + (f', scored on steps 0-{half - 1}' if half else '')
            )
            for key, c in cons.items():
                print('  ' + c.line(key))
            var = np.exp(cal.log_variance(res.features))  # [N-1, 6]
            flags = seq.degraded_visual[: var.shape[0]] | seq.degraded_imu[: var.shape[0]]
            if flags.any():
                ratio = var[flags].mean(axis=0) / var[~flags].mean(axis=0)
                trace = [var[flags][:, p].sum(1).mean() / var[~flags][:, p].sum(1).mean()
                         for p in (slice(0, 3), slice(3, 6))]  # fmt: skip
                print(
                    f'  step variance on {int(flags.sum())} degraded steps / clean ones: '
                    f'translation trace {trace[0]:.2f}, rotation trace {trace[1]:.2f}; '
                    'per component ' + ' '.join(f'{v:.2f}' for v in ratio)
                )
    return 0


if __name__ == '__main__':
    sys.exit(main())
