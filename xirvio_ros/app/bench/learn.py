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
The learning benchmark's data: the synthetic world along real KITTI trajectories, real IMU.

Training: ``chunks`` contiguous pieces of ``chunk_frames`` frames, spread evenly along each of
KITTI 00, 01, 02, 06, 08 and 09 (frames subsampled as a CPU allows), each with random
degradations (:func:`training_degradations`: camera kinds, one in ten of an IMU kind).
Evaluation: the whole of 05, 07 and 10, clean; and 07 again with degradations of every kind
alike (for the policy-weight analysis). Every piece is an odometry-layout root
``OUT/{train,test}/NAME`` (sequence named after its KITTI sequence), rendered with the KITTI pose
file and the VSVIO ``.mat`` IMU of ``../shared/data``-style folders (``KITTI/poses/XX.txt``,
``KITTI/imus/XX.mat``).
Existing roots are kept, so a second call costs nothing.

Cameras (:func:`piece_camera`): every piece is rendered through a real camera and reaches the
model through the warp into its canonical camera, as real images do. The evaluation pieces and
the first pieces of each training sequence use that KITTI sequence's own camera at
``kitti_scale`` of its size (square pixels, 1241x376 or 1226x370 scaled); the last piece of each
training sequence another camera of :data:`OTHER_CAMERAS` (4:3, 16:9 and the old 2:1 square one),
so that the model sees fields of view narrower than its own (black borders) and other aspects.

