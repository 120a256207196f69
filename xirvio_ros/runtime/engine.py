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
Engine: the exported model, its flow backend, and the per-frame estimator.

:class:`Engine` loads a ``.ts`` file (refusing metadata the runtime cannot use), picks the device
(``auto``: CUDA when available), warms up, and offers ``encode_pair`` (one flow and one encoding
per new frame) and ``infer`` (with the run-time iteration count and Monte-Carlo samples).

:class:`Estimator` turns released frames into estimates: it keeps the last frame, the encodings
and resampled IMU of the last S steps (so each frame costs one flow computation), runs the
model once a window is full, and integrates the newest step (all S steps for the first window,
as the offline evaluation does). A step whose IMU has a gap longer than ``max_imu_gap_ns``, or
no IMU at all, is marked degraded.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
import torch
from xirvio_ros.errors import XirvioError
from xirvio_ros.export import load_exported
from xirvio_ros.model.dis_flow import DisFlow, to_gray
from xirvio_ros.runtime.imu import DEFAULT_MAX_IMU_GAP_NS, resample_step
from xirvio_ros.runtime.integrator import Integrator
from xirvio_ros.runtime.sync import FrameItem


def pick_device(name: str, index: int = 0) -> torch.device:
    """``auto`` (CUDA when available), ``cpu`` or ``cuda``; ``index`` picks the GPU."""
    if name not in ('auto', 'cpu', 'cuda'):
        raise XirvioError(f'device {name!r}: expected auto, cpu or cuda')
    if name == 'cpu' or (name == 'auto' and not torch.cuda.is_available()):
        return torch.device('cpu')
    if not torch.cuda.is_available():
        raise XirvioError('device cuda: no CUDA device is available; use auto or cpu')
    return torch.device('cuda', index)


@dataclass
class Timing:
    """Milliseconds of the last frame's stages."""

    flow_ms: float = 0.0
    encode_ms: float = 0.0
    infer_ms: float = 0.0


class Engine:
    """The exported model behind the runtime."""

    def __init__(self, model_path: str | Path, device: str = 'auto', warmup: bool = True) -> None:
        """Load and check ``model_path``; raise :class:`XirvioError` with the reason if bad."""
        self.module, self.meta = load_exported(model_path)
        self.device = pick_device(device)
        self.module = self.module.to(self.device).eval()
        # Freezing inlines the weights as constants: about 30 % faster inference on a CPU.
        self.module = torch.jit.freeze(
            self.module, preserved_attrs=['infer', 'encode_flow', 'encode_pair']
        )
        self.steps = int(self.meta['window_frames']) - 1
        self.k = int(self.meta['imu_samples_per_step'])
        self.width = int(self.meta['feature_width'])
        self.iterations_trained = int(self.meta['iterations_trained'])
        backend = self.meta['flow_backend']
        self.backend = backend['name']
        self.image_hw = tuple(self.meta['image_size'])
        self.flow_hw = tuple(backend.get('flow_size', self.image_hw))
        self.dis = DisFlow(backend.get('preset', 'medium')) if self.backend == 'dis' else None
        self.timing = Timing()
        if warmup:
            self.warm_up()

    def warm_up(self) -> None:
        """Run every path once so the first real frame is not slow."""
        img = np.zeros((*self.image_hw, 3), dtype=np.uint8)
        self.encode_pair(img, img)
        self.infer(torch.zeros(self.steps, self.width), np.zeros((self.steps, self.k, 6)), 1, 1)

    def prepare(self, image: NDArray[np.uint8]) -> Any:
        """
        Return what the flow backend takes of one image: gray for ``dis``, a uint8 tensor for RAFT.

        Done once per frame; the frame is then the second image of one pair and the first of
        the next.
        """
        if self.dis is not None:
            return to_gray(image)
        return _rgb_tensor(image).to(self.device)

    def encode_pair(self, img0: NDArray[np.uint8], img1: NDArray[np.uint8]) -> torch.Tensor:
        """Visual encoding ``[N_C]`` of the motion from ``img0`` to ``img1``."""
        return self.encode_prepared(self.prepare(img0), self.prepare(img1))

    def encode_prepared(self, a: Any, b: Any) -> torch.Tensor:
        """:meth:`encode_pair` of two :meth:`prepare` results."""
        t0 = time.perf_counter()
        with torch.no_grad():
            if self.dis is not None:
                flow = self.dis(a, b, self.flow_hw, self.image_hw)
                t1 = time.perf_counter()
                x = torch.from_numpy(flow).unsqueeze(0).to(self.device)
                enc = self.module.encode_flow(x)[0]
            else:
                t1 = time.perf_counter()
                _, enc = self.module.encode_pair(a, b)
                enc = enc[0]
        t2 = time.perf_counter()
        self.timing.flow_ms, self.timing.encode_ms = 1e3 * (t1 - t0), 1e3 * (t2 - t1)
        return enc

    def infer(
        self, visual: torch.Tensor, imu: NDArray[np.float32], iterations: int, samples: int
    ) -> tuple[torch.Tensor, ...]:
        """One window: visual ``[S, N_C]``, IMU ``[S, K, 6]`` -> the model's five outputs."""
        t0 = time.perf_counter()
        with torch.no_grad():
            vis = visual.unsqueeze(0).to(self.device)
            imu_t = torch.as_tensor(np.asarray(imu, np.float32)).unsqueeze(0).to(self.device)
            out = self.module.infer(vis, imu_t, int(iterations), int(samples))
        self.timing.infer_ms = 1e3 * (time.perf_counter() - t0)
        return tuple(o[0].cpu() for o in out)


