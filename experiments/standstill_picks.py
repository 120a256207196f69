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
Count the critic's picks of iterations 1-2 in the windows where the car stands, and elsewhere.

The critic-stage table in README.md: every window of the synthetic 05, 07 and 10 of the learning
benchmark is run with a checkpoint (its trained iteration count, seed 0, as the benchmark's
first repeat); a window whose steps move less than 0.1 m on average counts as standing. Also
printed: the median normalised pose error (``w`` of the critic loss) of the first and the last
iteration in the windows where the critic picks the first.

    python experiments/standstill_picks.py runs/learn5/run/ckpt.pt --learn runs/learn
"""

import argparse
from pathlib import Path

import numpy as np
from xirvio_ros.learning.checkpoint import model_from_checkpoint
from xirvio_ros.learning.evaluate import encode_visual, run_windows, window_pose_loss
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.train.splits import EVAL_SEQUENCES as TEST_SEQUENCES
from xirvio_ros.learning.windows import load_sequence, WindowSet


STANDING_M = 0.1


def main() -> None:
    """Print the counts for each evaluated sequence."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('ckpt', type=Path)
    parser.add_argument('--learn', type=Path, default=Path('runs/learn'), help='bench data root')
    args = parser.parse_args()
    model, ckpt = model_from_checkpoint(args.ckpt)
    std = np.asarray(ckpt['config']['critic_pose_std'])
    beta = float(ckpt['train'].get('beta', 10.0))
    iterations = int(ckpt['config']['iterations'])
    for name in TEST_SEQUENCES:
        root = args.learn / 'data' / 'test' / name
        seq = load_sequence(
            root, name, FlowSettings(out_hw=(64, 128)), cache_dir=args.learn / 'flows',
            progress=False,
        )  # fmt: skip
        out = run_windows(model, encode_visual(model, seq.flows), seq.imu, iterations, 0)
        loss = window_pose_loss(out.poses, seq.targets, beta, std)  # [W, I]
        pick = out.scores.argmax(axis=1)
        # The same windows as run_windows': every start of the sequence.
        standing = WindowSet([seq], model.steps + 1).window_speeds_m() < STANDING_M
        early = pick <= 1
        first = pick == 0
        print(
            f'{name}: standing windows {standing.sum()}, iteration 1-2 picked in '
            f'{(early & standing).sum()}; moving {(~standing).sum()}, in '
            f'{(early & ~standing).sum()}; where iteration 1 is picked ({first.sum()}), '
            f'median w {np.median(loss[first, 0]) if first.any() else np.nan:.3f} (first) '
            f'against {np.median(loss[first, -1]) if first.any() else np.nan:.3f} (last)',
            flush=True,
        )


if __name__ == '__main__':
    main()
