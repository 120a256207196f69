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
Engine: the exported model and its flow backend.

:class:`Engine` loads a ``.ts`` file (refusing metadata the runtime cannot use), picks the device
(``auto``: CUDA when available), warms up, and offers ``encode_pair`` (one flow and one encoding
per new frame) and ``infer`` (one window's Monte-Carlo draws with the run-time iteration count,
their mean and covariance: :func:`xirvio_ros.modelfile.infer.infer_draws`, the path evaluation
takes too; with :class:`~xirvio_ros.core.options.Adaptive` settings the iterations stop once the
critic has converged, where the file has ``infer_adaptive``: :attr:`Engine.adaptive_available`). It
also reads what the runtime needs to know about the training data from the metadata: the frame
interval, the IMU convention and normalisation. The estimator is in
:mod:`~xirvio_ros.runtime.estimator`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
import torch
from xirvio_ros.core.device import pick_device
from xirvio_ros.core.dis_flow import DisFlow, to_gray
from xirvio_ros.core.names import ADAPTIVE_METHOD, INFER_METHODS
from xirvio_ros.core.options import Adaptive
from xirvio_ros.core.uncertainty import Calibration, flow_magnitude_px
from xirvio_ros.modelfile.infer import Draws, has_adaptive, infer_draws
from xirvio_ros.modelfile.load import load_exported, model_view
from xirvio_ros.modelfile.native import (
    load_kernel,
    NATIVE_METHODS,
    native_methods_of,
    NativeInfer,
    NativeRefiner,
)


#: Largest difference of the native path's outputs from the file's (poses, covariance,
#: weights, scores; relative to each one's largest value, or absolute below 1) on the
#: load-time check; above it the file's own iterations run. Float32 summation order alone
#: gives about 1e-7.
NATIVE_TOLERANCE = 1e-5


@dataclass
class Timing:
    """Milliseconds of the last frame's stages."""

    flow_ms: float = 0.0
    encode_ms: float = 0.0
    infer_ms: float = 0.0


