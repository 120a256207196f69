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
The data of the shipped model's standstill fine-tune (issue 36, item 5).

The learning benchmark's pieces drive along KITTI's trajectories with KITTI's IMU, where the car
hardly ever stands: zero flow there meant a frozen camera on a moving car, and the model
predicted a cruising car at rest (58 m in 4.7 s on EuRoC). This writes, under ``OUT``:

- ``data/``: the learning benchmark's pieces (``xirvio bench learn``'s, reused when there);
- ``stops/``: six procedural drives of 250 frames chosen for their stops (10 to 24 % of their
  steps at rest: ``_speed_profile`` stops a segment in eight), with the simulated IMU at rest
  (gravity, noise, no motion), randomised worlds and the benchmark's ten degradations each
  (frozen frames on a moving car among them), through the benchmark's cameras in turn;
- ``real/train_?``: the real KITTI 00 frames 0-159 in nine copies, as in the shipped model's
  last fine-tunes.

It prints the one ``xirvio train`` command of the fine-tune.

    python experiments/standstill_data.py --kitti ../shared/data/kitti \
        --real ../shared/data/kitti/real --out runs/standstill
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from xirvio_ros.app.bench.learn import (
    cut_sequence,
    OTHER_CAMERAS,
    piece_camera,
    render_learning_data,
    training_degradations,
)
from xirvio_ros.synth.sequence import SynthConfig, synthesize
from xirvio_ros.synth.trajectory import procedural_trajectory


#: Procedural seeds whose 250-frame drives stop longest (share of steps under 0.05 m/s).
STOP_SEEDS = (313, 336, 301, 304, 324, 318)
PIECE_FRAMES = 250
REAL_FRAMES = 160
REAL_COPIES = 'abcdefghi'


def stopped_share(seed: int, frames: int = PIECE_FRAMES) -> float:
    """Return the share of a procedural drive's steps slower than 0.05 m/s."""
    poses = procedural_trajectory(frames, seed).frame_poses
    speed = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1) / 0.1
    return float((speed < 0.05).mean())


def _render(job: tuple[SynthConfig, Path]) -> Path:
    cfg, root = job
    if not root.is_dir():
        synthesize(cfg, root, progress=False)
    return root


def stop_pieces(out: Path) -> list[tuple[SynthConfig, Path]]:
    """Return the synthesis jobs of the drives with stops."""
    jobs = []
    for n, seed in enumerate(STOP_SEEDS):
        spec, size = piece_camera('00', None, 0.35) if n % 2 == 0 else OTHER_CAMERAS[n // 2]
        cfg = SynthConfig(
            frames=PIECE_FRAMES,
            height=size[0],
            width=size[1],
            camera=spec,
            randomise=True,
            seed=seed,
            sequence='00',
            degradations=training_degradations(seed, PIECE_FRAMES, 10),
        )
        jobs.append((cfg, out / 'stops' / f'stop_{seed}'))
    return jobs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--kitti', type=Path, required=True, help='poses/ and imus/ of KITTI')
    parser.add_argument('--real', type=Path, required=True, help='the real KITTI 00 frames')
    parser.add_argument('--out', type=Path, required=True)
    args = parser.parse_args()
    data = render_learning_data(args.kitti, args.out / 'data', workers=2)
    jobs = stop_pieces(args.out)
    with ProcessPoolExecutor(max_workers=2) as pool:
        stops = list(pool.map(_render, jobs))
    for seed, root in zip(STOP_SEEDS, stops, strict=True):
        print(f'{root}: {stopped_share(seed):.0%} of its steps at rest')
    real = [
        cut_sequence(args.real, '00', 0, REAL_FRAMES, args.out / 'real' / f'train_{c}')
        for c in REAL_COPIES
    ]
    roots = [*data.train, *stops, *real]
    print(
        'xirvio train --recipe finetune --init models/xirvio_synth.ts --data '
        + ' '.join(str(r) for r in roots)
        + f' --out {args.out / "run"} --minutes 25 --cache {args.out / "flows"} --epochs 100000'
    )


if __name__ == '__main__':
    main()
