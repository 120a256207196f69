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
Which randomised scene factors matter in training: the same training with a group held fixed.

``render``: the learning benchmark's 18 training pieces (``plan_learning_data``: the six
training sequences, three 250-frame pieces each, each piece's own KITTI camera, the same
degradations and seeds) with the world style of an arm:

- ``all``: every factor drawn per piece (:meth:`WorldStyle.draw`), as the benchmark renders;
- ``street_fixed``: the street (widths, setbacks, depths, heights, open road) at the fixed
  style's, the picture (exposure, noise, vignetting) drawn;
- ``picture_fixed``: the street drawn, the picture as rendered (no gain, noise or vignetting);
- ``none``: the fixed style everywhere (no randomisation).

Each arm is then trained alike (``xirvio train``, same recipe, seed and step count, synthetic
pieces only, so that both real drives are held out) and exported. ``table``: every arm's model
on the real raw drive 0001 and the real 00 frames 0-199 (path length and yaw against the truth,
seed 0) and on the camera test's drives (``camera_test.py``: path error per camera and spread).

    python experiments/randomisation_training.py render --kitti ../shared/data/kitti \
        --arm street_fixed --out runs/ablate/street_fixed/data
    python experiments/randomisation_training.py table --kitti ../shared/data/kitti \
        --bag runs/real_bag0001 --bag runs/real_bag00 --camera-renders runs/camera_test \
        --model all=runs/ablate/all/model.ts --model none=runs/ablate/none/model.ts
"""

import argparse
from dataclasses import replace
from pathlib import Path

from camera_test import camera_rows, DRIVES, spread_pct
import numpy as np
from real_drive import drive_figures
from xirvio_ros.app.bench.learn import plan_learning_data
from xirvio_ros.synth.sequence import SynthConfig, synthesize
from xirvio_ros.synth.world import WorldStyle


BASE = WorldStyle()
STREET = ('offset_m', 'depth_m', 'height_m', 'open_chance', 'long_gap_m')
PICTURE = ('gain', 'noise', 'vignette')
ARMS = ('all', 'street_fixed', 'picture_fixed', 'none')
SEQS = tuple(seq for seq, _, _ in DRIVES)  # the camera test's drives: 06, 07


def arm_config(cfg: SynthConfig, arm: str) -> SynthConfig:
    """Return the piece ``cfg`` (drawn from its seed) with the world style of ``arm``."""
    if arm == 'all':
        return cfg
    if arm == 'none':
        return replace(cfg, randomise=False, style=None)
    drawn = WorldStyle.draw(np.random.default_rng([cfg.seed, 7]))  # the synthesiser's draw
    fixed = STREET if arm == 'street_fixed' else PICTURE
    return replace(cfg, style=replace(drawn, **{f: getattr(BASE, f) for f in fixed}))


def render(kitti: Path, arm: str, out: Path) -> None:
    """Render the training pieces of ``arm`` under ``out/train``; pieces already there are kept."""
    jobs, _ = plan_learning_data(kitti, out)
    for cfg, root in jobs:
        if root.parent.name != 'train' or root.is_dir():
            continue
        synthesize(arm_config(cfg, arm), root, progress=False)
        print(f'rendered {root}', flush=True)


def table(kitti: Path, bags: list[Path], renders: Path, models: list[str]) -> None:
    """Print one row per arm: real drives' path error and yaw error, the camera test's."""
    head = ['arm']
    for bag in bags:
        head += [f'{bag.name} path [%]', f'{bag.name} yaw error [deg]']
    head += [f'{seq} error kitti / 4:3 / 2:1 [%]' for seq in SEQS]
    head.append('spread 06 / 07 [%]')
    print('| ' + ' | '.join(head) + ' |')
    print('|' + ' --- |' * len(head))
    for item in models:
        name, path = item.split('=', 1)
        cells = [name]
        for bag in bags:
            fig = drive_figures(bag, Path(path))
            cells += [
                f'{100 * (fig["path_m"] / fig["truth_path_m"] - 1):+.1f}',
                f'{fig["yaw_deg"] - fig["truth_yaw_deg"]:+.2f}',
            ]
        rows = camera_rows(kitti, Path(path), renders)
        for seq in SEQS:
            cells.append(' / '.join(f'{r["error_pct"]:+.1f}' for r in rows if r['seq'] == seq))
        cells.append(' / '.join(f'{spread_pct(rows, seq):.1f}' for seq in SEQS))
        print('| ' + ' | '.join(cells) + ' |', flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('render', help='render the training pieces of one arm')
    r.add_argument('--kitti', type=Path, required=True, help='poses/XX.txt and imus/XX.mat')
    r.add_argument('--arm', choices=ARMS, required=True)
    r.add_argument('--out', type=Path, required=True, help='pieces go under OUT/train')
    t = sub.add_parser('table', help="evaluate the arms' models")
    t.add_argument('--kitti', type=Path, required=True)
    t.add_argument('--bag', type=Path, action='append', required=True, help='real drive bags')
    t.add_argument('--camera-renders', type=Path, default=Path('runs/camera_test'))
    t.add_argument('--model', action='append', required=True, help='NAME=model.ts')
    args = parser.parse_args()
    if args.cmd == 'render':
        render(args.kitti, args.arm, args.out)
    else:
        table(args.kitti, args.bag, args.camera_renders, args.model)


if __name__ == '__main__':
    main()
