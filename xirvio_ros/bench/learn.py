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
degradations. Evaluation: the whole of 05, 07 and 10, clean; and 07 again with degradations (for
the policy-weight analysis). Every piece is an odometry-layout root ``OUT/{train,test}/NAME``
(sequence named after its KITTI sequence), rendered at ``size`` with the KITTI pose file and the
VSVIO ``.mat`` IMU of ``../shared/data``-style folders (``KITTI/poses/XX.txt``,
``KITTI/imus/XX.mat``). Existing roots are kept, so a second call costs nothing.

:func:`run_learning_benchmark` trains XIRVIO-tiny on it with the ``xirvio_ros`` recipe (the
shipped model's, :mod:`xirvio_ros.train.recipes`) inside a time limit, then evaluates with the
trained iteration count and 3 Monte-Carlo repeats (the paper uses 10; 3 fit the benchmark's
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
from xirvio_ros.errors import XirvioError
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.synth.sequence import SynthConfig, synthesize
from xirvio_ros.train.splits import EVAL_SEQUENCES, TRAIN_SEQUENCES


#: The recipe the benchmark trains (the shipped model's).
RECIPE = 'xirvio_ros'
#: The evaluation sequence rendered a second time with degradations.
DEGRADED_TEST = '07'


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


def plan_learning_data(
    kitti: Path,
    out: Path,
    size_hw: tuple[int, int] = (128, 256),
    chunks: int = 3,
    chunk_frames: int = 250,
    train_degradations: int = 4,
    test_degradations: int = 10,
) -> tuple[list[tuple[SynthConfig, Path]], LearningData]:
    """Return the synthesis jobs and the roots they produce."""
    jobs: list[tuple[SynthConfig, Path]] = []
    train, test, degraded = [], [], []
    for seq in TRAIN_SEQUENCES + EVAL_SEQUENCES:
        poses_path, imu_path = kitti / 'poses' / f'{seq}.txt', kitti / 'imus' / f'{seq}.mat'
        if not poses_path.is_file() or not imu_path.is_file():
            raise XirvioError(f'{kitti}: needs poses/{seq}.txt and imus/{seq}.mat')
        frames = read_poses(poses_path).poses_w_cam.shape[0]
        base = {
            'height': size_hw[0],
            'width': size_hw[1],
            'sequence': seq,
            'trajectory': poses_path,
            'imu_mat': imu_path,
        }
        if seq in TRAIN_SEQUENCES:
            firsts = np.linspace(0, frames - chunk_frames, chunks).astype(int)
            for c, first in enumerate(firsts):
                cfg = SynthConfig(
                    frames=chunk_frames,
                    first_frame=int(first),
                    seed=100 + 10 * int(seq) + c,
                    random_degradations=train_degradations,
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
    from xirvio_ros.geometry import pose6_from_matrix, relative_poses
    from xirvio_ros.train.windows import list_sequences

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
) -> list[str]:
    """
    Render (or reuse) the data, train (or reuse ``out/run``), evaluate; the report lines.

    Training is the :data:`RECIPE` recipe with ``lr`` (None: the recipe's) and
    ``train_options`` over it.
    """
    from xirvio_ros.evaluation import load_model, run_eval
    from xirvio_ros.train.flowcache import FlowSettings
    from xirvio_ros.train.loop import train
    from xirvio_ros.train.recipes import train_config
    from xirvio_ros.train.windows import load_sequence, SequenceSteps

    data = render_learning_data(kitti, out / 'data')
    cache = out / 'flows'
    run = out / 'run'
    if not (run / 'ckpt.pt').is_file():
        options = {**({'lr': lr} if lr is not None else {}), **(train_options or {})}
        cfg = train_config(
            RECIPE, data=data.train, out=run, minutes=minutes, epochs=10_000, cache_dir=cache,
            progress=progress, checkpoint_every=200, **options,
        )  # fmt: skip
        print('\n'.join(train(cfg).lines()))
    settings = FlowSettings(out_hw=(64, 128))
    items: list[tuple[str, SequenceSteps, Path | None]] = []
    for root in data.test + data.test_degraded:
        label = root.name + (' degraded' if root.parent.name == 'test_degraded' else '')
        seq = load_sequence(root, root.name, settings, cache_dir=cache, progress=progress)
        items.append((label, seq, root))
    model = load_model(run / 'ckpt.pt')  # the only load: run_eval takes the loaded model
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
