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
Estimator: released frames -> estimates, with windows of consecutive frames only.

Every frame is encoded (one flow computation and one visual encoding, paired with the frame
before it; the encodings and resampled IMU of the last S steps are kept). The model runs on the
window of the last S steps and its estimates of the steps not yet integrated are integrated:
the newest step normally, all S steps for the first window after a (re)start, and two or three
when the caller asked to skip inference on frames while it caught up (``infer=False``; the
worker does so when more frames wait, and inference is forced before a step would leave the
window). So a window is always made of consecutive frames and every step is estimated at the
frame interval the model was trained on.

Gaps are bridged, never paired:

- a forward jump of more than ``GAP_INTERVALS`` (3) frame intervals, frames dropped before this
  one (``FrameItem.dropped_before``), a processing error, or a non-finite model output starts a
  new window; the motion from the last integrated frame to the new one is bridged with the last
  velocity and the gyro's rotation (:func:`~xirvio_ros.runtime.integrator.bridge_step`), flagged
  degraded, with a covariance that grows with the gap;
- a step longer than 1.5 frame intervals (a frame the camera itself dropped) is estimated and
  flagged degraded;
- a step whose IMU has a gap longer than ``max_imu_gap_ns`` (or than 1.5 of the IMU's own
  median interval, when longer: :attr:`Estimator.imu_gap_limit_ns`), or no IMU at all, is
  degraded.

A degraded step's covariance is inflated (``DEGRADED_INFLATION``) and the estimate that contains
it says ``degraded``. The frame interval is the median of the last 20 (per frame, dropped ones
counted); until there are three, the model's training interval.

Images are warped from their camera (:meth:`Estimator.set_camera`: from ``camera_info``, a
parameter or a bag) into the model's canonical camera before the flow
(:class:`~xirvio_ros.core.camera.CameraWarp`); a model from before the canonical camera takes them
as they come. A new camera is applied between frames, as below.

IMU samples are rotated into the model's IMU convention (x forward, y left, z up: KITTI OXTS)
with ``r_base_imu``, the IMU's orientation in ``base_link`` (:meth:`Estimator.set_imu_rotation`).
A new rotation or extrinsic is applied between frames, never during one. The mean specific
force is checked against the model's training normalisation, and the input frame interval
against the training one; both problems are reported in :attr:`Estimator.warnings`.

Monte-Carlo: the ``samples`` draws run as one batch (:meth:`Engine.infer
<xirvio_ros.runtime.engine.Engine.infer>`); the pose is their mean, the step covariance their
spread (:func:`~xirvio_ros.modelfile.infer.mean_covariance`), and ``selected`` the iteration that
most draws' critic chose (ties: the lower index), with every draw's choice in
``selected_per_draw``. With one draw the spread is zero and the step covariance is the floor.

Adaptive iterations (``adaptive``, :class:`~xirvio_ros.core.options.Adaptive`): each window stops
refining once the critic has converged, at most ``iterations``; each estimate says how many ran
(:attr:`Estimate.iterations`). A model file exported before them runs the fixed count and
:attr:`Estimator.warnings` says so.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property
import logging
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
import torch
from xirvio_ros.core.camera import CameraWarp, COVERAGE_WARN, Intrinsics
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import quat_xyzw_from_matrix
from xirvio_ros.core.imu import (
    DEFAULT_MAX_IMU_GAP_NS,
    gyro_rotation,
    resample_step,
)
from xirvio_ros.core.iterations import as_trained
from xirvio_ros.core.options import Adaptive
from xirvio_ros.core.uncertainty import gyro_turn_rad, score_spread, step_features
from xirvio_ros.modelfile.infer import Draws
from xirvio_ros.runtime.engine import Engine
from xirvio_ros.runtime.integrator import bridge_step, Integrator
from xirvio_ros.runtime.rest import for_image_width, RestDetector, RestSettings
from xirvio_ros.runtime.sync import FrameItem, IMU_KEEP_NS


