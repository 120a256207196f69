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
The camera test: one drive through several cameras must give the same path.

One synthetic world (the fixed style, seed 0) along KITTI 06 frames 0-50 and 07 frames
100-150, with the real KITTI IMU, rendered through each of :data:`CAMERAS`: KITTI's own camera
of that sequence (square pixels at 0.35 of 1226x370), a 4:3 camera with a 65 deg horizontal
field of view and the old 2:1 square-pixel one; each converted with ``xirvio kitti2bag`` (which
writes the camera's CameraInfo) and replayed through the runtime (seed 0), which warps every
image into the model's canonical camera. Printed per drive and camera: the view coverage, the
estimated path length (the base_link positions, origin included), the truth's, and their spread.

    python experiments/camera_test.py --kitti ../shared/data/kitti --model models/xirvio_synth.ts
"""

import argparse
from pathlib import Path

import numpy as np
from xirvio_ros.bag.kitti2bag import convert
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.synth.sequence import SynthConfig, synthesize


#: (name, --camera spec, (height, width)); ``kitti`` is the drive's own sequence camera.
CAMERAS = (
    ('kitti', 'kitti:{seq}', (130, 429)),
    ('4:3 65deg', 'hfov:65', (192, 256)),
    ('2:1 square', 'square', (128, 256)),
)
#: (sequence, first frame, frames).
DRIVES = (('06', 0, 51), ('07', 100, 51))


def path_lengths(summary) -> tuple[float, float]:
    """Estimated and true path length [m] over the same stamps (origin, then every estimate)."""
    pts = [(t, p) for e in summary.estimates for t, p in (e.extra or [(e.t_ns, e.pose)])]
    stamps = np.array(sorted(summary.truth))
    est, gt = [np.zeros(3)], []
    first = min(summary.truth) if summary.truth else None
    gt.append(summary.truth[first][:3, 3] if first is not None else np.zeros(3))
    for t, pose in pts:
        near = int(stamps[np.argmin(np.abs(stamps - t))])
        est.append(pose[:3, 3])
        gt.append(summary.truth[near][:3, 3])
    return path_length_m(np.array(est)), path_length_m(np.array(gt))


def spread_pct(rows: list[dict], seq: str) -> float:
    """Spread [%] of the estimated path lengths of ``seq``'s rows: (max - min) / mean."""
    lengths = [r['path_m'] for r in rows if r['seq'] == seq]
    return 100 * (max(lengths) - min(lengths)) / float(np.mean(lengths))


def camera_rows(kitti: Path, model: Path, out: Path) -> list[dict]:
    """Replay every drive through every camera (rendered under ``out`` once); a row each."""
    rows = []
    for seq, first, frames in DRIVES:
        for name, spec, size in CAMERAS:
            root = out / f'{seq}_{name.split()[0].replace(":", "x")}'
            if not root.is_dir():
                cfg = SynthConfig(
                    frames=frames, first_frame=first, height=size[0], width=size[1],
                    camera=spec.format(seq=seq), seed=0, sequence=seq,
                    trajectory=kitti / 'poses' / f'{seq}.txt',
                    imu_mat=kitti / 'imus' / f'{seq}.mat',
                )  # fmt: skip
                synthesize(cfg, root, progress=False)
            bag = root.with_name(root.name + '_bag')
            if not bag.is_dir():
                convert(select_frames(open_source(root), None, None), bag, progress=False)
            summary = replay(bag, model, seed=0, progress=False)
            est, truth = path_lengths(summary)
            rows.append({
                'seq': seq, 'drive': f'{seq} {first}-{first + frames - 1}', 'camera': name,
                'coverage': summary.stats.view_coverage, 'path_m': est, 'truth_m': truth,
                'error_pct': 100 * (est / truth - 1),
            })  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--kitti', type=Path, required=True, help='poses/XX.txt and imus/XX.mat')
    parser.add_argument('--model', type=Path, default=Path('models/xirvio_synth.ts'))
    parser.add_argument('--out', type=Path, default=Path('runs/camera_test'))
    args = parser.parse_args()
    print('| drive | camera | coverage [%] | path [m] | truth [m] | error [%] |')
    print('| --- | --- | --- | --- | --- | --- |')
    rows = camera_rows(args.kitti, args.model, args.out)
    for seq, _, _ in DRIVES:
        mine = [r for r in rows if r['seq'] == seq]
        for r in mine:
            print(
                f'| {r["drive"]} | {r["camera"]} | {100 * r["coverage"]:.1f} | '
                f'{r["path_m"]:.2f} | {r["truth_m"]:.2f} | {r["error_pct"]:+.1f} |'
            )
        print(f'| {seq} | spread between cameras | | {spread_pct(rows, seq):.1f} % | | |')


if __name__ == '__main__':
    main()
