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
Training windows of W = 4 frames from KITTI odometry-layout data (KITTI or synthetic).

For each sequence (``ROOT/sequences/XX`` with ``poses/XX.txt`` and ``imus/XX.mat``) every step
k (frames k, k+1) gets: the cached flow ``[2, h, w]``, K IMU samples ``[K, 6]`` on
``[t_k, t_{k+1}]``, the target relative camera pose ``T_k^-1 T_{k+1}`` as
``[tx, ty, tz, rx, ry, rz]``, and whether the step is degraded (from ``degradations.json``:
a camera degradation on either frame, an IMU degradation, or an IMU gap longer than
``max_imu_gap_ns``). A window starting at frame i holds steps i, i+1, i+2.

The IMU of each step is also resampled from every tenth row only (``imu_10hz``): the 10 Hz
OXTS of KITTI raw synced drives, interpolated as the runtime does. A ``WindowSet`` with
``imu_10hz_fraction`` gives that fraction of its windows (fixed by a seeded draw) the 10 Hz IMU,
so that such an input is a condition the model knows.

The camera is ``image_2`` when present, else ``image_0``; the pose file is camera 0's (equal to
camera 2's motion up to KITTI's 6 cm baseline; the synthetic rig puts them together).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import pose6_from_matrix, relative_poses
from xirvio_ros.core.imu import DEFAULT_MAX_IMU_GAP_NS, resample_steps
from xirvio_ros.kitti.imu_mat import read_vsvio_imu, row_times_ns
from xirvio_ros.kitti.odometry import read_odometry_sequence
from xirvio_ros.learning.flowcache import cached_flows, FlowSettings
from xirvio_ros.synth.degrade import degraded_frames, read_sidecar, SIDECAR


#: Camera degradations that leave a frame without new image content (its flow is no motion).
BLIND_KINDS = ('blackout', 'frozen')


@dataclass(frozen=True)
class SequenceSteps:
    """
    Per-step arrays of one sequence (N frames, N - 1 steps).

    Attributes
    ----------
        name: ``ROOT/XX`` for messages and tables.
        sequence: ``XX``.
        t_ns: ``[N]`` frame times (from the sequence start).
        poses: ``[N, 4, 4]`` ground-truth camera poses.
        flows: ``[N-1, 2, h, w]`` float16 flows.
        imu: ``[N-1, K, 6]`` float32 resampled IMU.
        targets: ``[N-1, 6]`` float32 relative poses.
        degraded_visual: ``[N-1]`` a camera degradation touches the step.
        degraded_imu: ``[N-1]`` an IMU degradation or gap touches the step.
        imu_10hz: ``[N-1, K, 6]`` the IMU resampled from every tenth row (10 Hz), or None.
        blind_visual: ``[N-1]`` a blackout or a frozen frame touches the step (no new image
            content); None in sequences built without it (no blind step).

    """

    name: str
    sequence: str
    t_ns: NDArray[np.int64]
    poses: NDArray[np.float64]
    flows: NDArray[np.float16]
    imu: NDArray[np.float32]
    targets: NDArray[np.float32]
    degraded_visual: NDArray[np.bool_]
    degraded_imu: NDArray[np.bool_]
    imu_10hz: NDArray[np.float32] | None = None
    blind_visual: NDArray[np.bool_] | None = None

    @property
    def steps(self) -> int:
        """N - 1."""
        return int(self.targets.shape[0])


