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
The runtime the node drives: synchroniser, bounded handoff, worker thread, statistics.

:class:`VioRuntime` takes stamps and numpy arrays (``add_image``, ``add_imu``) from any thread.
Released frames go to a worker thread through a short queue (or, with ``threaded=False``, are
queued and all processed by :meth:`poll`, as ``xirvio replay`` does).

Frames are picked at the model's trained interval before they are queued
(:class:`~xirvio_ros.core.frames.FrameSelector`: from a 20 Hz camera every second frame, from
30 Hz every third, from 15 Hz the nearest to each multiple of 0.1 s); a frame not picked costs
nothing (no warp, no flow, no encoding), and its IMU samples go with the next picked frame. The
counts are in :meth:`VioRuntime.stats` (camera interval, used interval, frames skipped).

The worker encodes every picked
frame, so windows are always made of consecutive frames, and skips only the inference of a frame
while newer frames wait (the next inference integrates the skipped steps; see
:mod:`~xirvio_ros.runtime.estimator`). Only when even encoding falls ``MAX_PENDING`` frames
behind are the waiting frames dropped, all of them (counted; their IMU samples go with the new
frame, and the gap is bridged, degraded), so the node never builds a backlog, and the frames
after the drop are consecutive again and make windows (dropping one frame at a time would leave
a gap before every frame under a sustained overload). Estimates go to the
callback; a non-finite one never does.

A message is checked where it enters: the caller drops one that cannot be used and counts it
(:meth:`VioRuntime.drop`, by reason, a warning at most once a second:
:class:`~xirvio_ros.runtime.sync.Drops`), and :meth:`VioRuntime.add_image` drops and counts an
image whose stamp is not after the previous ones. A message never stops the runtime.

A processing error does not reset the odometry: the pose is kept, the frame skipped, the error
counted, and the motion to the next frame bridged (degraded). Only a backward stamp jump of
more than a second (a bag that loops) restarts at identity.

:meth:`stats` gives a snapshot for diagnostics: input and output rates, latency, drops, skipped
inferences, bridged and degraded steps, resets, errors, the synchroniser's counters, the frame
interval against the training one, the current policy weights and warnings in words, the
iterations each estimate ran (adaptive iterations: fewer than the cap) and each frame's
processing time, mean and maximum (the headroom against the frame interval).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
import math
from pathlib import Path
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from xirvio_ros.core.camera import Intrinsics
from xirvio_ros.core.frames import FrameSelector
from xirvio_ros.core.imu import DEFAULT_MAX_IMU_GAP_NS
from xirvio_ros.core.options import Adaptive
from xirvio_ros.runtime.engine import Engine
from xirvio_ros.runtime.estimator import Estimate, Estimator
from xirvio_ros.runtime.rest import RestSettings
from xirvio_ros.runtime.sync import Drops, FrameItem, Synchronizer


#: Released frames waiting for the worker before the oldest is dropped.
MAX_PENDING = 6


@dataclass(frozen=True)
class RuntimeConfig:
    """
    Runtime settings (the node's parameters map onto these).

    ``t_base_cam`` is the camera's pose in base_link (``[4, 4]``), ``r_base_imu`` the IMU's
    orientation in base_link (``[3, 3]``): IMU samples are rotated by it into the model's
    convention, x forward, y left, z up (KITTI OXTS). None: identity. The runtime keeps copies
    of its own, as :meth:`VioRuntime.set_extrinsic` and :meth:`VioRuntime.set_imu_rotation` do.
    """

    model_path: Path
    device: str = 'auto'
    iterations: int | None = None
    mc_samples: int = 1
    max_imu_gap_ns: int = DEFAULT_MAX_IMU_GAP_NS
    t_base_cam: NDArray[np.float64] | None = None
    seed: int | None = None
    threaded: bool = True
    r_base_imu: NDArray[np.float64] | None = None
    #: The images' camera, if known at the start (else :meth:`VioRuntime.set_camera` later).
    camera: Intrinsics | None = None
    #: Adaptive iterations (``iterations`` is the cap); None: a fixed count.
    adaptive: Adaptive | None = None
    #: Run G_T's iterations by the native kernel where it can (:mod:`xirvio_ros.modelfile.native`).
    native_iterations: bool = True
    #: Hold the pose at rest and learn the gyro's bias there (:mod:`xirvio_ros.runtime.rest`).
    rest_detection: bool = True
    #: Pick frames at the model's trained interval (:mod:`xirvio_ros.core.frames`); False: use
    #: every frame as it comes (a camera at another rate then biases the steps).
    frame_selection: bool = True


