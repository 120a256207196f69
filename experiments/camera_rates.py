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
Camera rates: one drive at 10, 15, 20 and 30 Hz must give the same path.

One procedural drive (``xirvio synth --seconds S --seed N --layout raw``: the same path, world
and 100 Hz IMU at every rate) rendered by the shipped model's ``square`` camera at each of
``--rates``, converted by ``kitti2bag`` and replayed through the runtime (``xirvio replay``'s
library call, seed 0). Printed per rate: the images, the estimates, the frames the runtime
skipped and the rate it used, the estimated path length and yaw (heading change from the first
frame to the last estimate) against the truth's, t_rel/r_rel and ATE. A runtime that picks the
frames nearest its model's trained interval gives the same figures at every rate; one that runs
every frame reads a 30 Hz step as a 10 Hz one. The commit and whether xirvio_ros/runtime/ had
uncommitted changes are printed first.

    python experiments/camera_rates.py --model models/xirvio_synth.ts --out runs/camera_rates
"""

import argparse
from pathlib import Path
import subprocess

import numpy as np
from xirvio_ros.bag.kitti2bag import convert
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.synth.sequence import SynthConfig, synthesize


ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """Return HEAD's short hash, marked when the runtime's files differ from it."""
    head = subprocess.run(
        ['git', 'rev-parse', '--short', 'HEAD'], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(
        ['git', 'status', '--porcelain', 'xirvio_ros/runtime', 'xirvio_ros/bag'],
        cwd=ROOT,
        capture_output=True,
        text=True,
    ).stdout.split('\n')
    changed = [line[3:] for line in dirty if line.strip()]
    return head + (f' (uncommitted: {", ".join(changed)})' if changed else '')


def heading_deg(poses: list[np.ndarray]) -> float:
    """Return the unwrapped heading change [deg] of base_link (x forward, z up) along ``poses``."""
    yaw = np.unwrap([np.arctan2(p[1, 0], p[0, 0]) for p in poses])
    return float(np.rad2deg(yaw[-1] - yaw[0]))


def path_and_yaw(summary) -> dict:
    """Estimated and true path length [m] and yaw [deg] over the estimates' stamps."""
    pts = [(t, p) for e in summary.estimates for t, p in (e.extra or [(e.t_ns, e.pose)])]
    stamps = np.array(sorted(summary.truth))
    first = summary.truth[int(stamps[0])]
    est, gt = [np.eye(4)], [first]
    for t, pose in pts:
        est.append(pose)
        gt.append(summary.truth[int(stamps[np.argmin(np.abs(stamps - t))])])
    return {
        'path_m': path_length_m(np.array([p[:3, 3] for p in est])),
        'truth_m': path_length_m(np.array([p[:3, 3] for p in gt])),
        'yaw_deg': heading_deg(est),
        'truth_yaw_deg': heading_deg(gt),
    }


def rate_row(hz: float, args: argparse.Namespace) -> dict:
    """Render (once), convert (once) and replay the drive at ``hz``; return its row."""
    root = args.out / f'{hz:g}hz'
    if not root.is_dir():
        cfg = SynthConfig(
            seconds=args.seconds, camera_hz=hz, seed=args.seed, layout='raw',
            height=args.size[0], width=args.size[1], camera='square',
        )  # fmt: skip
        synthesize(cfg, root, progress=False)
    bag = root.with_name(root.name + '_bag')
    if not bag.is_dir():
        drive = root / '2011_09_26' / '2011_09_26_drive_0001_sync'
        convert(select_frames(open_source(drive), None, None), bag, progress=False)
    summary = replay(bag, args.model, seed=0, progress=False)
    s, mt = summary.stats, summary.metrics
    return {
        'hz': hz, 'images': summary.images_read, 'estimates': len(summary.estimates),
        'skipped': getattr(s, 'skipped_frames', '-'),  # only once the runtime picks frames
        'used_hz': 1.0 / s.frame_interval_s if s.frame_interval_s > 0 else float('nan'),
        't_rel': mt.t_rel if mt is not None else float('nan'),
        'r_rel': mt.r_rel if mt is not None else float('nan'),
        'ate_m': summary.ate_m, **path_and_yaw(summary),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--model', type=Path, default=ROOT / 'models' / 'xirvio_synth.ts')
    parser.add_argument('--out', type=Path, default=Path('runs/camera_rates'))
    parser.add_argument('--rates', type=float, nargs='+', default=[10.0, 15.0, 20.0, 30.0])
    parser.add_argument('--seconds', type=float, default=15.0, help="the drive's length")
    parser.add_argument('--seed', type=int, default=1, help='seed of the drive')
    parser.add_argument('--size', type=int, nargs=2, default=[256, 512], metavar=('H', 'W'))
    args = parser.parse_args()
    print(f'commit {commit()}; drive: seed {args.seed}, {args.seconds:g} s, {args.size} square')
    print(
        '| camera | images | estimates | skipped | used | path [m] | truth [m] | yaw [deg] | '
        'truth yaw [deg] | t_rel [%] | r_rel [deg/100 m] | ATE [m] |'
    )
    print('| --- ' * 12 + '|')
    for hz in args.rates:
        r = rate_row(hz, args)
        print(
            f'| {r["hz"]:g} Hz | {r["images"]} | {r["estimates"]} | {r["skipped"]} | '
            f'{r["used_hz"]:.1f} Hz | {r["path_m"]:.1f} | {r["truth_m"]:.1f} | '
            f'{r["yaw_deg"]:+.1f} | {r["truth_yaw_deg"]:+.1f} | {r["t_rel"]:.2f} | '
            f'{r["r_rel"]:.2f} | {r["ate_m"]:.2f} |',
            flush=True,
        )


if __name__ == '__main__':
    main()
