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
Odometry metrics: KITTI devkit t_rel / r_rel, VSVIO t_rmse / r_rmse, ATE.

t_rel (%) and r_rel (deg / 100 m) follow the KITTI odometry devkit's ``evaluate_odometry.cpp``:
segments of 100, 200, ..., 800 m starting every 10th frame; path distances of the ground truth
accumulated in float32; a segment ends at the first frame whose distance exceeds
``dist[first] + length``; error ``inv(inv(E_f) E_l) (inv(G_f) G_l)``; rotation error
``acos(clamp((trace - 1) / 2, -1, 1))`` and translation error the norm of its translation, both
divided by the length; averaged over all segments (pooled over sequences for a multi-sequence
figure). For results in the "frame index + 12 numbers" format a segment is used only when both
its first and last frame have a result (as kitti-odom-eval does).

t_rmse (m) and r_rmse (deg) are as in VSVIO: the RMSE over frames of the per-frame relative
motion, translation and ZYX Euler angles, ``sqrt(mean ||v_est - v_gt||^2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import euler_zyx_from_matrix, se3_inverse


LENGTHS_M = (100, 200, 300, 400, 500, 600, 700, 800)
STEP_FRAMES = 10
Array = NDArray[np.float64]


def trajectory_distances(poses: Array) -> NDArray[np.float32]:
    """Path length at every frame, accumulated in float32 as the devkit does."""
    dist = np.zeros(poses.shape[0], dtype=np.float32)
    d = np.diff(poses[:, :3, 3], axis=0).astype(np.float32)
    steps = np.sqrt((d * d).sum(axis=1, dtype=np.float32), dtype=np.float32)
    for i in range(1, poses.shape[0]):
        dist[i] = np.float32(dist[i - 1] + steps[i - 1])
    return dist


def last_frame_from_segment_length(dist: NDArray[np.float32], first: int, length: float) -> int:
    """Return the first frame whose distance exceeds ``dist[first] + length``, or -1."""
    target = np.float32(dist[first] + np.float32(length))
    later = np.nonzero(dist[first:] > target)[0]
    return int(first + later[0]) if later.size else -1


@dataclass(frozen=True)
class Segment:
    """One devkit segment: errors per metre."""

    first: int
    length: float
    r_err: float
    t_err: float


def _rotation_error(pose: Array) -> float:
    d = 0.5 * (pose[0, 0] + pose[1, 1] + pose[2, 2] - 1.0)
    return float(np.arccos(max(min(d, 1.0), -1.0)))


def segment_errors(
    gt: Array, est: Array, has_result: NDArray[np.bool_] | None = None
) -> list[Segment]:
    """
    Devkit segment errors of ``est`` against ``gt`` (both ``[N, 4, 4]``, frame-aligned).

    Parameters
    ----------
    gt
        Ground-truth poses.
    est
        Estimated poses (rows without a result may hold anything).
    has_result
        ``[N]`` which frames have a result (all when None).

    """
    if gt.shape != est.shape:
        raise XirvioError(f'{est.shape[0]} result poses for {gt.shape[0]} ground-truth poses')
    ok = np.ones(gt.shape[0], dtype=bool) if has_result is None else has_result
    dist = trajectory_distances(gt)
    out = []
    for first in range(0, gt.shape[0], STEP_FRAMES):
        for length in LENGTHS_M:
            last = last_frame_from_segment_length(dist, first, length)
            if last == -1 or not (ok[first] and ok[last]):
                continue
            delta_gt = se3_inverse(gt[first]) @ gt[last]
            delta_est = se3_inverse(est[first]) @ est[last]
            error = se3_inverse(delta_est) @ delta_gt
            t_err = float(np.linalg.norm(error[:3, 3]))
            out.append(
                Segment(first, float(length), _rotation_error(error) / length, t_err / length)
            )
    return out


def relative_rmse(
    gt: Array, est: Array, has_result: NDArray[np.bool_] | None = None
) -> tuple[float, float]:
    """Return VSVIO's t_rmse (m) and r_rmse (deg) over consecutive frames with results."""
    ok = np.ones(gt.shape[0], dtype=bool) if has_result is None else has_result
    pairs = np.nonzero(ok[:-1] & ok[1:])[0]
    if pairs.size == 0:
        return float('nan'), float('nan')
    rel_gt = se3_inverse(gt[pairs]) @ gt[pairs + 1]
    rel_est = se3_inverse(est[pairs]) @ est[pairs + 1]
    dt = rel_est[:, :3, 3] - rel_gt[:, :3, 3]
    dr = euler_zyx_from_matrix(rel_est[:, :3, :3]) - euler_zyx_from_matrix(rel_gt[:, :3, :3])
    t_rmse = float(np.sqrt(np.mean(np.sum(dt**2, axis=-1))))
    r_rmse = float(np.rad2deg(np.sqrt(np.mean(np.sum(dr**2, axis=-1)))))
    return t_rmse, r_rmse


@dataclass(frozen=True)
class Metrics:
    """Odometry metrics of one sequence (or pooled)."""

    t_rel: float
    r_rel: float
    t_rmse: float
    r_rmse: float
    segments: int

    def row(self) -> str:
        """``t_rel r_rel t_rmse r_rmse`` formatted for tables."""
        return f'{self.t_rel:7.2f} {self.r_rel:7.2f} {self.t_rmse:8.4f} {self.r_rmse:8.4f}'


def _mean_rel(segments: list[Segment]) -> tuple[float, float]:
    if not segments:
        return float('nan'), float('nan')
    t = float(np.mean([s.t_err for s in segments])) * 100.0
    r = float(np.rad2deg(np.mean([s.r_err for s in segments]))) * 100.0
    return t, r


def evaluate(gt: Array, est: Array, has_result: NDArray[np.bool_] | None = None) -> Metrics:
    """All four metrics of one sequence."""
    segments = segment_errors(gt, est, has_result)
    t_rel, r_rel = _mean_rel(segments)
    t_rmse, r_rmse = relative_rmse(gt, est, has_result)
    return Metrics(t_rel, r_rel, t_rmse, r_rmse, len(segments))


def pooled(results: list[tuple[Array, Array, NDArray[np.bool_] | None]]) -> Metrics:
    """Metrics over several sequences: segments pooled, RMSE over all frame pairs."""
    segments: list[Segment] = []
    sq_t, sq_r, n = 0.0, 0.0, 0
    for gt, est, ok in results:
        segments += segment_errors(gt, est, ok)
        pairs = gt.shape[0] - 1 if ok is None else int(np.sum(ok[:-1] & ok[1:]))
        if pairs <= 0:  # no consecutive results: nothing to add (its RMSE is NaN)
            continue
        t, r = relative_rmse(gt, est, ok)
        sq_t += t * t * pairs
        sq_r += r * r * pairs
        n += pairs
    t_rel, r_rel = _mean_rel(segments)
    if n == 0:
        return Metrics(t_rel, r_rel, float('nan'), float('nan'), len(segments))
    return Metrics(t_rel, r_rel, float(np.sqrt(sq_t / n)), float(np.sqrt(sq_r / n)), len(segments))


def ate_m(gt: Array, est: Array) -> float:
    """Return the RMSE of the positions (m), both paths starting at their first pose."""
    g = se3_inverse(gt[0]) @ gt
    e = se3_inverse(est[0]) @ est
    return float(np.sqrt(np.mean(np.sum((g[:, :3, 3] - e[:, :3, 3]) ** 2, axis=1))))


#: An estimate and a ground-truth pose are matched when their stamps are at most this far apart.
MATCH_NS = 20_000_000


def path_length_m(path: Array) -> float:
    """Return the length [m] of a path: positions ``[N, 3]`` or poses ``[N, 4, 4]``."""
    p = np.asarray(path, np.float64)
    points = p[:, :3, 3] if p.ndim == 3 else p.reshape(-1, 3)
    if len(points) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


class TruthLookup:
    """The ground-truth pose nearest a stamp, within :data:`MATCH_NS` (None: no truth there)."""

    def __init__(self, truth: dict[int, Array], tolerance_ns: int = MATCH_NS) -> None:
        """Look up ``truth`` (``t_ns -> [4, 4]``)."""
        self.truth = truth
        self.stamps = np.array(sorted(truth), dtype=np.int64)
        self.tolerance_ns = tolerance_ns

    def __call__(self, t_ns: int) -> Array | None:
        """Return the pose nearest ``t_ns`` when one is within the tolerance."""
        if self.stamps.size == 0:
            return None
        j = int(np.argmin(np.abs(self.stamps - t_ns)))
        near = int(self.stamps[j])
        return self.truth[near] if abs(near - t_ns) <= self.tolerance_ns else None


@dataclass(frozen=True)
class TrajectoryScore:
    """An estimated trajectory scored against its ground truth (:func:`score_trajectory`)."""

    metrics: Metrics | None  # None: fewer than two matched frames
    ate_m: float
    matched: int  # frames with a ground-truth pose
    truth_length_m: float
    stamps_ns: list[int]  # the matched frames


def score_trajectory(
    points: list[tuple[int, Array]], truth: dict[int, Array], origin_ns: int | None
) -> TrajectoryScore:
    """
    Score ``points`` (``(t_ns, T_odom_base)``) against ``truth`` (``t_ns -> [4, 4]``).

    The one matching rule of replay and of the live runs: the odometry's origin (the identity
    at ``origin_ns``, when given) and every point is paired with the ground truth nearest its
    stamp within :data:`MATCH_NS`; t_rel/r_rel (:func:`evaluate`, both paths from the first
    matched frame), the ATE and the truth's path length are of those pairs.
    """
    truth_at = TruthLookup(truth)
    every = ([(origin_ns, np.eye(4))] if origin_ns is not None else []) + list(points)
    gt, est, used = [], [], []
    for t_ns, pose in every:
        found = truth_at(t_ns)
        if found is not None:
            gt.append(found)
            est.append(pose)
            used.append(int(t_ns))
    if len(used) < 2:
        return TrajectoryScore(None, float('nan'), len(used), 0.0, used)
    gt_a, est_a = np.array(gt), np.array(est)
    return TrajectoryScore(
        evaluate(gt_a, est_a), ate_m(gt_a, est_a), len(used), path_length_m(gt_a), used
    )
