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
The learning benchmark's training pieces with more, and more often blinding, degradations.

The same pieces as ``xirvio bench learn`` renders (trajectories, cameras, worlds, seeds), with
``--count`` degradations a piece instead of 10 and the camera kinds drawn with blackout and
frozen ``--blind`` times as often as dark, blur and occluder (one IMU kind in ten, as the
benchmark). The test folders are linked from ``--like`` (they are not changed). For a
fine-tune aimed at the policy's response to a camera that shows nothing.

    python experiments/degraded_pieces.py --kitti ../shared/data/kitti --out runs/learn14/data
        --like runs/learn7/data --count 16 --blind 2   (one line)
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import os
from pathlib import Path

from xirvio_ros.app.bench import learn
from xirvio_ros.synth.degrade import CAMERA_KINDS
from xirvio_ros.synth.sequence import SynthConfig, synthesize


def _render(job: tuple[SynthConfig, Path]) -> Path:
    """Render one planned piece (``learn.plan_learning_data``'s job), unless it is there."""
    cfg, root = job
    if not root.is_dir():
        synthesize(cfg, root, progress=False)
    return root


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--kitti', type=Path, required=True)
    parser.add_argument('--out', type=Path, required=True, help='data folder to write')
    parser.add_argument('--like', type=Path, required=True, help="bench learn's data folder")
    parser.add_argument('--count', type=int, default=16, help='degradations a piece')
    parser.add_argument('--blind', type=int, default=2, help='weight of blackout and frozen')
    parser.add_argument('--workers', type=int, default=2)
    args = parser.parse_args()
    blind = ('blackout', 'frozen')
    kinds = blind * args.blind + tuple(k for k in CAMERA_KINDS if k not in blind)
    jobs, _ = learn.plan_learning_data(
        args.kitti, args.out, train_degradations=args.count, camera_kinds=kinds
    )
    todo = [j for j in jobs if j[1].parent.name == 'train' and not j[1].is_dir()]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for root in pool.map(_render, todo):
            print(f'rendered {root}', flush=True)
    for name in ('test', 'test_degraded'):
        link = args.out / name
        if not link.exists():
            link.symlink_to(os.path.relpath((args.like / name).resolve(), args.out))


if __name__ == '__main__':
    main()
