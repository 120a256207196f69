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
Which of the randomised scene factors move a model's scale: one factor at a time.

The drives of the camera test (``camera_test.py``: the synthetic world along KITTI 06 frames
0-50 and 07 frames 100-150, real KITTI IMU, each drive's own KITTI camera at 0.35 of its size),
rendered with the fixed world style and then with one factor of
:class:`xirvio_ros.synth.world.WorldStyle` set to an end of the range that training draws from
(:meth:`WorldStyle.draw`): narrow or wide streets, low or tall buildings, open roads, dark or
bright exposure, sensor noise, vignetting. Each is converted with ``xirvio kitti2bag`` and
replayed (seed 0) through every ``--model``; printed: the path length's error against the truth
per drive and model, and the change against the fixed style. A factor that moves the error is
one the model reads its speed from.

    python experiments/randomisation.py --kitti ../shared/data/kitti \
        --model models/xirvio_synth.ts --model /tmp/new_model.ts
"""

import argparse
from dataclasses import replace
from pathlib import Path

from camera_test import path_lengths
from xirvio_ros.bag.kitti2bag import convert
from xirvio_ros.bag.replay import replay
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.synth.sequence import SynthConfig, synthesize
from xirvio_ros.synth.world import WorldStyle


BASE = WorldStyle()
#: (name, style): the fixed style, then one factor at an end of WorldStyle.draw's range.
FACTORS = (
    ('fixed style', BASE),
    ('narrow street (3-6 m)', replace(BASE, offset_m=(3.0, 6.0))),
    ('wide street (15-30 m)', replace(BASE, offset_m=(15.0, 30.0))),
    ('low buildings (3-6 m)', replace(BASE, height_m=(3.0, 6.0))),
    ('tall buildings (25-32 m)', replace(BASE, height_m=(25.0, 32.0))),
    ('open road (80 %)', replace(BASE, open_chance=0.8, long_gap_m=(12.0, 90.0))),
    ('dark (gain 0.6)', replace(BASE, gain=0.6)),
    ('bright (gain 1.4)', replace(BASE, gain=1.4)),
    ('noise (6 grey levels)', replace(BASE, noise=6.0)),
    ('vignetting (0.5)', replace(BASE, vignette=0.5)),
)
#: (sequence, first frame, frames), as the camera test.
DRIVES = (('06', 0, 51), ('07', 100, 51))
SIZE_HW = (130, 429)  # KITTI 04-10's camera at 0.35 (camera_test.CAMERAS)


def _bag(kitti: Path, out: Path, seq: str, first: int, frames: int, k: int) -> Path:
    """Render (or reuse) drive ``seq`` with factor ``k`` and convert it; the bag."""
    root = out / f'{seq}_{k}'
    if not root.is_dir():
        cfg = SynthConfig(
            frames=frames, first_frame=first, height=SIZE_HW[0], width=SIZE_HW[1],
            camera=f'kitti:{seq}', seed=0, sequence=seq, style=FACTORS[k][1],
            trajectory=kitti / 'poses' / f'{seq}.txt', imu_mat=kitti / 'imus' / f'{seq}.mat',
        )  # fmt: skip
        synthesize(cfg, root, progress=False)
    bag = root.with_name(root.name + '_bag')
    if not bag.is_dir():
        convert(select_frames(open_source(root), None, None), bag, progress=False)
    return bag


def main() -> None:
    """Print the table (module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--kitti', type=Path, required=True, help='poses/XX.txt and imus/XX.mat')
    parser.add_argument('--model', type=Path, action='append', required=True)
    parser.add_argument('--out', type=Path, default=Path('runs/randomisation'))
    args = parser.parse_args()
    cols = [f'{d[0]} {m.name}' for m in args.model for d in DRIVES]
    print('| factor | ' + ' | '.join(f'{c} error [%] (change)' for c in cols) + ' |')
    print('|' + ' --- |' * (len(cols) + 1))
    base: dict[str, float] = {}
    for k, (name, _) in enumerate(FACTORS):
        cells = []
        for model in args.model:
            for seq, first, frames in DRIVES:
                bag = _bag(args.kitti, args.out, seq, first, frames, k)
                est, truth = path_lengths(replay(bag, model, seed=0, progress=False))
                err = 100.0 * (est / truth - 1.0)
                key = f'{model} {seq}'
                base.setdefault(key, err)
                cells.append(f'{err:+.1f} ({err - base[key]:+.1f})')
        print(f'| {name} | ' + ' | '.join(cells) + ' |', flush=True)


if __name__ == '__main__':
    main()