@dataclass
class RuntimeStats:
    """A snapshot for diagnostics."""

    images: int
    imu: int
    released: int
    processed: int
    estimates: int
    dropped_frames: int
    duplicate_images: int
    late_images: int
    duplicate_imu: int
    late_imu: int
    invalid_imu: int
    resets: int
    degraded_steps: int
    errors: int
    image_rate_hz: float
    estimate_rate_hz: float
    latency_ms: float
    flow_ms: float
    infer_ms: float
    weights: tuple[float, float, float]
    last_error: str
    iterations: int = 0
    mc_samples: int = 1
    skipped_inferences: int = 0
    bridged_steps: int = 0
    window_restarts: int = 0
    nonfinite_estimates: int = 0
    frame_interval_s: float = 0.0
    trained_frame_interval_s: float = 0.0
    warnings: tuple[str, ...] = field(default_factory=tuple)
    #: Share of the model's canonical view the camera sees (-1: not known yet or no view).
    view_coverage: float = -1.0
    #: The camera the images are warped from, in words ('' : none).
    camera: str = ''
    warp_ms: float = 0.0
    #: Adaptive iterations in words: 'off', the settings, or why they are unavailable.
    adaptive: str = 'off'
    #: Iterations run per estimate, mean of the last 50 (the count itself when fixed).
    iterations_used: float = 0.0
    #: Processing time of a frame (warp, flow, encoding, inference when it ran), mean and
    #: maximum of the last 50 frames [ms]: the headroom against the frame interval.
    processing_ms: float = 0.0
    processing_max_ms: float = 0.0
    #: What runs G_T's iterations: 'native', or 'torchscript (why not native)'.
    iterations_backend: str = ''
    #: Messages dropped where they entered, by reason (:class:`~xirvio_ros.runtime.sync.Drops`).
    dropped_messages: dict[str, int] = field(default_factory=dict)
    #: The last of them, in words (topic, stamp, reason), and how long ago [s] (inf: none).
    last_dropped: str = ''
    since_dropped_s: float = math.inf
    #: Frames more than 3 frame intervals after the one before (each starts a new window),
    #: and the median of those intervals [s].
    gap_steps: int = 0
    gap_interval_s: float = 0.0
    #: The rest detector (:mod:`xirvio_ros.runtime.rest`): on, at rest now, steps held at rest,
    #: the stops seen, and the gyro's bias learnt at rest [rad/s] (None: no rest yet).
    rest_detection: bool = False
    at_rest: bool = False
    rest_steps: int = 0
    stops: int = 0
    gyro_bias_rps: tuple[float, float, float] | None = None
    #: The camera's own frame interval (median of the last 20 frames) [s] (0: not known yet),
    #: and the frames not picked at the model's trained interval (:mod:`xirvio_ros.core.frames`).
    camera_interval_s: float = 0.0
    skipped_frames: int = 0
    #: Lone messages stamped far ahead of their stream, dropped (:mod:`~xirvio_ros.runtime.sync`).
    ahead_images: int = 0
    ahead_imu: int = 0

    def as_dict(self) -> dict[str, object]:
        """Return the snapshot as plain values."""
        return asdict(self)


def _merge(old: FrameItem, new: FrameItem) -> FrameItem:
    t = np.concatenate([old.imu_t_ns, new.imu_t_ns])
    v = np.concatenate([old.imu, new.imu])
    new.imu_t_ns, new.imu = t, v
    new.reset = new.reset or old.reset
    new.dropped_before = old.dropped_before + new.dropped_before + 1
    return new


def _carry_over(skipped: FrameItem, new: FrameItem) -> FrameItem:
    """Give ``new`` the IMU samples (and reset) of a frame not picked before it."""
    new.imu_t_ns = np.concatenate([skipped.imu_t_ns, new.imu_t_ns])
    new.imu = np.concatenate([skipped.imu, new.imu])
    new.reset = new.reset or skipped.reset
    new.dropped_before += skipped.dropped_before
    return new


def _matrix(matrix: ArrayLike | None) -> NDArray[np.float64] | None:
    return None if matrix is None else np.array(matrix, dtype=np.float64)