def load_sequence(
    root: Path,
    sequence: str,
    settings: FlowSettings,
    imu_samples: int = 11,
    cache_dir: Path | None = None,
    max_imu_gap_ns: int = DEFAULT_MAX_IMU_GAP_NS,
    progress: bool = True,
    imu_10hz: bool = False,
) -> SequenceSteps:
    """
    Read one odometry-layout sequence into per-step arrays (flows from the cache).

    ``imu_10hz``: also resample the IMU from every tenth row (training with
    ``imu_10hz_fraction``; evaluation does not need it).
    """
    seq = read_odometry_sequence(root, sequence)
    if seq.poses is None or seq.poses.indexed:
        raise XirvioError(f'{root}/poses/{sequence}.txt: training needs one pose per frame')
    if seq.imu_mat is None:
        raise XirvioError(f'{root}/imus/{sequence}.mat: training needs the 100 Hz IMU')
    cam = 2 if 2 in seq.images else min(seq.images)
    raw = read_vsvio_imu(seq.imu_mat, seq.frames)
    rows_t = row_times_ns(seq.t_ns, raw.shape[0])
    imu, gaps = resample_steps(rows_t, raw, seq.t_ns, imu_samples)
    slow = resample_steps(rows_t[::10], raw[::10], seq.t_ns, imu_samples)[0] if imu_10hz else None
    targets = pose6_from_matrix(relative_poses(seq.poses.poses_w_cam)).astype(np.float32)
    k = seq.calib.projections[cam][:, :3]  # [3, 3] the rectified camera's K
    camera_k = (float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]))
    flows = cached_flows(seq.images[cam], settings, cache_dir, progress, camera_k)
    visual = np.zeros(seq.frames, dtype=bool)
    imu_bad = np.zeros(seq.frames, dtype=bool)
    blind = np.zeros(seq.frames, dtype=bool)
    sidecar = root / 'sequences' / sequence / SIDECAR
    if sidecar.is_file():
        degs, _ = read_sidecar(sidecar)
        visual = degraded_frames(degs, seq.frames, 'camera')
        imu_bad = degraded_frames(degs, seq.frames, 'imu')
        blind = degraded_frames([d for d in degs if d.kind in BLIND_KINDS], seq.frames)
    return SequenceSteps(
        name=f'{root.name}/{sequence}',
        sequence=sequence,
        t_ns=seq.t_ns,
        poses=seq.poses.poses_w_cam,
        flows=flows,
        imu=imu,
        targets=targets,
        degraded_visual=visual[:-1] | visual[1:],
        degraded_imu=(imu_bad[:-1] | imu_bad[1:]) | (gaps > max_imu_gap_ns),
        imu_10hz=slow,
        blind_visual=blind[:-1] | blind[1:],
    )


def list_sequences(root: Path) -> list[str]:
    """Sequence names under an odometry root that have poses and an IMU."""
    seqs = root / 'sequences'
    if not seqs.is_dir():
        raise XirvioError(f'{root}: not an odometry-layout root (no sequences/ folder)')
    return sorted(
        p.name
        for p in seqs.iterdir()
        if (root / 'poses' / f'{p.name}.txt').is_file()
        and (root / 'imus' / f'{p.name}.mat').is_file()
    )