:func:`run_learning_benchmark` trains XIRVIO-tiny on it with the ``xirvio_ros`` recipe (the
shipped model's, :mod:`xirvio_ros.learning.train.recipes`) inside a time limit, then evaluates with
the trained iteration count and 3 Monte-Carlo repeats (the paper uses 10; 3 fit the benchmark's
time): the KITTI table, the three iteration choices, the IMU-only and mean-motion baselines
(t_rel and r_rel), the flow weight on degraded steps, and the check that the predicted rotation
follows the integrated gyro on each camera axis (correlation and slope on every window of the
held-out sequences).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from xirvio_ros.core.camera import kitti_camera
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.learning.train.splits import EVAL_SEQUENCES, TRAIN_SEQUENCES
from xirvio_ros.synth.degrade import CAMERA_KINDS, Degradation, IMU_KINDS, random_degradations
from xirvio_ros.synth.sequence import SynthConfig, synthesize


#: The recipe the benchmark trains (the shipped model's).
RECIPE = 'xirvio_ros'
#: Share of a training piece's degradations that are of an IMU kind (spike, dropout).
IMU_SHARE = 0.1

#: The evaluation sequence rendered a second time with degradations.
DEGRADED_TEST = '07'
#: Cameras other than KITTI's for the last training piece of each sequence, in turn:
#: (``--camera`` spec, ``(height, width)``).
OTHER_CAMERAS: tuple[tuple[str, tuple[int, int]], ...] = (
    ('hfov:65', (192, 256)),  # 4:3, 65 deg: a common robot camera
    ('square', (128, 256)),  # 2:1 square pixels: this project's data before the canonical camera
    ('hfov:70', (144, 256)),  # 16:9, 70 deg
)


def piece_camera(
    sequence: str, other: int | None, kitti_scale: float
) -> tuple[str, tuple[int, int]]:
    """
    Return the camera spec and image size of a piece along KITTI ``sequence``.

    ``other``: the index into :data:`OTHER_CAMERAS` (cycled), None for the sequence's own camera
    at ``kitti_scale`` of its size.
    """
    if other is not None:
        return OTHER_CAMERAS[other % len(OTHER_CAMERAS)]
    cam = kitti_camera(sequence)
    size = (int(round(cam.height * kitti_scale)), int(round(cam.width * kitti_scale)))
    return f'kitti:{sequence}', size


@dataclass(frozen=True)
class LearningData:
    """The roots of the benchmark's pieces."""

    train: list[Path]
    test: list[Path]
    test_degraded: list[Path]


def _job(args: tuple[SynthConfig, Path]) -> Path:
    cfg, root = args
    if not root.is_dir():
        synthesize(cfg, root, progress=False)
    return root


def training_degradations(
    seed: int, frames: int, count: int, camera_kinds: tuple[str, ...] = CAMERA_KINDS
) -> tuple[Degradation, ...]:
    """
    ``count`` random degradations of a training piece: ``camera_kinds``, and one IMU kind in ten.

    A kind named twice in ``camera_kinds`` is drawn twice as often.

    The synthesiser's own draw (every kind alike) puts an IMU spike or dropout on about 8 % of
    the frames; attempt 1 trained with it and lost its rotation to the gyro
    (experiments/README.md).
    """
    rng = np.random.default_rng([seed, 98])
    imu = int(round(count * IMU_SHARE))
    degs = random_degradations(rng, frames, count - imu, camera_kinds)
    degs += random_degradations(rng, frames, imu, IMU_KINDS)
    return tuple(sorted(degs, key=lambda d: d.start_frame))


def plan_learning_data(
    kitti: Path,
    out: Path,
    kitti_scale: float = 0.35,
    chunks: int = 3,
    chunk_frames: int = 250,
    train_degradations: int = 10,
    test_degradations: int = 10,
    camera_kinds: tuple[str, ...] = CAMERA_KINDS,
) -> tuple[list[tuple[SynthConfig, Path]], LearningData]:
    """Return the synthesis jobs and the roots they produce (``camera_kinds``: of training)."""
    jobs: list[tuple[SynthConfig, Path]] = []
    train, test, degraded = [], [], []
    for n, seq in enumerate(TRAIN_SEQUENCES + EVAL_SEQUENCES):
        poses_path, imu_path = kitti / 'poses' / f'{seq}.txt', kitti / 'imus' / f'{seq}.mat'
        if not poses_path.is_file() or not imu_path.is_file():
            raise XirvioError(f'{kitti}: needs poses/{seq}.txt and imus/{seq}.mat')
        frames = read_poses(poses_path).poses_w_cam.shape[0]
        spec, size = piece_camera(seq, None, kitti_scale)
        base = {
            'height': size[0],
            'width': size[1],
            'camera': spec,
            'sequence': seq,
            'trajectory': poses_path,
            'imu_mat': imu_path,
        }
        if seq in TRAIN_SEQUENCES:
            firsts = np.linspace(0, frames - chunk_frames, chunks).astype(int)
            for c, first in enumerate(firsts):
                if c == chunks - 1 and chunks > 1:  # the last piece: another camera
                    spec, size = piece_camera(seq, n, kitti_scale)
                    base = {**base, 'camera': spec, 'height': size[0], 'width': size[1]}
                seed = 100 + 10 * int(seq) + c
                cfg = SynthConfig(
                    randomise=True,
                    frames=chunk_frames,
                    first_frame=int(first),
                    seed=seed,
                    degradations=training_degradations(
                        seed, chunk_frames, train_degradations, camera_kinds
                    ),
                    **base,
                )
                root = out / 'train' / f'{seq}_{c}'
                jobs.append((cfg, root))
                train.append(root)
            continue
        root = out / 'test' / seq
        jobs.append((SynthConfig(frames=frames, seed=200 + int(seq), **base), root))
        test.append(root)
        if seq == DEGRADED_TEST:
            cfg = SynthConfig(
                frames=frames,
                seed=200 + int(seq),
                random_degradations=test_degradations,
                **base,
            )
            root = out / 'test_degraded' / seq
            jobs.append((cfg, root))
            degraded.append(root)
    return jobs, LearningData(train, test, degraded)


def render_learning_data(kitti: Path, out: Path, workers: int = 2, **plan: object) -> LearningData:
    """Render (or reuse) every piece of :func:`plan_learning_data`, ``workers`` at a time."""
    jobs, data = plan_learning_data(kitti, out, **plan)  # type: ignore[arg-type]
    todo = [j for j in jobs if not j[1].is_dir()]
    if todo:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for root in pool.map(_job, sorted(todo, key=lambda j: -j[0].frames)):
                print(f'rendered {root}', flush=True)
    return data


def training_mean_motion(roots: list[Path]) -> list[float]:
    """Mean relative camera pose over every step of the training roots (from their poses)."""
    from xirvio_ros.core.geometry import pose6_from_matrix, relative_poses
    from xirvio_ros.learning.windows import list_sequences

    rel = [
        pose6_from_matrix(relative_poses(read_poses(r / 'poses' / f'{s}.txt').poses_w_cam))
        for r in roots
        for s in list_sequences(r)
    ]
    return [float(v) for v in np.concatenate(rel).mean(axis=0)]


def run_learning_benchmark(
    kitti: Path,
    out: Path,
    minutes: float = 30.0,
    lr: float | None = None,
    repeats: int = 3,
    progress: bool = True,
    train_options: dict[str, object] | None = None,
    iteration_counts: tuple[int, ...] = (1, 2, 4, 8, 16),
    real: Path | None = None,
) -> list[str]:
    """
    Render (or reuse) the data, train (or reuse ``out/run``), evaluate; the report lines.

    Training is the :data:`RECIPE` recipe with ``lr`` (None: the recipe's) and
    ``train_options`` over it. ``real``: a root with real KITTI 00 frames
    (:func:`real_pieces`), mixed into training; its held-out frames are evaluated too.
    """
    from xirvio_ros.learning.evaluate import load_model, run_eval
    from xirvio_ros.learning.flowcache import FlowSettings
    from xirvio_ros.learning.train.loop import train
    from xirvio_ros.learning.train.recipes import train_config
    from xirvio_ros.learning.windows import load_sequence, SequenceSteps

    data = render_learning_data(kitti, out / 'data')
    real_train, real_val = real_pieces(real, out / 'real') if real is not None else ([], [])
    cache = out / 'flows'
    run = out / 'run'
    if not (run / 'ckpt.pt').is_file():
        options = {**({'lr': lr} if lr is not None else {}), **(train_options or {})}
        cfg = train_config(
            RECIPE, data=data.train + real_train, out=run, minutes=minutes, epochs=10_000,
            cache_dir=cache, progress=progress, checkpoint_every=200, **options,
        )  # fmt: skip
        print('\n'.join(train(cfg).lines()))
    model = load_model(run / 'ckpt.pt')  # the only load: run_eval takes the loaded model
    settings = FlowSettings.of_model(model.config, model.flow_preset)
    items: list[tuple[str, SequenceSteps, Path | None]] = []
    for root in data.test + data.test_degraded + real_val:
        label = root.name + (' degraded' if root.parent.name == 'test_degraded' else '')
        label = 'real 00 held out' if root in real_val else label
        name = '00' if root in real_val else root.name  # the real root's sequence is 00
        seq = load_sequence(root, name, settings, cache_dir=cache, progress=progress)
        items.append((label, seq, root))
    report = run_eval(
        model,
        items,
        out / 'eval',
        iterations=int(model.config['iterations']),
        repeats=repeats,
        mean_motion=training_mean_motion(data.train),
        iteration_counts=iteration_counts,
        overwrite=True,  # a second call replaces the benchmark's own earlier eval
    )
    return report.lines()


#: Real frames of KITTI 00 trained on (the rest of the real root is held out), and copies.
REAL_TRAIN_FRAMES = 160
REAL_COPIES = 3


def real_pieces(real: Path, out: Path) -> tuple[list[Path], list[Path]]:
    """
    Return the training roots and the held-out root cut from a real KITTI 00 root.

    The first :data:`REAL_TRAIN_FRAMES` frames, as :data:`REAL_COPIES` roots (linked images:
    the real frames weigh more among the synthetic ones), and the rest as one held-out root.
    """
    frames = read_poses(real / 'poses' / '00.txt').poses_w_cam.shape[0]
    if frames < REAL_TRAIN_FRAMES + 20:
        raise XirvioError(f'{real}: {frames} real frames of 00; --real needs at least 180')
    train = [
        cut_sequence(real, '00', 0, REAL_TRAIN_FRAMES, out / f'train_{c}')
        for c in 'abc'[:REAL_COPIES]
    ]
    held = cut_sequence(real, '00', REAL_TRAIN_FRAMES, frames - REAL_TRAIN_FRAMES, out / 'val')
    return train, [held]


def cut_sequence(src: Path, sequence: str, first: int, frames: int, out: Path) -> Path:
    """
    Write frames ``first .. first + frames - 1`` of an odometry-layout sequence as a new root.

    Images are linked, not copied; times, poses and the 100 Hz ``.mat`` IMU are cut to the same
    frames (times from the first frame kept). An existing ``out`` is kept as it is.
    """
    from xirvio_ros.kitti.imu_mat import read_vsvio_imu, write_vsvio_imu
    from xirvio_ros.kitti.odometry import list_images
    from xirvio_ros.kitti.poses import write_poses

    if out.is_dir():
        return out
    seq_src = src / 'sequences' / sequence
    poses = read_poses(src / 'poses' / f'{sequence}.txt').poses_w_cam
    if first < 0 or first + frames > poses.shape[0]:
        raise XirvioError(f'{src}: frames {first}..{first + frames - 1} are not all there')
    cut = slice(first, first + frames)
    tmp = out.with_name(f'.{out.name}.partial')
    seq_out = tmp / 'sequences' / sequence
    for cam in range(4):
        folder = seq_src / f'image_{cam}'
        if folder.is_dir():
            (seq_out / folder.name).mkdir(parents=True)
            for k, img in enumerate(list_images(folder)[cut]):
                (seq_out / folder.name / f'{k:06d}{img.suffix}').symlink_to(img.resolve())
    times = (seq_src / 'times.txt').read_text().split()[cut]
    t0 = float(times[0])
    (seq_out / 'times.txt').write_text(''.join(f'{float(t) - t0:.6e}\n' for t in times))
    for name in ('calib.txt', 'calib_imu_to_velo.txt'):
        if (seq_src / name).is_file():
            (seq_out / name).write_bytes((seq_src / name).read_bytes())
    (tmp / 'poses').mkdir()
    rel = np.linalg.inv(poses[first]) @ poses[cut]  # [F, 4, 4] from frame 0
    write_poses(tmp / 'poses' / f'{sequence}.txt', rel)
    imu = read_vsvio_imu(src / 'imus' / f'{sequence}.mat')
    (tmp / 'imus').mkdir()
    rows = slice(10 * first, 10 * (first + frames - 1) + 1)  # 100 Hz: frame i is row 10 i
    write_vsvio_imu(tmp / 'imus' / f'{sequence}.mat', imu[rows])
    tmp.rename(out)
    return out