LOG = logging.getLogger('xirvio_ros.runtime')
#: A forward jump of more than this many frame intervals starts a new window.
GAP_INTERVALS = 3.0
#: A step longer than this many frame intervals is estimated but degraded.
LONG_STEP_INTERVALS = 1.5
#: Steps (median of the last 20) longer than the trained interval by more than this share: a
#: camera too slow for the model, every step degraded and one warning.
RATE_TOLERANCE = 0.2
#: The model has no time input and its steps are the trained interval: a step of another length
#: (15 Hz: 133 and 67 ms in turn) gives the model its gyro scaled by dt / trained interval, so
#: the rotation its start pose and gyro encoder read is the step's real one. Steps within
#: ``GYRO_SCALE_BEYOND`` of the interval are not scaled: the model was trained on such (KITTI's
#: frames come every 0.1036 s for a 0.1 s interval), and scaling them made the real drive 0001's
#: r_rel 1.07 deg/100 m instead of 0.85 (experiments/README.md).
GYRO_FOR_DT = True
GYRO_SCALE_BEYOND = 0.1
#: Bridge uncertainty growth (our choice): speed m/s, turn rate rad/s with and without gyro.
BRIDGE_SPEED_STD_MPS = 1.0
BRIDGE_TURN_STD_RPS = 0.02
BRIDGE_NO_GYRO_TURN_STD_RPS = 0.2
#: Mean specific force further than this many training standard deviations, and this far in
#: m/s^2, from the training mean is warned about (an IMU in another convention).
IMU_SIGMA_WARN = 5.0
IMU_ABS_WARN_MPS2 = 2.0
IMU_CHECK_SAMPLES = 100
#: IMU samples whose median interval is the IMU's rate (a gap longer than 1.5 of it degrades).
IMU_RATE_SAMPLES = 50
#: Intermediate poses kept for the next estimate's ``extra`` (bridges while no window fills).
MAX_SINCE = 100
#: The warning when adaptive iterations are asked of a model file that has none.
ADAPTIVE_UNAVAILABLE = (
    'adaptive iterations are unavailable: the model file was exported before them (it has no '
    'infer_adaptive), so every window runs {iterations} iterations; export it again with this '
    'version (xirvio export MODEL.ts -o NEW.ts)'
)


@dataclass
class Estimate:
    """One published estimate (at the newest frame's stamp)."""

    t_ns: int
    pose: NDArray[np.float64]  # [4, 4] T_odom_base
    pose_cov: NDArray[np.float64]  # [6, 6] over (x, y, z, rot x, rot y, rot z) in odom
    twist: NDArray[np.float64]  # [6] in base_link
    twist_cov: NDArray[np.float64]  # [6, 6]
    #: ``[C]`` of the newest step (flow, imu_rotation, imu_translation), each divided by its
    #: mean on the model's held-out calibration steps (1: as usual); a model without a
    #: calibration gives them as the network does (:attr:`weights_raw`).
    weights: NDArray[np.float64]
    selected: int  # the iteration most draws' critic chose
    scores: NDArray[np.float64]  # [I] critic scores, mean over the draws
    degraded: bool  # a step integrated into this estimate was degraded
    rel_cam: NDArray[np.float64]  # [6] newest relative camera pose (mean of the draws)
    latency_ms: float = 0.0
    #: When this estimate integrates more than one step: ``(t_ns, pose)`` after each of them
    #: (the last is ``pose``).
    extra: list[tuple[int, NDArray[np.float64]]] = field(default_factory=list)
    selected_per_draw: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    rel_cam_draws: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 6)))
    steps: int = 1  # steps integrated by this estimate (bridges included)
    bridged: bool = False  # a gap was bridged since the previous estimate
    extrinsic_changed: bool = False  # the path was re-expressed with a new extrinsic
    iterations: int = 0  # refinement iterations run (the cap, or fewer when adaptive)
    #: ``[C]`` the policy's own weights of the newest step (an empty array: as :attr:`weights`).
    weights_raw: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @cached_property
    def quat_xyzw(self) -> NDArray[np.float64]:
        """Return the orientation of :attr:`pose` as a unit quaternion (once per estimate)."""
        return quat_xyzw_from_matrix(self.pose[:3, :3])