class WindowSet:
    """
    All windows of W frames over several sequences, as tensors per batch.

    ``batch(indices)`` returns flows ``[B, S, 2, h, w]``, IMU ``[B, S, K, 6]`` and targets
    ``[B, S, 6]`` (float32 tensors).
    """

    def __init__(
        self,
        sequences: list[SequenceSteps],
        window_frames: int = 4,
        index: NDArray[np.int64] | None = None,
        imu_10hz_fraction: float = 0.0,
    ) -> None:
        """
        Index every window of ``window_frames`` frames (or the ``(sequence, start)`` rows).

        ``imu_10hz_fraction`` of the windows get the 10 Hz IMU (module doc).
        """
        self.sequences = sequences
        self.imu_10hz_fraction = float(imu_10hz_fraction)
        self.steps = window_frames - 1
        if index is None:
            index = np.array(
                [
                    (s, i)
                    for s, seq in enumerate(sequences)
                    for i in range(seq.steps - self.steps + 1)
                ],
                dtype=np.int64,
            )
        self.index = np.asarray(index, dtype=np.int64).reshape(-1, 2)
        if self.index.shape[0] == 0:
            raise XirvioError(f'no window of {window_frames} frames in the data')
        draw = np.random.default_rng(10).random(self.index.shape[0])
        #: ``[N]`` the windows that get the 10 Hz IMU.
        self.imu_10hz = draw < self.imu_10hz_fraction

    def __len__(self) -> int:
        """Return the number of windows."""
        return int(self.index.shape[0])

    def batch(self, indices: NDArray[np.int64]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Flows, IMU and targets of the windows ``indices``."""
        flows, imus, targets = [], [], []
        for (s, i), slow in zip(self.index[indices], self.imu_10hz[indices], strict=True):
            seq = self.sequences[s]
            sl = slice(int(i), int(i) + self.steps)
            flows.append(np.asarray(seq.flows[sl], dtype=np.float32))
            if slow and seq.imu_10hz is None:
                raise XirvioError(f'{seq.name}: loaded without its 10 Hz IMU (imu_10hz=True)')
            imus.append(seq.imu_10hz[sl] if slow else seq.imu[sl])  # type: ignore[index]
            targets.append(seq.targets[sl])
        return (
            torch.from_numpy(np.stack(flows)),
            torch.from_numpy(np.stack(imus)),
            torch.from_numpy(np.stack(targets)),
        )

    def step_flags(self, indices: NDArray[np.int64]) -> tuple[torch.Tensor, torch.Tensor]:
        """
        Return ``[B, S]`` masks of the windows ``indices``: degraded camera steps, and blind ones.

        A blind step (a blackout or a frozen frame) is a camera degradation, so also degraded.
        """
        none = np.zeros(self.steps, dtype=bool)
        degraded, blind = [], []
        for s, i in self.index[indices]:
            seq = self.sequences[s]
            sl = slice(int(i), int(i) + self.steps)
            degraded.append(seq.degraded_visual[sl])
            blind.append(none if seq.blind_visual is None else seq.blind_visual[sl])
        return torch.from_numpy(np.stack(degraded)), torch.from_numpy(np.stack(blind))

    def window_speeds_m(self) -> NDArray[np.float64]:
        """Return each window's mean translation per step ``[N]`` (m a step)."""
        out = np.empty(len(self), dtype=np.float64)
        for k, (s, i) in enumerate(self.index):
            sl = slice(int(i), int(i) + self.steps)
            steps = self.sequences[s].targets[sl, :3]  # [S, 3]
            out[k] = float(np.linalg.norm(steps, axis=1).mean())
        return out

    def target_std(self) -> list[float]:
        """Return each component's standard deviation over all steps' relative poses (>= 1e-6)."""
        allt = np.concatenate([s.targets for s in self.sequences])
        return [float(v) for v in np.maximum(allt.std(axis=0), 1e-6)]

    def target_mean(self) -> list[float]:
        """Mean relative pose of all steps (the "repeat the mean motion" baseline)."""
        allt = np.concatenate([s.targets for s in self.sequences])
        return [float(v) for v in allt.mean(axis=0)]

    def imu_statistics(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Per-channel mean and standard deviation of all IMU samples (for normalisation)."""
        allimu = np.concatenate([s.imu.reshape(-1, 6) for s in self.sequences])
        std = np.maximum(allimu.std(axis=0), 1e-3)
        return tuple(float(v) for v in allimu.mean(axis=0)), tuple(float(v) for v in std)


def split_validation(data: WindowSet, fraction: float) -> tuple[WindowSet, WindowSet | None]:
    """
    Hold out the last ``fraction`` of every sequence's steps as validation windows.

    Training keeps the windows that end before the held-out steps begin, so no step is in both.
    A sequence too short to give both keeps all its windows for training. ``fraction`` 0: no
    validation set (None).
    """
    if fraction <= 0:
        return data, None
    train, val = [], []
    for s, seq in enumerate(data.sequences):
        starts = data.index[data.index[:, 0] == s, 1]
        cut = int(round(seq.steps * (1.0 - fraction)))
        tr = starts[starts + data.steps <= cut]
        va = starts[starts >= cut]
        if tr.size == 0 or va.size == 0:
            tr, va = starts, starts[:0]
        train += [(s, int(i)) for i in tr]
        val += [(s, int(i)) for i in va]
    window = data.steps + 1
    if not val:
        return data, None
    slow = data.imu_10hz_fraction
    return (
        WindowSet(data.sequences, window, np.array(train), slow),
        WindowSet(data.sequences, window, np.array(val), slow),
    )
