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
The one inference path: Monte-Carlo draws of a model, their mean and their covariance.

The runtime (:class:`~xirvio_ros.runtime.engine.Engine`, one window at a time) and the offline
evaluation (every window of a sequence, in batches) both run a model through
:func:`infer_draws`; the model is anything with the exported signature ``infer(visual [B, S,
N_C], imu [B, S, K, 6], iterations, samples)``: a loaded ``.ts`` file (frozen or not) or the
eager network.

Monte-Carlo: each of the ``samples`` draws is one row of one batch (the windows repeated
draw-major, ``[M B]``, as the model's own ``infer`` repeats them), run with ``samples = 1``, so
that every draw keeps its own poses, weights, critic scores and critic choice. Seeded, the draws
are the model's own: ``infer(..., samples=M)`` draws the same noise in the same order.

The mean and the covariance of the draws are computed here and only here
(:func:`mean_covariance`): the mean is the mean of ``[t, rotvec]`` (the model's), the covariance
is over the perturbation ``(exp(d_rot) R, t + d_t)`` of the mean, the one ``nav_msgs/Odometry``
means and the runtime publishes. The covariance the model's ``infer`` returns (the spread of
the raw 6-vectors) is part of the export contract and is not used.

Adaptive iterations (:class:`~xirvio_ros.core.options.Adaptive`): the model's ``infer_adaptive``
stops refining once the critic's best score has not risen by more than a threshold for a number
of iterations, at most ``iterations``. A batch stops when all its rows have converged, so a
window run alone (the runtime's ``B = 1``, one draw) stops when it has. Files exported before
``infer_adaptive`` have only ``infer`` (:func:`has_adaptive`).

Evaluation also scores the last and the best iteration, not only the critic's: with
``every_iteration`` the poses of every iteration are kept. That needs the network's own
``noise``, ``generate`` and ``critic.score_iterations`` (the eager model, or ``.model`` of a
loaded file; a frozen module has only ``infer``) and draws the same noise as ``infer``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray
import torch
from torch import Tensor
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import so3_exp, so3_log
from xirvio_ros.core.iterations import at_least_one
from xirvio_ros.core.names import ADAPTIVE_METHOD
from xirvio_ros.core.options import Adaptive


#: Windows (or flow fields) per batch when a whole sequence is run.
BATCH = 256
#: The exported method of adaptive iterations (absent from files exported before it).


def has_adaptive(model: Any) -> bool:
    """Return whether ``model`` (a loaded file or the eager network) has adaptive iterations."""
    return hasattr(model, ADAPTIVE_METHOD)


def mean_covariance(
    draws6: NDArray[np.floating],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Return the mean ``[6]`` and the covariance ``[6, 6]`` of relative-pose draws ``[M, 6]``.

    The mean is the model's (the mean of ``[t, rotvec]``); the covariance is over the
    perturbation ``(exp(d_rot) R, t + d_t)`` of the mean, unbiased, zero for one draw.
    """
    d = np.asarray(draws6, dtype=np.float64).reshape(-1, 6)
    mean = d.mean(axis=0)
    if d.shape[0] < 2:
        return mean, np.zeros((6, 6))
    r_mean = so3_exp(mean[3:])
    err = np.concatenate(
        [d[:, :3] - mean[:3], so3_log(so3_exp(d[:, 3:]) @ r_mean.T)], axis=-1
    )  # [M, 6]
    return mean, err.T @ err / (d.shape[0] - 1)


@dataclass
class Draws:
    """
    The Monte-Carlo draws of ``B`` windows, and their mean and covariance.

    ``M`` draws, ``S`` steps, ``C`` modalities, ``I`` iterations. The per-draw arrays are in the
    model's dtype; the summaries are float64 and computed on first use.
    """

    #: ``[B, M, S, 6]`` each draw's critic-selected relative poses ``[t, rotvec]``.
    poses: NDArray[np.floating]
    #: ``[B, M, C, S]`` policy weights (flow, imu_rotation, imu_translation).
    weights: NDArray[np.floating]
    #: ``[B, M, I]`` critic scores of every iteration.
    scores: NDArray[np.floating]
    #: ``[B, M]`` the iteration each draw's critic chose.
    selected: NDArray[np.int64]
    #: ``[B, M, I, S, 6]`` the poses of every iteration (``every_iteration`` only), else None.
    iteration_poses: NDArray[np.floating] | None = None
    _moment_cache: dict[tuple[int, int], tuple[NDArray[np.float64], NDArray[np.float64]]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def moments(self, window: int, step: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return the mean ``[6]`` and covariance ``[6, 6]`` of one step of one window (cached)."""
        key = (window, step)
        if key not in self._moment_cache:
            self._moment_cache[key] = mean_covariance(self.poses[window, :, step])
        return self._moment_cache[key]

    @cached_property
    def _moments(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        b, _, s, _ = self.poses.shape
        mean, cov = np.zeros((b, s, 6)), np.zeros((b, s, 6, 6))
        for w in range(b):
            for k in range(s):
                mean[w, k], cov[w, k] = self.moments(w, k)
        return mean, cov

    @property
    def mean(self) -> NDArray[np.float64]:
        """``[B, S, 6]`` the mean pose of the draws (:func:`mean_covariance`)."""
        return self._moments[0]

    @property
    def covariance(self) -> NDArray[np.float64]:
        """``[B, S, 6, 6]`` the spread of the draws about their mean (:func:`mean_covariance`)."""
        return self._moments[1]

    @property
    def mean_weights(self) -> NDArray[np.float64]:
        """``[B, C, S]`` the policy weights, mean over the draws."""
        return self.weights.astype(np.float64).mean(axis=1)

    @property
    def mean_scores(self) -> NDArray[np.float64]:
        """``[B, I]`` the critic scores, mean over the draws."""
        return self.scores.astype(np.float64).mean(axis=1)

    @property
    def iterations(self) -> int:
        """Return the iterations run (the cap, or fewer in adaptive mode)."""
        return int(self.scores.shape[-1])

    @property
    def iterations_used(self) -> NDArray[np.int64]:
        """``[B, M]`` the iterations each draw ran: its scores that are not NaN padding."""
        return np.isfinite(self.scores).sum(axis=-1).astype(np.int64)

    @property
    def most_selected(self) -> NDArray[np.int64]:
        """``[B]`` the iteration most draws' critic chose (ties: the lower index)."""
        return np.array([int(np.argmax(np.bincount(row))) for row in self.selected], np.int64)


def _numpy(x: Tensor, m: int, b: int) -> NDArray[Any]:
    """``[M B, ...]`` -> ``[B, M, ...]``, a contiguous array on the CPU."""
    return np.ascontiguousarray(x.reshape(m, b, *x.shape[1:]).transpose(0, 1).cpu().numpy())


def infer_draws(
    model: Any,
    visual: Tensor,
    imu: Tensor,
    iterations: int,
    samples: int = 1,
    every_iteration: bool = False,
    adaptive: Adaptive | None = None,
) -> Draws:
    """
    Run ``samples`` draws of every window in one batch (see the module doc).

    Parameters
    ----------
    model
        Anything with the exported ``infer``; with ``every_iteration`` the network itself
        (module doc).
    visual
        ``[B, S, N_C]`` visual encodings, on the model's device.
    imu
        ``[B, S, K, 6]`` resampled IMU, on the model's device.
    iterations
        Refinement iterations ``I``.
    samples
        Monte-Carlo draws ``M`` (at least one is run).
    every_iteration
        Keep the poses of every iteration (:attr:`Draws.iteration_poses`).
    adaptive
        Stop the iterations once the critic has converged, at most ``iterations`` (the
        model's ``infer_adaptive``); None: run them all.

    Raises
    ------
    XirvioError
        For ``adaptive`` with a model that has no ``infer_adaptive``, or with
        ``every_iteration``.

    """
    m, b = max(int(samples), 1), int(visual.shape[0])
    iterations = at_least_one(iterations)
    if adaptive is not None and every_iteration:
        raise XirvioError('adaptive iterations keep no poses of every iteration; choose one')
    if adaptive is not None and not has_adaptive(model):
        raise XirvioError(
            f'this model file has no {ADAPTIVE_METHOD} (it was exported before adaptive '
            'iterations): export it again with this version (xirvio export MODEL.ts -o NEW.ts)'
        )
    with torch.no_grad():
        vis = visual if m == 1 else visual.repeat(m, 1, 1)  # [M B, S, N_C], draw-major
        imus = imu if m == 1 else imu.repeat(m, 1, 1, 1)  # [M B, S, K, 6], as the model's infer
        every = None
        if every_iteration:
            z = model.noise(m * b, vis.device)
            every, weights, encodings, cond = model.generate(vis, imus, iterations, z)
            scores = model.critic.score_iterations(every, encodings, cond)  # [M B, I]
            selected = scores.argmax(dim=1)
            pose = every[torch.arange(m * b, device=every.device), selected]
        elif adaptive is not None:
            pose, _, weights, scores, selected = model.infer_adaptive(
                vis, imus, iterations, 1, float(adaptive.threshold), int(adaptive.patience)
            )
        else:
            pose, _, weights, scores, selected = model.infer(vis, imus, iterations, 1)
    return Draws(
        _numpy(pose, m, b),
        _numpy(weights, m, b),
        _numpy(scores, m, b),
        _numpy(selected, m, b).astype(np.int64),
        None if every is None else _numpy(every, m, b),
    )


def _padded(scores: NDArray[np.floating], iterations: int) -> NDArray[np.floating]:
    """``[B, M, I]`` scores padded with NaN to ``iterations``."""
    pad = iterations - scores.shape[-1]
    return np.pad(scores, ((0, 0), (0, 0), (0, pad)), constant_values=np.nan) if pad else scores


def concatenate(parts: list[Draws]) -> Draws:
    """
    Return the draws of the windows of all ``parts``, in order.

    Parts that ran fewer iterations (adaptive) have their scores padded with NaN.
    """
    every = [p.iteration_poses for p in parts]
    most = max(p.iterations for p in parts)
    return Draws(
        np.concatenate([p.poses for p in parts]),
        np.concatenate([p.weights for p in parts]),
        np.concatenate([_padded(p.scores, most) for p in parts]),
        np.concatenate([p.selected for p in parts]),
        None if any(e is None for e in every) else np.concatenate(every),  # type: ignore[arg-type]
    )


def infer_windows(
    model: Any,
    visual: Tensor,
    imu: Tensor,
    steps: int,
    iterations: int,
    samples: int = 1,
    every_iteration: bool = False,
    batch: int = BATCH,
    adaptive: Adaptive | None = None,
) -> Draws:
    """
    Run :func:`infer_draws` on every window of ``steps`` consecutive steps of a sequence.

    ``visual`` ``[N, N_C]`` and ``imu`` ``[N, K, 6]`` hold the sequence's ``N`` steps; window
    ``w`` is steps ``w .. w + steps - 1`` (``N - steps + 1`` windows), run ``batch`` windows at
    a time. Seed before calling for reproducible draws. With ``adaptive`` every window runs
    alone, as the runtime runs it (a batch stops only when all its rows have converged), and
    the scores of the windows are padded to the longest with NaN (:func:`concatenate`).
    """
    if adaptive is not None:
        batch = 1
    starts = np.arange(visual.shape[0] - steps + 1)
    parts = []
    for a in range(0, starts.size, batch):
        idx = starts[a:][:batch]
        win = torch.from_numpy(idx[:, None] + np.arange(steps)[None])
        parts.append(
            infer_draws(
                model, visual[win], imu[win], iterations, samples, every_iteration, adaptive
            )
        )
    return concatenate(parts)


def encode_flows(model: Any, flows: NDArray[np.floating], batch: int = BATCH) -> Tensor:
    """Visual encodings ``[N, N_C]`` of flow fields ``[N, 2, H, W]`` (``encode_flow``, batched)."""
    out = []
    with torch.no_grad():
        for a in range(0, flows.shape[0], batch):
            out.append(
                model.encode_flow(torch.from_numpy(np.asarray(flows[a:][:batch], np.float32)))
            )
    return torch.cat(out)
