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
The fisheye test: one synthetic drive through a pinhole and through a fisheye, the same path.

One synthetic world (the fixed style) and its procedural drive, rendered twice: through the
shipped model's 2:1 square-pixel camera, and through a wide pinhole whose images are then seen
through a fisheye (:func:`xirvio_ros.core.camera.fisheye_image`: 120 deg across, OpenCV's
fisheye model with T265-like coefficients, written as ``equidistant`` CameraInfo by
``kitti2bag``). Both bags are replayed (seed 0); printed: the view coverage, the estimated
path lengths and the largest distance between the two estimated paths, over the pinhole
path's length.

    python experiments/fisheye.py --model models/xirvio_synth.ts --frames 40
"""

import argparse
from pathlib import Path
import shutil

import numpy as np
from xirvio_ros.bag.kitti2bag import convert
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.camera import fisheye_image, Intrinsics, pinhole
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.files.images import read_image_file, write_image_file
from xirvio_ros.kitti.calib import OdometryCalib, read_odometry_calib, write_odometry_calib
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.synth.sequence import SynthConfig, synthesize


#: The fisheye: 320 x 240, 150 px per radian at the centre, k1..k4 as a RealSense T265's.
FISHEYE = Intrinsics(
    150.0, 150.0, 159.5, 119.5, 320, 240, (-0.0078, 0.045, -0.042, 0.0078), fisheye=True
)
#: The wide pinhole it is rendered from (finer than the fisheye everywhere, 124 x 96 deg).
WIDE = pinhole((180.0, 180.0, 339.5, 199.5), (400, 680))


def fisheye_drive(cfg: SynthConfig, out: Path, fisheye: Intrinsics, wide: Intrinsics) -> Path:
    """Write ``cfg``'s drive seen through ``fisheye`` (rendered by ``wide``) at ``out``."""
    spec = f'{wide.fx},{wide.fy},{wide.cx},{wide.cy}'
    synthesize(
        SynthConfig(**{**cfg.__dict__, 'camera': spec, 'height': wide.height,
                       'width': wide.width}),
        out, progress=False,
    )  # fmt: skip
    seq = out / 'sequences' / cfg.sequence
    for folder in sorted(seq.glob('image_[0-3]')):
        for png in sorted(folder.glob('*.png')):
            write_image_file(png, fisheye_image(read_image_file(png), wide, fisheye))
    calib = read_odometry_calib(seq / 'calib.txt')
    proj = calib.projections.copy()
    proj[:, :, :3] = fisheye.k
    proj[:, 0, 3] *= fisheye.fx / wide.fx  # the stereo baseline's term, fx t_x
    write_odometry_calib(seq / 'calib.txt', OdometryCalib(proj, calib.t_cam0_velo))
    depth = seq / 'depth_2'
    if depth.is_dir():  # the wide pinhole's depth is no fisheye's
        shutil.rmtree(depth)
    return out


def positions(summary) -> dict[int, np.ndarray]:
    """Return the estimated base_link position [m] by stamp (every step of every estimate)."""
    pts = [(t, p) for e in summary.estimates for t, p in (e.extra or [(e.t_ns, e.pose)])]
    return {int(t): pose[:3, 3] for t, pose in pts}


def compare(pin, fish) -> dict[str, float]:
    """Return the two paths' lengths [m] and their largest distance [% of the pinhole's]."""
    a, b = positions(pin), positions(fish)
    common = sorted(set(a) & set(b))
    pa = np.array([np.zeros(3)] + [a[t] for t in common])
    pb = np.array([np.zeros(3)] + [b[t] for t in common])
    length = path_length_m(pa)
    return {
        'pinhole_m': length,
        'fisheye_m': path_length_m(pb),
        'steps': len(common),
        'max_gap_pct': 100 * float(np.linalg.norm(pa - pb, axis=1).max()) / length,
        'end_gap_pct': 100 * float(np.linalg.norm(pa[-1] - pb[-1])) / length,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--model', type=Path, default=Path('models/xirvio_synth.ts'))
    parser.add_argument('--out', type=Path, default=Path('runs/fisheye'))
    parser.add_argument('--frames', type=int, default=40)
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args()
    cfg = SynthConfig(frames=args.frames, height=128, width=256, camera='square', seed=args.seed)
    root = args.out / f'seed{args.seed}_{args.frames}'
    summaries = {}
    for name in ('pinhole', 'fisheye'):
        data, bag = root / name, root / f'{name}_bag'
        if not data.is_dir():
            if name == 'pinhole':
                synthesize(cfg, data, progress=False)
            else:
                fisheye_drive(cfg, data, FISHEYE, WIDE)
        if not bag.is_dir():
            k = FISHEYE.distortion if name == 'fisheye' else None
            convert(select_frames(open_source(data), None, None), bag, progress=False,
                    fisheye_k=k)  # fmt: skip
        summaries[name] = replay(bag, args.model, seed=0, progress=False)
        s = summaries[name]
        print(f'{name}: coverage {100 * s.stats.view_coverage:.1f} %, {len(s.estimates)} '
              f'estimates, ATE {s.ate_m:.3f} m over {s.truth_length_m:.2f} m')  # fmt: skip
    c = compare(summaries['pinhole'], summaries['fisheye'])
    print(
        f'paths: pinhole {c["pinhole_m"]:.2f} m, fisheye {c["fisheye_m"]:.2f} m over '
        f'{c["steps"]} steps; largest gap {c["max_gap_pct"]:.2f} % of the pinhole path, '
        f'at the end {c["end_gap_pct"]:.2f} %'
    )


if __name__ == '__main__':
    main()