class Engine:
    """The exported model behind the runtime."""

    def __init__(
        self,
        model_path: str | Path,
        device: str = 'auto',
        warmup: bool = True,
        native: bool = True,
    ) -> None:
        """
        Load and check ``model_path``; raise :class:`XirvioError` with the reason if bad.

        ``native``: run G_T's iterations by :mod:`xirvio_ros.modelfile.native`'s kernel where it
        can (a CPU, a C compiler, a file with the split ``infer``); :attr:`native_reason` says why
        not, and the file's own iterations run.
        """
        self.module, self.meta = load_exported(model_path)
        self.device = pick_device(device)
        self.module = self.module.to(self.device).eval()
        #: Whether the file has adaptive iterations (files exported before them do not).
        self.adaptive_available = has_adaptive(self.module)
        methods = list(INFER_METHODS)
        methods += [ADAPTIVE_METHOD] if self.adaptive_available else []
        self.steps = int(self.meta['window_frames']) - 1
        self.k = int(self.meta['imu_samples_per_step'])
        self.width = int(self.meta['feature_width'])
        self.iterations_trained = int(self.meta['iterations_trained'])
        refiner, reason = None, 'native_iterations is false'
        if native:
            refiner, reason = self._refiner()
        methods += list(NATIVE_METHODS) if refiner is not None else []
        # Freezing inlines the weights as constants: about 30 % faster inference on a CPU.
        self.module = torch.jit.freeze(self.module, preserved_attrs=methods)
        #: The file's infer with native iterations; None: the file's own iterations run.
        self.native: NativeInfer | None = None
        if refiner is not None:
            self.native = NativeInfer(self.module, refiner)
            reason = self.check_native()
            if reason:
                self.native = None
        #: Why G_T's iterations run in TorchScript ('' when they run natively).
        self.native_reason = reason
        backend = self.meta['flow_backend']
        self.backend = backend['name']
        self.image_hw = tuple(self.meta['image_size'])
        self.flow_hw = tuple(backend.get('flow_size', self.image_hw))
        self.dis = DisFlow(backend.get('preset', 'medium')) if self.backend == 'dis' else None
        norm = self.meta.get('imu_normalisation') or {}
        self.imu_mean = np.asarray(norm.get('mean', np.zeros(6)), np.float64)
        self.imu_std = np.asarray(norm.get('std', np.ones(6)), np.float64)
        self.frame_interval_ns = int(round(float(self.meta['frame_interval_s']) * 1e9))
        self.imu_convention = str(self.meta['imu_convention'])
        #: The canonical camera the flow sees, at the size it sees it (metadata ``camera``);
        #: None for a model from before it (images reach the flow as they come).
        self.view = model_view(self.meta, model_path)
        #: The fitted step uncertainty (metadata ``uncertainty``), None for an older file.
        self.calibration = (
            Calibration.from_meta(self.meta['uncertainty'], f'{model_path}: uncertainty')
            if 'uncertainty' in self.meta
            else None
        )
        #: Mean flow magnitude of the last encoded pair [px] (an uncertainty feature).
        self.last_flow_px = float('nan')  # none yet: never taken for a still camera
        self.timing = Timing()
        if warmup:
            self.warm_up()

    @property
    def iterations_backend(self) -> str:
        """Return what runs G_T's iterations: ``native`` or ``torchscript``."""
        return 'native' if self.native is not None else 'torchscript'

    def _refiner(self) -> tuple[NativeRefiner | None, str]:
        """Return the native iterations of the loaded (not yet frozen) file, or why none."""
        if self.device.type != 'cpu':
            return None, f'the model runs on {self.device.type} (native iterations are CPU only)'
        if not (native_methods_of(self.module) and self.adaptive_available):
            return None, 'the model file predates native iterations (export it again)'
        lib, reason = load_kernel()
        if lib is None:
            return None, reason
        try:
            heads = int(self.meta['config']['heads'])
            state = dict(self.module.state_dict())
            return NativeRefiner(lib, state, heads, prefix='model.'), ''
        except (KeyError, TypeError, ValueError, IndexError) as err:
            return None, f'the model file does not have what the native iterations read: {err!r}'

    def check_native(self) -> str:
        """
        Return '' when the native path gives the file's outputs on a random window, else why not.

        ``infer`` and ``infer_adaptive`` (two draws, the same noise): the selected iterations
        equal, the pose, covariance, weights and scores within :data:`NATIVE_TOLERANCE`.
        """
        assert self.native is not None
        gen = torch.Generator().manual_seed(0)
        vis = torch.randn(1, self.steps, self.width, generator=gen)
        imu = torch.randn(1, self.steps, self.k, 6, generator=gen)
        iterations = self.iterations_trained
        pairs = [
            (self.module.infer, self.native.infer, (vis, imu, iterations, 2)),
            (self.module.infer_adaptive, self.native.infer_adaptive,
             (vis, imu, iterations, 2, 0.0, 2)),
        ]  # fmt: skip
        worst = 0.0
        for file_run, native_run, args in pairs:
            with torch.no_grad(), torch.random.fork_rng():
                torch.manual_seed(0)
                ref = file_run(*args)
                torch.manual_seed(0)
                try:
                    out = native_run(*args)
                except RuntimeError as err:  # sizes the kernel does not take
                    return str(err)
            if ref[3].shape != out[3].shape or not torch.equal(ref[4], out[4]):
                return 'the native iterations select other iterations than the file'
            for a, b in zip(ref[:4], out[:4], strict=True):  # pose, covariance, weights, scores
                size = max(1.0, float(a.abs().max()))
                worst = max(worst, float((a - b).abs().max()) / size)
        if not worst <= NATIVE_TOLERANCE:  # also NaN
            return f"the native iterations differ from the file's by {worst:.2g} (relative)"
        return ''

    def warm_up(self) -> None:
        """Run every path once so the first real frame is not slow."""
        hw = self.image_hw if self.view is None else self.view.size_hw  # what the flow sees
        img = np.zeros((*hw, 3), dtype=np.uint8)
        self.encode_pair(img, img)
        # TorchScript's profiling executor optimises on the second call: warm up twice, each
        # method the runtime may call (adaptive iterations are a method of their own).
        modes = [None, Adaptive()] if self.adaptive_available else [None]
        for adaptive in modes:
            for _ in range(2):
                self.infer(
                    torch.zeros(self.steps, self.width),
                    np.zeros((self.steps, self.k, 6)),
                    self.iterations_trained,
                    1,
                    adaptive,
                )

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
                # the rest detector's evidence, and a feature of the calibrated uncertainty
                self.last_flow_px = float(flow_magnitude_px(flow))
                x = torch.from_numpy(flow).unsqueeze(0).to(self.device)
                enc = self.module.encode_flow(x)[0]
            else:
                t1 = time.perf_counter()
                flow_t, enc = self.module.encode_pair(a, b)
                self.last_flow_px = float(flow_magnitude_px(flow_t[0].float().cpu().numpy()))
                enc = enc[0]
        t2 = time.perf_counter()
        self.timing.flow_ms, self.timing.encode_ms = 1e3 * (t1 - t0), 1e3 * (t2 - t1)
        return enc

    def infer(
        self,
        visual: torch.Tensor,
        imu: NDArray[np.float32],
        iterations: int,
        samples: int,
        adaptive: Adaptive | None = None,
    ) -> Draws:
        """
        One window: visual ``[S, N_C]``, IMU ``[S, K, 6]`` -> its ``samples`` draws (one batch).

        :class:`~xirvio_ros.modelfile.infer.Draws` of one window (``B = 1``): each draw's pose,
        weights, critic scores and choice, and their mean and covariance. With ``adaptive``
        at most ``iterations`` run (:attr:`Draws.iterations <xirvio_ros.modelfile.infer.Draws>`
        says how many); a file without adaptive iterations raises :class:`XirvioError`.
        """
        t0 = time.perf_counter()
        vis = visual.unsqueeze(0).to(self.device)
        imu_t = torch.as_tensor(np.asarray(imu, np.float32)).unsqueeze(0).to(self.device)
        model = self.native if self.native is not None else self.module
        draws = infer_draws(model, vis, imu_t, iterations, samples, adaptive=adaptive)
        self.timing.infer_ms = 1e3 * (time.perf_counter() - t0)
        return draws


def _rgb_tensor(img: NDArray[np.uint8]) -> torch.Tensor:
    rgb = np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img
    return torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).unsqueeze(0)