def _rgb_tensor(img: NDArray[np.uint8]) -> torch.Tensor:
    rgb = np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img
    return torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).unsqueeze(0)


@dataclass
class Estimate:
    """One published estimate (at the newest frame's stamp)."""

    t_ns: int
    pose: NDArray[np.float64]  # [4, 4] T_odom_base
    pose_cov: NDArray[np.float64]  # [6, 6]
    twist: NDArray[np.float64]  # [6] in base_link
    twist_cov: NDArray[np.float64]  # [6, 6]
    weights: NDArray[np.float64]  # [C] of the newest step: flow, imu_rotation, imu_translation
    selected: int
    scores: NDArray[np.float64]  # [I]
    degraded: bool
    rel_cam: NDArray[np.float64]  # [6] newest relative camera pose
    latency_ms: float = 0.0
    #: For the first window: ``(t_ns, pose)`` after each of its steps (the last is ``pose``).
    extra: list[tuple[int, NDArray[np.float64]]] = field(default_factory=list)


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
    ) -> None:
        """Set up the estimator around ``engine``."""
        self.engine = engine
        self.iterations = iterations or engine.iterations_trained
        self.samples = samples
        self.max_imu_gap_ns = max_imu_gap_ns
        self.seed = seed
        self.integrator = Integrator(t_base_cam)
        self.degraded_steps = 0
        self.reset()

    def reset(self) -> None:
        """Forget the frames and start the odometry again at identity."""
        self._last: tuple[int, Any] | None = None  # stamp and prepared image
        self._enc: deque[torch.Tensor] = deque(maxlen=self.engine.steps)
        self._imu: deque[NDArray[np.float32]] = deque(maxlen=self.engine.steps)
        self._dt: deque[float] = deque(maxlen=self.engine.steps)
        self._bad: deque[bool] = deque(maxlen=self.engine.steps)
        self._t_end: deque[int] = deque(maxlen=self.engine.steps)
        self._hist_t = np.zeros(0, np.int64)
        self._hist = np.zeros((0, 6))
        self._started = False
        self.inferences = 0
        self.integrator.reset()

    def _add_imu(self, item: FrameItem) -> None:
        if item.imu_t_ns.size == 0:
            return
        t = np.concatenate([self._hist_t, item.imu_t_ns])
        v = np.concatenate([self._hist, item.imu])
        t, idx = np.unique(t, return_index=True)
        self._hist_t, self._hist = t, v[idx]

    def _step_imu(self, t0: int, t1: int, missing: bool) -> tuple[NDArray[np.float32], bool]:
        ok = self._hist_t.size >= 2 and self._hist_t[0] <= t0 and self._hist_t[-1] >= t1
        if missing or not ok:
            last = self._hist[-1] if self._hist.shape[0] else np.zeros(6)
            return np.tile(last.astype(np.float32), (self.engine.k, 1)), True
        imu, gap = resample_step(self._hist_t, self._hist, t0, t1, self.engine.k)
        keep = max(int(np.searchsorted(self._hist_t, t1, side='right')) - 1, 0)
        self._hist_t, self._hist = self._hist_t[keep:], self._hist[keep:]
        return imu, gap > self.max_imu_gap_ns

    def process(self, item: FrameItem) -> Estimate | None:
        """Take one frame; an estimate once a window is full."""
        began = time.perf_counter()
        if item.reset:
            self.reset()
        self._add_imu(item)
        prepared = self.engine.prepare(item.image)
        if self._last is None:
            self._last = (item.t_ns, prepared)
            return None
        t_prev, img_prev = self._last
        imu, bad = self._step_imu(t_prev, item.t_ns, item.imu_missing)
        self._enc.append(self.engine.encode_prepared(img_prev, prepared))
        self._imu.append(imu)
        self._dt.append((item.t_ns - t_prev) * 1e-9)
        self._bad.append(bad)
        self._t_end.append(item.t_ns)
        self.degraded_steps += int(bad)
        self._last = (item.t_ns, prepared)
        if len(self._enc) < self.engine.steps:
            return None
        if self.seed is not None:
            torch.manual_seed(self.seed + self.inferences)
        pose, cov, weights, scores, selected = self.engine.infer(
            torch.stack(list(self._enc)), np.stack(list(self._imu)), self.iterations, self.samples
        )
        self.inferences += 1
        pose6 = pose.numpy().astype(np.float64)
        cov6 = cov.numpy().astype(np.float64)
        first = not self._started
        self._started = True
        todo = range(self.engine.steps) if first else [self.engine.steps - 1]
        extra = []
        for s in todo:
            out = self.integrator.step(pose6[s], self._dt[s], cov6[s])
            extra.append((self._t_end[s], out[0]))
        p, pc, tw, tc = out
        return Estimate(
            t_ns=item.t_ns,
            pose=p,
            pose_cov=pc,
            twist=tw,
            twist_cov=tc,
            weights=weights.numpy()[:, -1].astype(np.float64),
            selected=int(selected),
            scores=scores.numpy().astype(np.float64),
            degraded=bool(self._bad[-1]),
            rel_cam=pose6[-1],
            latency_ms=1e3 * (time.perf_counter() - began),
            extra=extra if first else [],
        )