@dataclass
class _Step:
    enc: torch.Tensor
    imu: NDArray[np.float32]
    dt_s: float
    degraded: bool
    t_end_ns: int
    flow_px: float = 0.0
    still: bool = False  # the rest detector found the step still (runtime/rest.py)
    gyro_scale: float = 1.0  # the step's dt over the trained interval (GYRO_FOR_DT)

    @property
    def model_imu(self) -> NDArray[np.float32]:
        """Return the IMU the model sees ``[K, 6]``: the gyro scaled to the trained interval."""
        if self.gyro_scale == 1.0:
            return self.imu
        out = self.imu.copy()
        out[:, 3:] *= self.gyro_scale  # the rotation over dt, as over one trained interval
        return out


#: The covariance of one step at rest ``[6, 6]`` (camera step; 2 mm and 0.5 mrad a step): the
#: pose is held, with room for what a robot at rest still moves (a MAV on the ground, a car's
#: engine).
REST_STEP_COV = np.diag([2e-3**2] * 3 + [5e-4**2] * 3)


def _same_image(a: Any, b: Any) -> bool:
    """Return whether two prepared frames are identical (a frozen camera repeats its image)."""
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return a.shape == b.shape and bool(torch.equal(a, b))
    return bool(np.array_equal(a, b))


def _rotation(r: Any) -> NDArray[np.float64]:
    rot = np.asarray(r, dtype=np.float64)
    ok = (
        rot.shape == (3, 3)
        and np.allclose(rot @ rot.T, np.eye(3), atol=1e-6)
        and np.isclose(np.linalg.det(rot), 1.0, atol=1e-6)
    )
    if not ok:
        raise XirvioError(f'IMU rotation must be a 3x3 rotation matrix, got {rot.tolist()}')
    return rot


