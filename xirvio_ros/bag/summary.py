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
What a replay did and how well: :class:`ReplaySummary` and the NEES of its covariances.

Scoring (:func:`xirvio_ros.core.metrics.score_trajectory`, the one matching rule) pairs each
estimate and the odometry's origin with the ground truth nearest its stamp within 20 ms;
:func:`consistency` is the NEES of the published covariances against that truth
(:func:`xirvio_ros.core.uncertainty.pose_nees`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from xirvio_ros.core.geometry import pose6_from_matrix, se3_inverse
from xirvio_ros.core.metrics import Metrics, TruthLookup
from xirvio_ros.core.uncertainty import Consistency, coverage, nees, pose_nees, step_errors
from xirvio_ros.runtime.estimator import Estimate
from xirvio_ros.runtime.worker import RuntimeStats


#: The shortest KITTI segment: t_rel and r_rel need a drive at least this long.
MIN_SEGMENT_M = 100.0


@dataclass
class ReplaySummary:
    """What a replay did and how well."""

    estimates: list[Estimate]
    truth: dict[int, np.ndarray]
    metrics: Metrics | None
    stats: RuntimeStats
    seconds: float
    bag_seconds: float  # the span of the image stamps
    out: Path | None
    matched: int = 0
    ate_m: float = float('nan')
    truth_length_m: float = 0.0
    warnings: list[str] = field(default_factory=list)
    #: NEES of the published covariances: step (twist), position and rotation (pose)
    consistency: dict[str, Consistency] = field(default_factory=dict)
    #: Messages dropped where they entered, by reason, and the last of them in words.
    dropped: dict[str, int] = field(default_factory=dict)
    last_dropped: str = ''
    #: The bag's image messages, and S, the steps of the model's window (its first estimate
    #: needs S + 1 frames; then one estimate a frame).
    images_read: int = 0
    window_steps: int = 0

    @property
    def possible_estimates(self) -> int:
        """Return the estimates the images allow: one a picked frame after the first S."""
        return max(0, self.images_read - self.stats.skipped_frames - self.window_steps)

    def shortfall(self) -> list[str]:
        """
        Return why the replay gave fewer estimates than its images allow, each reason counted.

        Empty when it gave them all (and at least one). The reasons: too few frames, images
        dropped where they entered (by reason: sizes, stamps before 1970, stamps repeated or
        backwards, ...), restarts after stamps jumped back, gaps in the stamps (a rate far
        from the model's), frames skipped on an error, non-finite estimates.
        """
        if self.estimates and len(self.estimates) >= self.possible_estimates:
            return []
        s, n, w = self.stats, self.images_read, self.window_steps
        out = []
        if n < w + 1:
            out.append(f'too few frames: {n} image(s), the first estimate needs {w + 1}')
        out += [
            f'{count} image(s) dropped ({reason})'
            for reason, count in sorted(self.dropped.items())
            if reason.startswith('image')
        ]
        if s.resets:
            out.append(
                f'{s.resets} restart(s) at identity: the image stamps jumped back more than 1 s '
                f'(each restart needs {w + 1} frames again)'
            )
        if s.gap_steps:
            far = 2 * s.gap_steps >= max(n - 1, 1)
            out.append(
                ("a rate far from the model's: " if far else '')
                + f'{s.gap_steps} gap(s) in the image stamps (median {s.gap_interval_s:.3f} s, '
                f"more than 3 of the model's {s.trained_frame_interval_s:.3f} s frame "
                f'intervals), each bridged without the model and followed by {w} frames of a '
                'new window'
            )
        if s.errors:
            out.append(f'{s.errors} frame(s) skipped on an error (the last: {s.last_error})')
        if s.nonfinite_estimates:
            out.append(f'{s.nonfinite_estimates} non-finite estimate(s), not published')
        if s.dropped_frames:
            out.append(f'{s.dropped_frames} frame(s) dropped behind the worker')
        return out or ['no counted reason (a bug: please report it with the bag)']

    def empty_line(self) -> str:
        """Return why the replay gave no estimate, in one line (the counted reasons)."""
        line = f'no estimates from {self.images_read} image(s): ' + '; '.join(self.shortfall())
        return line + (f' (the last dropped: {self.last_dropped})' if self.last_dropped else '')

    @property
    def real_time_factor(self) -> float:
        """Return the image span over the wall time (above 1: faster than real time)."""
        return self.bag_seconds / max(self.seconds, 1e-9)

    def rate_line(self) -> str:
        """Return the camera's rate, the rate used (the model's) and the frames skipped."""
        s = self.stats
        camera = f'{1.0 / s.camera_interval_s:.1f} Hz' if s.camera_interval_s > 0 else 'unknown'
        # The rate the frames are picked at (the steps' median alternates at 15 Hz).
        used_hz = 1.0 / max(s.camera_interval_s, s.trained_frame_interval_s, 1e-9)
        used = f'{used_hz:.1f} Hz' if s.camera_interval_s > 0 else 'unknown'
        return (
            f"camera rate {camera}, used {used} (frames picked at the model's "
            f'{s.trained_frame_interval_s:.3f} s interval): {s.skipped_frames} frame(s) skipped'
        )

    def iterations_line(self) -> str:
        """Return the iterations the estimates ran, in words (adaptive: fewer than the cap)."""
        runs = np.array([e.iterations for e in self.estimates])
        s = self.stats
        mode = f'adaptive ({s.adaptive})' if s.adaptive != 'off' else 'fixed'
        return (
            f'iterations: {mode}, cap {s.iterations}; {runs.mean():.2f} a window on average '
            f'(min {runs.min()}, max {runs.max()}); {1e3 * self.seconds / runs.size:.1f} ms a '
            f'window; run by {s.iterations_backend}'
        )

    def lines(self) -> list[str]:
        """Return the human-readable report."""
        s = self.stats
        images_dropped = sum(n for r, n in self.dropped.items() if r.startswith('image'))
        out = [
            f'replayed {max(self.images_read, s.images)} images and {s.imu} IMU messages in '
            f'{self.seconds:.1f} s '
            f'({self.real_time_factor:.2f}x real time over {self.bag_seconds:.1f} s of images): '
            f'{len(self.estimates)} estimates, {s.dropped_frames + images_dropped} dropped, '
            f'{s.degraded_steps} degraded steps ({s.bridged_steps} bridged), {s.resets} resets, '
            f'{s.errors} errors',
        ]
        if s.skipped_frames or s.camera_interval_s > 0:
            out.append(f'  {self.rate_line()}')
        if s.stops:
            bias = ' '.join(f'{v:+.4f}' for v in s.gyro_bias_rps or ())
            out.append(
                f'  at rest: {s.rest_steps} steps held (zero twist) in {s.stops} stop(s); gyro '
                f'bias learnt there {bias} rad/s, removed before the model'
            )
        if self.estimates:
            out.append(f'  {self.iterations_line()}')
        if self.dropped:
            counts = '; '.join(f'{n} {r}' for r, n in sorted(self.dropped.items()))
            out.append(
                f'  {sum(self.dropped.values())} message(s) dropped where they entered: '
                f'{counts} (the last: {self.last_dropped})'
            )
        reasons = self.shortfall()
        if reasons:
            out.append(
                f'  {len(self.estimates)} of the {self.possible_estimates} estimates the '
                f'{self.images_read} images allow: ' + '; '.join(reasons)
            )
        if self.metrics is not None:
            mt = self.metrics
            rmse = f't_rmse {mt.t_rmse:.4f} m, r_rmse {mt.r_rmse:.4f} deg, ATE {self.ate_m:.3f} m'
            head = (
                f'  against the ground truth ({self.matched} frames, {self.truth_length_m:.1f} m)'
            )
            if mt.segments:
                out.append(
                    f'{head}: t_rel {mt.t_rel:.2f} %, r_rel {mt.r_rel:.2f} deg/100 m, {rmse}'
                )
            else:
                out.append(
                    f'{head}: {rmse}; no t_rel/r_rel: they need a drive of at least '
                    f'{MIN_SEGMENT_M:.0f} m (KITTI segments are 100 to 800 m)'
                )
        if s.camera:
            cover = f'{100 * s.view_coverage:.1f} %' if s.view_coverage >= 0 else 'unknown'
            out.append(
                f"  camera {s.camera}: warped into the model's camera ({cover} of its view "
                f'covered, {s.warp_ms:.1f} ms a frame)'
            )
        if s.errors:
            out.append(f'  {s.errors} frame(s) skipped on an error (the last: {s.last_error})')
        if s.invalid_imu:
            out.append(
                f'  {s.invalid_imu} invalid IMU samples dropped (not finite or not physical)'
            )
        out += [f'  {c.line(what)}' for what, c in self.consistency.items() if c.n]
        out += [f'  warning: {w}' for w in self.warnings]
        if self.out is not None:
            out.append(f'  wrote {self.out}')
        return out


def consistency(
    estimates: list[Estimate], truth: dict[int, np.ndarray], origin_ns: int | None
) -> dict[str, Consistency]:
    """
    Return the NEES of the published covariances against the ground truth (module doc).

    Position and rotation: each estimate's pose against the truth relative to the truth at the
    odometry's origin, with its pose covariance. Step: the base motion since the previous
    estimate (one step apart only) against the truth's, with the twist covariance times
    ``dt^2``. Errors are the truth's perturbation of the estimate, as the covariances mean.
    """
    truth_at = TruthLookup(truth)
    origin = None if origin_ns is None else truth_at(origin_ns)
    if origin is None:
        return {}
    inv0 = se3_inverse(origin)
    matched = [(e, gt) for e in estimates if (gt := truth_at(e.t_ns)) is not None]
    pos, rot = (
        pose_nees(
            np.array([inv0 @ gt for _, gt in matched]),
            np.array([e.pose for e, _ in matched]),
            np.array([e.pose_cov for e, _ in matched]),
        )
        if matched
        else (np.zeros(0), np.zeros(0))
    )
    step = []
    prev: tuple[Estimate, np.ndarray] | None = None
    for e in estimates:
        gt = truth_at(e.t_ns)
        if gt is None:
            prev = None
            continue
        if prev is not None and e.steps == 1:
            p_est, p_gt = prev
            dt = (e.t_ns - p_est.t_ns) * 1e-9
            est_step = pose6_from_matrix(se3_inverse(p_est.pose) @ e.pose)
            gt_step = pose6_from_matrix(se3_inverse(p_gt) @ gt)
            err = step_errors(est_step[None], gt_step[None])
            step.append(float(nees(err, (e.twist_cov * dt**2)[None])[0]))
        prev = (e, gt)
    return {
        'step': coverage(step, 6),
        'position': coverage(pos, 3),
        'rotation': coverage(rot, 3),
    }
