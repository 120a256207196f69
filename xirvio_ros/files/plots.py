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
Plots of an evaluation, as PNG files (matplotlib, Agg backend).

- ``trajectory_SEQ.png``: camera paths seen from above (x right, z forward of the first camera)
  with the ground truth and the baselines.
- ``policy_SEQ.png``: the policy weights of flow, gyro and accelerometer along the path, and the
  speed (the paper's fig. 5).
- ``iterations.png``: t_rel against the iteration count, and runtime per window against it
  (fig. 4).
- ``per_iteration.png``: pose loss and critic score at each iteration (fig. 3).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib


matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402
from xirvio_ros.core.names import MODALITIES  # noqa: E402


LABELS = {
    'flow': 'optical flow',
    'imu_rotation': 'IMU rotation',
    'imu_translation': 'IMU translation',
}


def plot_trajectories(
    path: Path,
    title: str,
    paths: dict[str, NDArray[np.float64]],
    labels: tuple[str, str] = ('x [m]', 'z [m]'),
) -> None:
    """Top view of each ``[N, 4, 4]`` camera trajectory (x against z), axes named ``labels``."""
    fig, ax = plt.subplots(figsize=(6, 6))
    for name, poses in paths.items():
        style = {'color': 'k', 'lw': 2} if name == 'ground truth' else {'lw': 1}
        ax.plot(poses[:, 0, 3], poses[:, 2, 3], label=name, **style)
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(title)
    ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_policy(
    path: Path,
    title: str,
    poses: NDArray[np.float64],
    weights: NDArray[np.float32],
    speed_mps: NDArray[np.float64],
    degraded: NDArray[np.bool_] | None = None,
) -> None:
    """Weights ``[N-1, C]`` along the ground-truth path, and speed, in four panels."""
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.2))
    x, z = poses[1:, 0, 3], poses[1:, 2, 3]
    panels = [(LABELS[m], weights[:, i]) for i, m in enumerate(MODALITIES)]
    panels.append(('speed [m/s]', speed_mps))
    for ax, (name, values) in zip(axes, panels, strict=True):
        sc = ax.scatter(x, z, c=values, s=3, cmap='viridis')
        if degraded is not None and degraded.any() and name == LABELS['flow']:
            ax.scatter(x[degraded], z[degraded], s=12, facecolors='none', edgecolors='r', lw=0.5)
        ax.set_aspect('equal', adjustable='datalim')
        ax.set_title(name)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(sc, ax=ax, fraction=0.046)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_iterations(
    path: Path, counts: list[int], t_rel: dict[str, list[float]], ms: list[float]
) -> None:
    """t_rel per sequence against iteration count, and runtime per window against it."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for seq, values in t_rel.items():
        a.plot(counts, values, marker='o', label=seq)
    a.set_xlabel('iterations I')
    a.set_ylabel('t_rel [%]')
    a.set_xscale('log', base=2)
    a.legend()
    b.plot(counts, ms, marker='o')
    b.set_xlabel('iterations I')
    b.set_ylabel('ms per window (CPU, batch 256)')
    b.set_xscale('log', base=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_per_iteration(
    path: Path, loss: dict[str, NDArray[np.float64]], score: dict[str, NDArray[np.float64]]
) -> None:
    """Pose loss and negative critic score at each iteration, per sequence."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for seq in loss:
        it = np.arange(1, loss[seq].size + 1)
        a.plot(it, loss[seq], marker='.', label=seq)
        b.plot(it, -score[seq], marker='.', label=seq)
    a.set_xlabel('iteration')
    a.set_ylabel('pose loss L_t + beta L_r')
    a.set_yscale('log')
    b.set_xlabel('iteration')
    b.set_ylabel('negative critic score')
    a.legend()
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_replay(out: Path, result: Any, prefix: str = 'replay') -> None:
    """``PREFIX_trajectory.png`` and ``PREFIX_policy.png`` of a :class:`ReplaySummary`."""
    est = np.stack([p for e in result.estimates for _, p in (e.extra or [(e.t_ns, e.pose)])])
    gt = np.stack([result.truth[t] for t in sorted(result.truth)])
    gt = np.linalg.inv(gt[0]) @ gt  # both start at the first frame's base_link
    paths = {'ground truth': _top(gt), 'XIRVIO': _top(est)}
    plot_trajectories(
        out / f'{prefix}_trajectory.png', f'{prefix}: base_link in odom', paths, BASE_TOP_LABELS
    )
    weights = np.stack([e.weights for e in result.estimates]).astype(np.float32)
    poses = _top(np.stack([np.eye(4)] + [e.pose for e in result.estimates]))
    speed = np.array([np.linalg.norm(e.twist[:3]) for e in result.estimates])
    degraded = np.array([e.degraded for e in result.estimates])
    title = f'{prefix}: policy weights along the estimated path'
    plot_policy(out / f'{prefix}_policy.png', title, poses, weights, speed, degraded)


#: Axes of :func:`_top`'s view of base_link positions in odom (REP-103: x forward, y left).
BASE_TOP_LABELS = ('-y: right of the start [m]', 'x: ahead of the start [m]')


def _top(poses: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return base poses (x forward, y left) in the camera-style top view (x right, z forward)."""
    view = poses.copy()
    view[:, 0, 3], view[:, 2, 3] = -poses[:, 1, 3], poses[:, 0, 3]
    return view