class Estimator:
    """Released frames -> estimates (see the module doc)."""

    def __init__(
        self,
        engine: Engine,
        t_base_cam: NDArray[np.float64] | None = None,
        iterations: int | None = None,
        samples: int = 1,
        max_imu_gap_ns: int = DEFAULT_MAX_IMU_GAP_NS,
        seed: int | None = None,
        r_base_imu: NDArray[np.float64] | None = None,
        adaptive: Adaptive | None = None,
        rest: RestSettings | None = RestSettings(),
    ) -> None:
        """Set up the estimator around ``engine`` (``rest``: None turns the rest detector off)."""
        self.engine = engine
        #: The rest detector and the gyro bias it learns (module doc); None: off.
        self.rest = (
            RestDetector(for_image_width(rest, engine.image_hw[1])) if rest is not None else None
        )
        self.iterations = as_trained(iterations, engine.iterations_trained)
        #: Adaptive iterations (``iterations`` is then the cap); None: fixed.
        self.adaptive = adaptive
        self.samples = samples
        self.max_imu_gap_ns = max_imu_gap_ns
        self.seed = seed
        cal = engine.calibration
        self.integrator = Integrator(t_base_cam, None if cal is None else cal.bias_covariance)
        #: ``[C]`` what the published weights are divided by (ones without a calibration).
        self.weights_reference = np.ones(3) if cal is None else cal.weights_reference
        self.r_base_imu = np.eye(3) if r_base_imu is None else _rotation(r_base_imu)
        self._pending_extrinsic: NDArray[np.float64] | None = None
        self._pending_imu_rotation: NDArray[np.float64] | None = None
        self._pending_camera: Intrinsics | None = None
        #: The warp of the images' camera into the model's view (None: none set yet).
        self.warp: CameraWarp | None = None
        #: Milliseconds the last frame's warp took.
        self.warp_ms = 0.0
        self.degraded_steps = self.bridged_steps = self.window_restarts = 0
        self.skipped_inferences = self.nonfinite_estimates = self.inferences = 0
        #: Frames that came more than ``GAP_INTERVALS`` frame intervals after the one before
        #: (each starts a new window), and the last 20 of those intervals [ns].
        self.gap_steps = 0
        self.rest_steps = 0  # steps integrated at rest (held, zero twist)
        self._gap_dt: deque[int] = deque(maxlen=20)
        self._imu_sum = np.zeros(3)
        self._imu_count = 0
        self._intervals: deque[int] = deque(maxlen=20)
        #: The camera's own interval [ns] when frames are picked at the trained interval (set by
        #: the runtime; 0: every frame is used, and the steps' median stands for it).
        self.camera_interval_ns = 0
        self._imu_dt: deque[int] = deque(maxlen=IMU_RATE_SAMPLES)  # recent IMU intervals [ns]
        self.reset()

    # Settings applied between frames -------------------------------------------------

    def set_extrinsic(self, t_base_cam: NDArray[np.float64]) -> None:
        """Use ``t_base_cam`` from the next frame on, for the whole path (integrator doc)."""
        self._pending_extrinsic = np.array(t_base_cam, dtype=np.float64)

    def set_imu_rotation(self, r_base_imu: NDArray[np.float64]) -> None:
        """Rotate IMU samples by ``r_base_imu`` (the IMU's orientation in base_link) from now."""
        self._pending_imu_rotation = _rotation(r_base_imu)

    def set_camera(self, camera: Intrinsics) -> None:
        """
        Warp images of ``camera`` into the model's canonical camera from the next frame on.

        Raises :class:`XirvioError` for intrinsics that are not a camera. The same camera again
        costs nothing; another one rebuilds the warp between two frames.
        """
        camera.check('camera intrinsics')
        if self.warp is None or self.warp.source != camera:
            self._pending_camera = camera

    @property
    def needs_camera(self) -> bool:
        """Return whether the model warps images into its camera (it has a canonical view)."""
        return self.engine.view is not None

    @property
    def coverage(self) -> float | None:
        """Return the share of the model's view the camera sees (None: not known)."""
        return None if self.warp is None else self.warp.coverage

    def _warped(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        view = self.engine.view
        if view is None:
            return image
        if self._pending_camera is not None:
            self.warp, self._pending_camera = CameraWarp(self._pending_camera, view), None
        if self.warp is None:
            raise XirvioError(
                'no camera intrinsics for the images yet: the model warps them into its '
                'canonical camera (camera_info topic, the camera_k parameter, or --intrinsics)'
            )
        t0 = time.perf_counter()
        out = self.warp.warp(image)
        self.warp_ms = 1e3 * (time.perf_counter() - t0)
        return out

    def _apply_pending(self) -> bool:
        changed = False
        if self._pending_extrinsic is not None:
            self.integrator.set_extrinsic(self._pending_extrinsic)
            self._pending_extrinsic, changed = None, True
        if self._pending_imu_rotation is not None:
            new = self._pending_imu_rotation
            delta = new @ self.r_base_imu.T  # re-rotate what is buffered, exactly
            self._hist = _rotate(self._hist, delta)
            for s in self._win:
                s.imu = _rotate(s.imu, delta).astype(np.float32)
            self.r_base_imu, self._pending_imu_rotation = new, None
            self._imu_sum, self._imu_count = np.zeros(3), 0
        return changed

    # State ---------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the frames and start the odometry again at identity."""
        self._last: tuple[int, Any] | None = None  # stamp and prepared image
        self._win: deque[_Step] = deque(maxlen=self.engine.steps)
        self._unintegrated = 0
        self._t_integrated: int | None = None
        self._broken = False
        self._hist_t = np.zeros(0, np.int64)
        self._hist = np.zeros((0, 6))
        self._since: list[tuple[int, NDArray[np.float64]]] = []
        self._since_degraded = self._since_bridged = self._since_extrinsic = False
        self.integrator.reset()
        if self.rest is not None:  # the gyro's bias is the sensor's: kept over a reset
            self.rest.run, self.rest.at_rest = 0, False

    def _restart_window(self) -> None:
        self._win.clear()
        self._unintegrated = 0

    def fail(self) -> None:
        """After a processing error: keep the pose, restart the window, bridge the next gap."""
        self._restart_window()
        self._broken = True

    @property
    def pending_steps(self) -> int:
        """Return the number of steps encoded but not yet integrated."""
        return self._unintegrated

    @property
    def frame_interval_ns(self) -> int:
        """Return the input's frame interval (median of the last 20), or the trained one."""
        intervals = list(self._intervals)  # a copy: stats() reads it from another thread
        if len(intervals) < 3:
            return self.engine.frame_interval_ns
        return int(np.median(intervals))

    @property
    def camera_too_slow(self) -> bool:
        """Return whether the steps are longer than the trained interval beyond the tolerance."""
        camera = self.camera_interval_ns
        if camera <= 0:
            if len(self._intervals) < 5:
                return False
            camera = self.frame_interval_ns
        return camera > (1.0 + RATE_TOLERANCE) * self.engine.frame_interval_ns

    @property
    def long_step_ns(self) -> int:
        """
        Return the step length beyond which a step is degraded (a frame the camera dropped).

        1.5 frame intervals; with frames picked from a faster camera, at least the trained
        interval and one camera interval (15 Hz alternates 67 and 133 ms steps, 12 Hz has a
        167 ms one in six: neither is a dropped frame).
        """
        trained, camera = self.engine.frame_interval_ns, self.camera_interval_ns
        if camera <= 0:
            return int(LONG_STEP_INTERVALS * self.frame_interval_ns)
        return int(max(LONG_STEP_INTERVALS * max(trained, camera), trained + camera))

    @property
    def gap_interval_s(self) -> float:
        """Return the median of the last gaps' intervals [s] (0: no gap)."""
        gaps = list(self._gap_dt)  # a copy: stats() reads it from another thread
        return float(np.median(gaps)) * 1e-9 if gaps else 0.0

    def _rate_gap_warning(self) -> str | None:
        """Return the warning when most steps are gaps of one length (a camera far too slow)."""
        if len(self._gap_dt) < 3 or self.gap_steps <= len(self._intervals):
            return None
        trained = self.engine.frame_interval_ns * 1e-9
        return (
            f'images come every {bounded_number(self.gap_interval_s, 3)} s, more than '
            f"{GAP_INTERVALS:g} times the model's training interval {bounded_number(trained, 3)}"
            ' s: every such step is a gap, bridged without the model (no estimate); a camera '
            "at the model's rate, or a model trained at this one"
        )

    @property
    def warnings(self) -> list[str]:
        """Return the problems with the input, in words (empty when none)."""
        out = []
        if self.adaptive is not None and not self.engine.adaptive_available:
            out.append(ADAPTIVE_UNAVAILABLE.format(iterations=self.iterations))
        if self.warp is not None and self.warp.coverage < COVERAGE_WARN:
            out.append(
                f"the camera sees {self.warp.coverage:.0%} of the model's canonical view "
                f"(KITTI's field of view); below {COVERAGE_WARN:.0%} the estimates lose "
                'accuracy: a wider camera, or a model trained for this one'
            )
        gap_warning = self._rate_gap_warning()
        if gap_warning is not None:
            out.append(gap_warning)
        if self.camera_too_slow:
            got, trained = self.frame_interval_ns * 1e-9, self.engine.frame_interval_ns * 1e-9
            out.append(
                f'the camera gives a frame every {bounded_number(got, 3)} s '
                f"({bounded_number(1.0 / got, 1)} Hz), slower than the model's trained "
                f'{bounded_number(trained, 3)} s ({bounded_number(1.0 / trained, 1)} Hz) by more '
                f'than {RATE_TOLERANCE:.0%}: every step is degraded, its covariance inflated; a '
                "camera at the model's rate or faster (frames are picked at its interval), or "
                'a model trained at this rate'
            )
        if self._imu_count >= IMU_CHECK_SAMPLES:
            mean = self._imu_sum / self._imu_count
            sigma = np.abs(mean - self.engine.imu_mean[:3]) / self.engine.imu_std[:3]
            off = np.abs(mean - self.engine.imu_mean[:3])
            if np.any((sigma > IMU_SIGMA_WARN) & (off > IMU_ABS_WARN_MPS2)):
                out.append(
                    'mean specific force ['
                    + ', '.join(bounded_number(v, 1) for v in mean)
                    + f"] m/s^2 is {bounded_number(sigma.max(), 0)} sigma off the model's "
                    f'training data: is the IMU rotated into {self.engine.imu_convention} '
                    '(imu_extrinsic or TF)?'
                )
        return out

    # IMU -----------------------------------------------------------------------------

    def _add_imu(self, item: FrameItem) -> None:
        if item.imu_t_ns.size == 0:
            return
        rotated = _rotate(np.asarray(item.imu, np.float64), self.r_base_imu)
        stamps = np.concatenate([self._hist_t[-1:], np.sort(item.imu_t_ns)])
        self._imu_dt.extend(int(d) for d in np.diff(stamps) if d > 0)
        self._imu_sum += rotated[:, :3].sum(axis=0)
        self._imu_count += rotated.shape[0]
        t = np.concatenate([self._hist_t, item.imu_t_ns])
        v = np.concatenate([self._hist, rotated])
        t, idx = np.unique(t, return_index=True)
        keep = t >= t[-1] - IMU_KEEP_NS  # bounded whatever the images do
        self._hist_t, self._hist = t[keep], v[idx][keep]

    def _covers(self, t0: int, t1: int) -> bool:
        h = self._hist_t
        return h.size >= 2 and h[0] <= t0 and h[-1] >= t1

    def _step_imu(self, t0: int, t1: int, missing: bool) -> tuple[NDArray[np.float32], bool]:
        if missing or not self._covers(t0, t1):
            # No IMU for this step: the model gets the last sample held (it needs an input),
            # and the step is degraded.
            last = self._hist[-1] if self._hist.shape[0] else self.engine.imu_mean
            return np.tile(np.asarray(last, np.float32), (self.engine.k, 1)), True
        imu, gap = resample_step(self._hist_t, self._hist, t0, t1, self.engine.k)
        return imu, gap > self.imu_gap_limit_ns

    @property
    def imu_gap_limit_ns(self) -> int:
        """
        Return the IMU gap that marks a step degraded.

        ``max_imu_gap_ns``, or 1.5 times the IMU's own median sample interval when that is
        longer: a 10 Hz IMU (KITTI raw synced drives; the model is trained with it too) is a
        known rate, and only a gap beyond its own interval is one.
        """
        if not self._imu_dt:
            return self.max_imu_gap_ns
        return max(self.max_imu_gap_ns, int(1.5 * float(np.median(list(self._imu_dt)))))

    def _trim_imu(self, t_ns: int) -> None:
        keep = max(int(np.searchsorted(self._hist_t, t_ns, side='right')) - 1, 0)
        self._hist_t, self._hist = self._hist_t[keep:], self._hist[keep:]

    def _gyro_rotation(self, t0: int, t1: int) -> NDArray[np.float64] | None:
        """Return the base rotation from ``t0`` to ``t1`` by the gyro (None: no IMU cover)."""
        if not self._covers(t0, t1):
            return None
        return gyro_rotation(self._hist_t, self._hist, t0, t1)

    # Frames --------------------------------------------------------------------------

    def process(self, item: FrameItem, infer: bool = True) -> Estimate | None:
        """
        Take one frame; an estimate when the model ran on a full window.

        ``infer=False`` encodes the frame and leaves inference to a later frame (at most until
        the oldest step not integrated would leave the window).
        """
        began = time.perf_counter()
        if item.reset:
            self.reset()
        self._since_extrinsic |= self._apply_pending()
        self._add_imu(item)
        prepared = self.engine.prepare(self._warped(item.image))
        if self._last is None and self._t_integrated is None:  # the very first frame
            self._last, self._t_integrated = (item.t_ns, prepared), item.t_ns
            self._trim_imu(item.t_ns)
            return None
        if self._is_gap(item):
            if self._last is not None and item.dropped_before > 0:
                dt_ns = (item.t_ns - self._last[0]) // (item.dropped_before + 1)
                self._intervals.append(dt_ns)
            elif self._last is not None and not self._broken:  # a jump in the stamps
                self.gap_steps += 1
                self._gap_dt.append(item.t_ns - self._last[0])
            self._bridge(item.t_ns)
            self._last = (item.t_ns, prepared)
            return None
        t_prev, img_prev = self._last  # type: ignore[misc]
        dt_ns = item.t_ns - t_prev
        imu, bad = self._step_imu(t_prev, item.t_ns, item.imu_missing)
        bad = bad or dt_ns > self.long_step_ns
        self._intervals.append(dt_ns)
        bad = bad or self.camera_too_slow
        enc = self.engine.encode_prepared(img_prev, prepared)
        still = False
        if self.rest is not None:  # the raw IMU decides; the model sees it without the bias
            repeated = _same_image(img_prev, prepared)
            self.rest.update(imu, self.engine.last_flow_px, repeated)
            still = self.rest.run > 0  # this step was still
            still = still and not bad
            imu = self.rest.bias.removed(imu)
        step = _Step(enc, imu, dt_ns * 1e-9, bad, item.t_ns, self.engine.last_flow_px, still)
        ratio = dt_ns / self.engine.frame_interval_ns
        if GYRO_FOR_DT and abs(ratio - 1.0) > GYRO_SCALE_BEYOND:
            step.gyro_scale = ratio
        self._win.append(step)
        self._unintegrated += 1
        self._last = (item.t_ns, prepared)
        self._trim_imu(item.t_ns)
        full = len(self._win) == self.engine.steps
        if not full or not (infer or self._unintegrated >= self.engine.steps):
            self.skipped_inferences += int(full)
            return None
        return self._infer(item.t_ns, began)

    def _is_gap(self, item: FrameItem) -> bool:
        if self._broken or self._last is None or item.dropped_before > 0:
            return True
        dt = item.t_ns - self._last[0]
        return dt > GAP_INTERVALS * self.frame_interval_ns

    def _bridge(self, t_ns: int) -> None:
        """Integrate the motion from the last integrated frame to ``t_ns`` (module doc)."""
        if self._unintegrated and len(self._win) == self.engine.steps:
            try:  # the window's steps first, while they are still consecutive
                self._infer(self._win[-1].t_end_ns, time.perf_counter(), publish=False)
            except (XirvioError, FloatingPointError):
                pass
        self._restart_window()
        self._broken = False
        t0 = self._t_integrated if self._t_integrated is not None else t_ns
        dt_s = (t_ns - t0) * 1e-9
        rot = self._gyro_rotation(t0, t_ns)
        turn_std = BRIDGE_TURN_STD_RPS if rot is not None else BRIDGE_NO_GYRO_TURN_STD_RPS
        step, cov = bridge_step(self.integrator.twist, rot, dt_s, BRIDGE_SPEED_STD_MPS, turn_std)
        pose, *_ = self.integrator.step_base(step, dt_s, cov)
        self._t_integrated = t_ns
        self._trim_imu(t_ns)
        self.window_restarts += 1
        self.bridged_steps += 1
        self.degraded_steps += 1
        self._since = self._since[-MAX_SINCE:] + [(t_ns, pose)]  # bounded without estimates
        self._since_degraded = self._since_bridged = True

    def _infer(self, t_ns: int, began: float, publish: bool = True) -> Estimate | None:
        if self.seed is not None:
            torch.manual_seed(self.seed + self.inferences)
        steps = list(self._win)
        draws = self.engine.infer(
            torch.stack([s.enc for s in steps]),
            np.stack([s.model_imu for s in steps]),
            self.iterations,
            self.samples,
            self.adaptive if self.engine.adaptive_available else None,
        )
        self.inferences += 1
        if not (np.isfinite(draws.poses).all() and np.isfinite(draws.weights).all()):
            self.nonfinite_estimates += 1
            raise FloatingPointError('the model returned a non-finite pose or weight')
        todo = range(self.engine.steps - self._unintegrated, self.engine.steps)
        integ = self.integrator
        snapshot = (integ.cam_path, integ.cam_cov, integ.cam_cross, integ.twist)
        moments = [draws.moments(0, s) for s in todo]  # the steps not integrated yet
        calibrated = self._calibrated_covariances(draws, steps, todo, moments)
        outs = []
        resting = self.rest is not None and self.rest.at_rest
        for k, s in enumerate(todo):  # the last step is always among them
            mean, cov = moments[k]  # [6], [6, 6]
            if calibrated is not None:
                cov = calibrated[k]
            if resting and steps[s].still:  # a zero-velocity update: the pose is held
                self.rest_steps += 1
                outs.append(integ.step(np.zeros(6), steps[s].dt_s, REST_STEP_COV, False, True))
                continue
            outs.append(
                integ.step(mean, steps[s].dt_s, cov, steps[s].degraded, calibrated is not None)
            )
        if not all(np.isfinite(o[0]).all() and np.isfinite(o[1]).all() for o in outs):
            integ.cam_path, integ.cam_cov, integ.cam_cross, integ.twist = snapshot
            self.nonfinite_estimates += 1
            raise FloatingPointError('integrating the model output gave a non-finite pose')
        bad = [steps[s].degraded for s in todo]
        self.degraded_steps += sum(bad)
        self._since += [(steps[s].t_end_ns, o[0]) for s, o in zip(todo, outs, strict=True)]
        self._since_degraded |= any(bad)
        self._unintegrated = 0
        self._t_integrated = t_ns
        if not publish:
            return None
        pose, pose_cov, twist, twist_cov = outs[-1]
        weights = draws.mean_weights[0, :, -1]  # [C] of the newest step
        est = Estimate(
            t_ns=t_ns,
            pose=pose,
            pose_cov=pose_cov,
            twist=twist,
            twist_cov=twist_cov,
            weights=weights / self.weights_reference,
            weights_raw=weights,
            selected=int(draws.most_selected[0]),
            scores=draws.mean_scores[0],
            degraded=self._since_degraded,
            rel_cam=mean,  # the last step's
            latency_ms=1e3 * (time.perf_counter() - began),
            extra=self._since if len(self._since) > 1 else [],
            selected_per_draw=draws.selected[0],
            rel_cam_draws=draws.poses[0, :, -1].astype(np.float64),
            steps=len(self._since),
            bridged=self._since_bridged,
            extrinsic_changed=self._since_extrinsic,
            iterations=draws.iterations,
        )
        self._since = []
        self._since_degraded = self._since_bridged = self._since_extrinsic = False
        return est

    def _calibrated_covariances(
        self,
        draws: Draws,
        steps: list[_Step],
        todo: range,
        moments: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    ) -> NDArray[np.float64] | None:
        """Return the calibrated covariance ``[T, 6, 6]`` of the ``todo`` steps (None: none)."""
        cal = self.engine.calibration
        if cal is None:
            return None
        spread = float(score_spread(draws.scores[0]).mean())  # over the draws' [M, I]
        todo_steps = [steps[s] for s in todo]
        gyro = gyro_turn_rad(
            np.stack([st.imu[:, 3:] for st in todo_steps]), [st.dt_s for st in todo_steps]
        )
        features = step_features(
            np.stack([mean for mean, _ in moments]),  # [T, 6]
            gyro,
            draws.mean_weights[0][:, list(todo)].T,  # [T, C]
            np.array([st.flow_px for st in todo_steps]),
            np.full(len(todo_steps), spread),
        )
        return cal.step_covariance(features)


def bounded_number(value: float, decimals: int) -> str:
    """
    Return ``value`` with ``decimals`` decimals, or in 3 significant digits when large.

    The numbers of :meth:`Estimator.warnings` are so written: an IMU of 1e300 m/s^2 stays one
    short word, not 300 digits.
    """
    v = float(value)
    return f'{v:.{decimals}f}' if abs(v) < 1e6 else f'{v:.3g}'


def _rotate(samples: NDArray[Any], rot: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotate ``[..., 6]`` IMU samples (accel and gyro) by ``rot``."""
    s = np.asarray(samples, dtype=np.float64)
    return np.concatenate([s[..., :3] @ rot.T, s[..., 3:] @ rot.T], axis=-1)
