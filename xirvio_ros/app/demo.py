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
``xirvio demo``: the whole pipeline on the embedded synthetic world, in a few minutes on a CPU.

1. Synthesise a small training set (procedural streets, random degradations) and a test
   sequence, in the KITTI odometry layout.
2. Convert the test sequence to a Jazzy bag in ``bags/`` (``xirvio kitti2bag``).
3. Train a tiny XIRVIO with the ``dis`` flow backend (``xirvio train``).
4. Export it to ``models/`` (``xirvio export``).
5. Play the bag into the real ``vio_node`` over DDS (``xirvio play``), with the shipped model
   (``models/xirvio_synth.ts``; the demo's own model where none is shipped), and record and
   score its ``/xirvio/odom``.
6. Replay the bag offline through the same runtime with the demo's model (``xirvio replay``),
   print t_rel/r_rel of both beside the IMU-only baseline, and write the plots.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
import time

from tqdm import tqdm
from xirvio_ros.core.errors import XirvioError


@dataclass(frozen=True)
class DemoConfig:
    """Sizes of the demo (about 4 minutes on 2 CPU cores, 3 of them training)."""

    out: Path = Path('demo_out')
    bags: Path = Path('bags')
    models: Path = Path('models')
    train_sequences: int = 4
    train_frames: int = 150
    test_frames: int = 300
    size_hw: tuple[int, int] = (128, 256)
    train_minutes: float = 3.0
    lr: float = 1e-3
    progress: bool = True


def synth_sequence(job: tuple[Path, int, int, tuple[int, int], int]) -> Path:
    """
    Render one of the demo's sequences, unless its folder exists; return the folder.

    ``job`` is ``(root, frames, seed, size_hw, random degradations)``, one argument for
    ``ProcessPoolExecutor.map``; the demo's test sequence is ``(root, DemoConfig.test_frames,
    99, DemoConfig.size_hw, 0)``.
    """
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    root, frames, seed, size, degradations = job
    if not root.is_dir():
        cfg = SynthConfig(
            frames=frames, height=size[0], width=size[1], seed=seed,
            random_degradations=degradations,
        )  # fmt: skip
        synthesize(cfg, root, progress=False)
    return root


def _say(text: str) -> None:
    print(text, flush=True)


def run_demo(cfg: DemoConfig) -> list[str]:
    """Run the five stages; returns the final report lines."""
    from xirvio_ros.bag.kitti2bag import convert
    from xirvio_ros.bag.replay import replay
    from xirvio_ros.files.plots import plot_replay
    from xirvio_ros.kitti.sources import open_source, select_frames
    from xirvio_ros.learning.evaluate import imu_only_baseline
    from xirvio_ros.learning.export import export_checkpoint
    from xirvio_ros.learning.train.loop import train
    from xirvio_ros.learning.train.recipes import train_config
    from xirvio_ros.ros.live import run_node_on_bag

    began = time.perf_counter()
    data = cfg.out / 'data'
    train_roots = [data / f'train_{i}' for i in range(cfg.train_sequences)]
    test_root = data / 'test'
    jobs = [(r, cfg.train_frames, 10 + i, cfg.size_hw, 3) for i, r in enumerate(train_roots)]
    jobs.append((test_root, cfg.test_frames, 99, cfg.size_hw, 0))
    _say(f'[1/6] synthesising {len(jobs)} sequences at {cfg.size_hw[0]}x{cfg.size_hw[1]} ...')
    with ProcessPoolExecutor(max_workers=2) as pool:
        bar = tqdm(
            pool.map(synth_sequence, jobs),
            total=len(jobs),
            desc='synth',
            unit='seq',
            disable=not cfg.progress,
        )
        list(bar)
    bag = cfg.bags / 'demo_test'
    _say(f'[2/6] converting the test sequence to {bag} ...')
    convert(
        select_frames(open_source(test_root), None, None),
        bag,
        overwrite=True,
        progress=cfg.progress,
    )
    run = cfg.out / 'run'
    _say(f'[3/6] training XIRVIO-tiny (dis flow) for {cfg.train_minutes:g} min into {run} ...')
    if (run / 'ckpt.pt').exists():
        (run / 'ckpt.pt').unlink()
        (run / 'log.csv').unlink(missing_ok=True)
    tcfg = train_config(
        'ranked', data=train_roots, out=run, lr=cfg.lr, minutes=cfg.train_minutes,
        epochs=10_000, cache_dir=cfg.out / 'flows', progress=cfg.progress, checkpoint_every=50,
    )  # fmt: skip
    summary = train(tcfg)
    model = cfg.models / 'demo_tiny.ts'
    _say(f'[4/6] exporting to {model} ...')
    export_checkpoint(run / 'ckpt.pt', model, overwrite=True)
    shipped = _shipped_or(model)
    node_bag = cfg.bags / 'demo_test_vio_node'
    _say(f'[5/6] playing {bag} into vio_node ({shipped.name}) over DDS with xirvio play ...')
    live = run_node_on_bag(bag, shipped, node_bag, progress=cfg.progress, echo=True)
    out_bag = cfg.bags / 'demo_test_xirvio'
    _say(f'[6/6] replaying {bag} offline through the runtime with {model.name} ...')
    result = replay(bag, model, out_bag, overwrite=True, progress=cfg.progress)
    if result.metrics is None or live.metrics is None:
        raise XirvioError('the demo produced no estimate to score')
    imu_metrics, _ = imu_only_baseline(test_root, '00')
    plot_replay(cfg.out, result, 'demo')
    seconds = time.perf_counter() - began
    m, n = result.metrics, live.metrics
    lines = summary.lines() + live.lines() + result.lines()
    lines += [
        f'  {"":<34}{"t_rel [%]":>10}{"r_rel [deg/100m]":>18}',
        f'  {shipped.name + " in vio_node (DDS)":<34}{n.t_rel:>10.2f}{n.r_rel:>18.2f}',
        f'  {model.name + " (3-min demo training)":<34}{m.t_rel:>10.2f}{m.r_rel:>18.2f}',
        f'  {"IMU only":<34}{imu_metrics.t_rel:>10.2f}{imu_metrics.r_rel:>18.2f}',
        f'plots in {cfg.out}: demo_trajectory.png, demo_policy.png; demo took {seconds:.0f} s',
    ]
    return lines


def _shipped_or(fallback: Path) -> Path:
    """Return the shipped model (the node's default), or ``fallback`` where none is shipped."""
    from xirvio_ros.core.shipped import default_model_path

    try:
        return default_model_path()
    except XirvioError:
        return fallback