class VioRuntime:
    """ROS-free odometry: feed stamps and arrays, get :class:`Estimate` callbacks."""

    def __init__(
        self,
        cfg: RuntimeConfig,
        on_estimate: Callable[[Estimate], None] | None = None,
        engine: Engine | None = None,
        drops: Drops | None = None,
    ) -> None:
        """
        Load the model (a bad one raises :class:`XirvioError`) and start the worker.

        ``engine``: the model of ``cfg`` already loaded (replay loads it before it reads the bag,
        so that a bad model is refused before any work); None loads it here. ``drops``: where
        dropped messages are counted (replay's, which counts from the bag's first message on);
        None: a new one.
        """
        self.cfg = cfg
        if engine is None:
            engine = Engine(cfg.model_path, cfg.device, native=cfg.native_iterations)
        self.engine = engine
        self.estimator = Estimator(
            self.engine,
            _matrix(cfg.t_base_cam),
            cfg.iterations,
            cfg.mc_samples,
            cfg.max_imu_gap_ns,
            cfg.seed,
            _matrix(cfg.r_base_imu),
            adaptive=cfg.adaptive,
            rest=RestSettings() if cfg.rest_detection else None,
        )
        if cfg.camera is not None:
            self.estimator.set_camera(cfg.camera)
        self.on_estimate = on_estimate
        self.sync = Synchronizer()
        #: The frame selection at the trained interval (None: every frame is used).
        self.selector = FrameSelector(engine.frame_interval_ns) if cfg.frame_selection else None
        self._carry: FrameItem | None = None  # the IMU of frames not picked, for the next one
        self.drops = Drops() if drops is None else drops
        self._lock = threading.Lock()
        self._queue: deque[FrameItem] = deque()
        self._wake = threading.Condition(self._lock)
        self._stop = False
        self.processed = self.estimates = self.dropped = self.errors = 0
        self.last_error = ''
        self._img_times: deque[float] = deque(maxlen=50)
        self._est_times: deque[float] = deque(maxlen=50)
        self._latency: deque[float] = deque(maxlen=50)
        self._processing: deque[float] = deque(maxlen=50)  # ms a processed frame took
        self._iterations_run: deque[int] = deque(maxlen=50)
        self._weights = (1.0, 1.0, 1.0)
        self._thread: threading.Thread | None = None
        if cfg.threaded:
            self._thread = threading.Thread(target=self._run, name='xirvio-worker', daemon=True)
            self._thread.start()

    # Inputs (any thread) ---------------------------------------------------------------

    def add_imu(self, t_ns: int, sample: NDArray[np.float64]) -> None:
        """Take one IMU sample ``[ax, ay, az, wx, wy, wz]`` at ``t_ns`` (in the IMU's frame)."""
        with self._lock:
            self.sync.add_imu(t_ns, sample)
            self._release()

    def add_image(
        self, t_ns: int, image: NDArray[np.uint8], source: str = 'image',
        now_s: float | None = None,
    ) -> str | None:  # fmt: skip
        """
        Take one image (RGB ``[H, W, 3]`` or gray ``[H, W]``) at ``t_ns`` (from ``source``).

        An image whose stamp repeats or precedes one already taken is dropped and counted (by
        less than a second: a jump further back restarts, see the synchroniser); the return is
        then the warning to log (at most one a second: :meth:`drop`), else None.
        """
        with self._lock:
            self._img_times.append(time.monotonic())
            reason = self.sync.add_image(t_ns, image)
            self._release()
            if reason is None:
                return None
            return self.drops.add(reason, source, t_ns, now_s=now_s)

    def drop(
        self, reason: str, source: str, t_ns: int | None, detail: str = '',
        now_s: float | None = None,
    ) -> str | None:  # fmt: skip
        """
        Count one message dropped where it entered (any thread); the warning to log, or None.

        ``reason`` is what it is counted under (``image: step 7 < width*channels 384``),
        ``source`` where it came from (``the message on /cam/image_raw``), ``detail`` the
        rest; a warning comes at most once a second (:class:`Drops`).
        """
        with self._lock:
            return self.drops.add(reason, source, t_ns, detail, now_s)

    def set_extrinsic(self, t_base_cam: NDArray[np.float64]) -> None:
        """
        Set the camera's pose in the base frame ``[4, 4]`` (for example once TF has it).

        It takes effect between two frames, never during one, and re-expresses the whole path
        so far (the next estimate says ``extrinsic_changed``; see the integrator's doc).
        """
        with self._lock:
            self.estimator.set_extrinsic(np.asarray(t_base_cam, dtype=np.float64))

    def set_camera(self, camera: Intrinsics) -> None:
        """
        Set the images' camera (from ``camera_info``, a parameter or a bag).

        Images are warped from it into the model's canonical camera; a new one takes effect
        between two frames. Raises :class:`XirvioError` for intrinsics that are not a camera.
        """
        with self._lock:
            self.estimator.set_camera(camera)

    @property
    def needs_camera(self) -> bool:
        """Return whether images need their camera's intrinsics (the model has a view)."""
        return self.estimator.needs_camera

    def set_imu_rotation(self, r_base_imu: NDArray[np.float64]) -> None:
        """
        Set the IMU's orientation in the base frame ``[3, 3]`` (from TF or ``imu_extrinsic``).

        Samples are rotated by it into the model's IMU convention (x forward, y left, z up);
        it takes effect between two frames, buffered samples included. Raises
        :class:`XirvioError` for a matrix that is not a rotation.
        """
        with self._lock:
            self.estimator.set_imu_rotation(np.asarray(r_base_imu, dtype=np.float64))

    def set_iterations(self, iterations: int) -> None:
        """Change the iteration count from the next window on."""
        self.estimator.iterations = int(iterations)

    def set_samples(self, samples: int) -> None:
        """Change the Monte-Carlo samples from the next window on."""
        self.estimator.samples = int(samples)

    def set_adaptive(self, adaptive: Adaptive | None) -> None:
        """Use adaptive iterations (None: the fixed count) from the next window on."""
        self.estimator.adaptive = adaptive

    def set_max_imu_gap_ns(self, gap_ns: int) -> None:
        """Change the IMU gap that marks a step degraded, from the next window on."""
        self.estimator.max_imu_gap_ns = int(gap_ns)

    def reset(self) -> None:
        """Forget everything (for example after a backward clock jump)."""
        with self._lock:
            self.sync.reset()
            self._queue.clear()
            self._carry = None
            if self.selector is not None:
                self.selector.reset()

    def flush(self) -> None:
        """Release every buffered image now (the end of a bag: those without IMU, degraded)."""
        with self._lock:
            self._release(flush=True)

    def _release(self, flush: bool = False) -> None:
        for ready in self.sync.ready(flush):
            item = self._picked(ready)
            if item is None:
                continue
            if self.cfg.threaded and len(self._queue) >= MAX_PENDING:
                self.dropped += len(self._queue)
                while self._queue:
                    item = _merge(self._queue.pop(), item)
            self._queue.append(item)
        if self._queue:
            self._wake.notify()

    def _picked(self, item: FrameItem) -> FrameItem | None:
        """Return ``item`` when it is used at the trained interval (with the IMU carried)."""
        if self.selector is None:
            return item
        if item.reset:  # a jump back: what was carried belongs to the old stream
            self.selector.reset()
            self._carry = None
        if self._carry is not None:
            item, self._carry = _carry_over(self._carry, item), None
        if self.selector.keep(item.t_ns):
            self.estimator.camera_interval_ns = self.selector.camera_interval_ns
            return item
        self._carry = item
        return None

    @property
    def queued_frames(self) -> int:
        """Return the number of released frames waiting for the worker."""
        with self._lock:
            return len(self._queue)

    # Processing ----------------------------------------------------------------------

    def poll(self) -> list[Estimate]:
        """Process every released frame now (unthreaded mode: nothing is dropped or skipped)."""
        out = []
        while True:
            with self._lock:
                item = self._queue.popleft() if self._queue else None
            if item is None:
                return out
            est = self._process(item, infer=True)
            if est is not None:
                out.append(est)

    def _process(self, item: FrameItem, infer: bool) -> Estimate | None:
        began = time.perf_counter()
        try:
            est = self.estimator.process(item, infer=infer)
            self._processing.append(1e3 * (time.perf_counter() - began))
        except FloatingPointError:  # counted by the estimator as non-finite
            self.estimator.fail()
            return None
        except Exception as exc:  # keep the node and the pose; the error shows in diagnostics
            self.errors += 1
            self.last_error = f'frame stamped {item.t_ns} ns: {type(exc).__name__}: {exc}'
            self.estimator.fail()
            return None
        self.processed += 1
        if est is None:
            return None
        self.estimates += 1
        self._est_times.append(time.monotonic())
        self._latency.append(est.latency_ms)
        self._iterations_run.append(est.iterations)
        self._weights = tuple(float(w) for w in est.weights)  # type: ignore[assignment]
        if self.on_estimate is not None:
            self.on_estimate(est)
        return est

    def _run(self) -> None:
        while True:
            with self._lock:
                while not self._queue and not self._stop:
                    self._wake.wait(timeout=0.5)
                if self._stop:
                    return
                item = self._queue.popleft()
                more = bool(self._queue)
            self._process(item, infer=not more)

    def close(self) -> None:
        """Stop the worker thread."""
        with self._lock:
            self._stop = True
            self._wake.notify()
        if self._thread is not None:
            self._thread.join(timeout=5)

    # Diagnostics ---------------------------------------------------------------------

    @staticmethod
    def _rate(times: deque[float]) -> float:
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    def stats(self) -> RuntimeStats:
        """Return a snapshot of the counters (see the module doc)."""
        s = self.sync.stats
        t = self.engine.timing
        e = self.estimator
        runs, processing = list(self._iterations_run), list(self._processing)  # copies
        with self._lock:  # the inputs' threads count drops
            dropped, last_dropped = dict(self.drops.counts), self.drops.last
        return RuntimeStats(
            images=s.images,
            imu=s.imu,
            released=s.released,
            processed=self.processed,
            estimates=self.estimates,
            dropped_frames=self.dropped,
            duplicate_images=s.duplicate_images,
            late_images=s.late_images,
            duplicate_imu=s.duplicate_imu,
            late_imu=s.late_imu,
            invalid_imu=s.invalid_imu,
            ahead_images=s.ahead_images,
            ahead_imu=s.ahead_imu,
            resets=s.resets,
            degraded_steps=e.degraded_steps,
            errors=self.errors,
            image_rate_hz=self._rate(self._img_times),
            estimate_rate_hz=self._rate(self._est_times),
            latency_ms=float(np.mean(self._latency)) if self._latency else 0.0,
            flow_ms=t.flow_ms,
            infer_ms=t.infer_ms,
            weights=self._weights,
            last_error=self.last_error,
            iterations=e.iterations,
            mc_samples=e.samples,
            skipped_inferences=e.skipped_inferences,
            bridged_steps=e.bridged_steps,
            window_restarts=e.window_restarts,
            nonfinite_estimates=e.nonfinite_estimates,
            frame_interval_s=e.frame_interval_ns * 1e-9,
            trained_frame_interval_s=self.engine.frame_interval_ns * 1e-9,
            warnings=tuple(e.warnings),
            view_coverage=-1.0 if e.coverage is None else e.coverage,
            camera=_camera_words(e.warp.source) if e.warp is not None else '',
            warp_ms=e.warp_ms,
            adaptive=self._adaptive_words(),
            iterations_used=float(np.mean(runs)) if runs else 0.0,
            processing_ms=float(np.mean(processing)) if processing else 0.0,
            processing_max_ms=max(processing, default=0.0),
            iterations_backend=self._backend_words(),
            dropped_messages=dropped,
            last_dropped=last_dropped,
            since_dropped_s=self.drops.since_s(),
            gap_steps=e.gap_steps,
            gap_interval_s=e.gap_interval_s,
            **self._rest_stats(),
            **self._selection_stats(),
        )

    def _selection_stats(self) -> dict[str, Any]:
        sel = self.selector
        if sel is None:
            return {}
        return {'camera_interval_s': sel.camera_interval_ns * 1e-9, 'skipped_frames': sel.skipped}

    def _rest_stats(self) -> dict[str, Any]:
        rest = self.estimator.rest
        if rest is None:
            return {}
        bias = tuple(float(v) for v in rest.bias.value) if rest.bias.known else None
        return {
            'rest_detection': True,
            'at_rest': rest.at_rest,
            'rest_steps': self.estimator.rest_steps,
            'stops': rest.stops,
            'gyro_bias_rps': bias,
        }

    def _backend_words(self) -> str:
        if self.engine.native is not None:
            return 'native'
        return f'torchscript ({self.engine.native_reason})'

    def _adaptive_words(self) -> str:
        adaptive = self.estimator.adaptive
        if adaptive is None:
            return 'off'
        if not self.engine.adaptive_available:
            return 'unavailable (the model file was exported before adaptive iterations)'
        return adaptive.describe()


def _camera_words(cam: Intrinsics) -> str:
    text = (
        f'{cam.width}x{cam.height} fx {cam.fx:.1f} fy {cam.fy:.1f} cx {cam.cx:.1f} cy {cam.cy:.1f}'
    )
    if cam.fisheye:
        return text + ' fisheye (equidistant)'
    return text + (' with distortion' if any(cam.distortion) else '')
