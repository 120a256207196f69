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
XIRVIO losses (paper III-C with DESIGN.md's signs).

Shapes: generator poses ``[B, I, S, 6]``, targets ``[B, S, 6]``, critic scores ``[B, I]``.

- Iteration weights ``lambda_i = gamma^(I - i) / integral_0^I gamma^x dx`` for i = 1..I (later
  iterations weigh more; the integral is ``(1 - gamma^I) / -ln(gamma)``).
- ``L_t = sum_i lambda_i mean((y_t - y_hat_t,i)^2)``, ``L_r`` likewise on the rotation,
  ``L_pose = L_t + beta L_r``. For a model whose iterations after the k-th keep the rotation,
  ``L_r`` may weigh only the first k (:func:`rotation_weights`; a deviation from the paper).
- ``L_adv = -mean_b sum_i lambda_i C(x, y_hat_i)`` and ``L_G = alpha L_pose + L_adv``.
- Bias (``bias`` > 0, a deviation from the paper): ``L_bias = sum_i lambda_i (mean_t(e_t^2) +
  beta mean_r(e_r^2))`` with ``e`` the batch-mean error of each component (over windows and
  steps), added as ``alpha bias L_bias``. A per-step error that keeps its sign is what
  accumulates into drift, and ``L_pose`` counts it only as its square next to the much larger
  per-step noise; ``L_bias`` makes the generator remove it from every batch.
- Critic: every one of the B x I iterations is a sample. The paper's loss
  ``L_C = mean(w C(y_hat)) - mean(C(y)) + psi GP`` (``centre`` None), or centred (a deviation):
  ``L_C = mean(w (C(y_hat) - m)) - mean(C(y) - m) + psi GP + centre m^2`` with
  ``w = mean_t((y - y_hat)^2) + beta mean_r((y - y_hat)^2)`` per sample (over steps, detached:
  the same rotation weighting as ``L_pose``, so the critic rates rotation too), m the mean of
  all scores of the batch (centring: a common offset of the scores earns nothing, and
  ``centre m^2`` holds it near zero, so the scores cannot drift; the selection, an argmax over
  one window's iterations, does not depend on it) and the WGAN-GP penalty
  ``GP = mean((||grad_x C(x)||_2 - 1)^2)`` at ``x = eps y + (1 - eps) y_hat``, eps ~ U(0, 1)
  per sample, the gradient taken with respect to the pose input (with ``scale``, the normalised
  pose: the critic then sees poses in units of their spread, and a penalty on the raw gradient
  would hold its slope per spread near the spread itself, 0.0026 for pitch).
- Ranking (``rank`` > 0, a deviation from the paper): the critic's score selects an iteration,
  so it is also trained to order one window's iterations by their error: over every pair
  (i, j) of a window with ``w_i < w_j``, ``softplus(C_j - C_i)`` weighted by ``w_j - w_i``
  (pairs whose errors differ more count more; scale-free in w), averaged per window and then
  over windows, times ``rank``. The WGAN terms
  alone rate each sample against the real one, and with the gyro start pose the first
  iteration's rotation is so good that they ranked it first (65-74 % of the selections) though
  its translation is the worst.
- Optional per-component target normalisation: every error is divided by the training
  targets' standard deviation of its component before squaring (``scale``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

import torch
from torch import Tensor
from torch.nn.attention import sdpa_kernel, SDPBackend


CriticFn = Callable[[Tensor, Tensor, Tensor], Tensor]


def iteration_weights(iterations: int, gamma: float) -> Tensor:
    """``[I]`` weights ``gamma^(I - i) / integral_0^I gamma^x dx``, i = 1..I (gamma 1: 1 / I)."""
    integral = float(iterations) if gamma == 1.0 else (1.0 - gamma**iterations) / -math.log(gamma)
    exponents = torch.arange(iterations - 1, -1, -1, dtype=torch.float32)
    return gamma**exponents / integral


def rotation_weights(lam: Tensor, rotation_iterations: int) -> Tensor:
    """
    ``lam`` ``[I]`` with the iterations after the first ``rotation_iterations`` zeroed (0: all).

    For ``L_r`` counted only where the rotation is refined: the later iterations' rotation is
    iteration k's, and counting it again at their (larger) weights would train iteration k's
    rotation with the weight of all of them.
    """
    if rotation_iterations <= 0:
        return lam
    keep = torch.arange(lam.shape[0], device=lam.device) < rotation_iterations
    return lam * keep.to(lam.dtype)


def pose_losses(
    poses: Tensor,
    target: Tensor,
    lam: Tensor,
    scale: Tensor | None = None,
    lam_r: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """
    ``(L_t, L_r)`` of poses ``[B, I, S, 6]`` against ``target`` ``[B, S, 6]``.

    ``scale`` ``[6]`` divides each component's error (per-component target normalisation);
    ``lam_r`` weighs the rotation's iterations (None: ``lam``; :func:`rotation_weights`).
    """
    err = poses - target.unsqueeze(1)
    if scale is not None:
        err = err / scale
    err2 = err**2  # [B, I, S, 6]
    per_t = err2[..., :3].mean(dim=(0, 2, 3))  # [I]
    per_r = err2[..., 3:].mean(dim=(0, 2, 3))  # [I]
    return (lam * per_t).sum(), ((lam if lam_r is None else lam_r) * per_r).sum()


def bias_losses(
    poses: Tensor,
    target: Tensor,
    lam: Tensor,
    scale: Tensor | None = None,
    lam_r: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """
    ``(L_bias_t, L_bias_r)``: the squared batch-mean error per component, iteration-weighted.

    Shapes and ``lam_r`` as :func:`pose_losses`; the mean is over windows and steps, ``[I, 6]``.
    """
    err = poses - target.unsqueeze(1)
    if scale is not None:
        err = err / scale
    mean2 = err.mean(dim=(0, 2)) ** 2  # [I, 6]
    rot = lam if lam_r is None else lam_r
    return (lam * mean2[:, :3].mean(dim=1)).sum(), (rot * mean2[:, 3:].mean(dim=1)).sum()


#: The flow weight a blind step (blackout, frozen) should stay under, as a fraction of the
#: batch's mean clean-step flow weight, and the same for the other camera degradations.
BLIND_RATIO = 0.4
DEGRADED_RATIO = 0.8


def policy_loss(flow_weight: Tensor, degraded: Tensor, blind: Tensor) -> Tensor:
    """
    ``L_w``: a hinge on the flow weight ``[B, S]`` of the degraded camera steps.

    The reference is the mean flow weight of the batch's clean steps (``~degraded``, detached:
    the loss cannot be met by raising it; with several processes, of each one's share). A blind
    step's weight above :data:`BLIND_RATIO` times the reference, or another degraded step's
    above :data:`DEGRADED_RATIO` times it, costs the square of that excess divided by the
    reference; the mean over the degraded steps (masks ``[B, S]``; blind steps count as
    degraded). 0 for a batch without both clean and degraded steps.
    """
    degraded = degraded | blind
    clean = ~degraded
    if not bool(clean.any()) or not bool(degraded.any()):
        return flow_weight.sum() * 0.0
    ref = flow_weight.detach()[clean].mean()
    ratio = torch.where(blind, BLIND_RATIO, DEGRADED_RATIO).to(flow_weight.dtype)
    excess = torch.relu(flow_weight - ratio * ref) / ref  # [B, S]
    return (excess[degraded] ** 2).mean()


def adversarial_loss(scores: Tensor, lam: Tensor) -> Tensor:
    """``L_adv = -mean_b sum_i lambda_i C_bi`` for scores ``[B, I]``."""
    return -(scores * lam).sum(dim=1).mean()


@dataclass(frozen=True)
class CriticTerms:
    """The parts of one critic loss."""

    loss: Tensor
    real: Tensor
    fake: Tensor
    penalty: Tensor
    weight: Tensor
    rank: Tensor


def ranking_loss(scores: Tensor, weight: Tensor) -> Tensor:
    """
    Pairwise ranking loss of critic ``scores`` ``[B, I]`` against errors ``weight`` ``[B, I]``.

    Every pair (i, j) of one window with ``w_i < w_j`` adds ``softplus(C_j - C_i)`` with the
    weight ``w_j - w_i``; each window gives the weighted mean of its pairs (0 when all its errors
    are equal) and the result is the mean over windows (so ranks of a batch average to it).
    """
    gap = (weight.unsqueeze(1) - weight.unsqueeze(2)).clamp(min=0.0)  # [B, I, I]: w_j - w_i
    diff = scores.unsqueeze(2) - scores.unsqueeze(1)  # [B, I, I]: C_i - C_j
    total = gap.sum(dim=(1, 2))  # [B]
    per_window = (gap * torch.nn.functional.softplus(-diff)).sum(dim=(1, 2))
    return (per_window / total.clamp(min=1e-12)).mean()


def critic_loss(
    critic: CriticFn,
    fake: Tensor,
    real: Tensor,
    features: Tensor,
    cond: Tensor,
    psi: float,
    eps: Tensor | None = None,
    beta: float = 1.0,
    scale: Tensor | None = None,
    centre: float | None = 0.0,
    rank: float = 0.0,
) -> CriticTerms:
    """
    Return the critic loss of the module doc.

    Parameters
    ----------
    critic
        ``critic(poses [N, S, 6], features [N, S, F], cond [N, S, D]) -> [N]``.
    fake
        Generator poses ``[B, I, S, 6]`` (detached).
    real
        Ground truth ``[B, S, 6]``.
    features
        Encodings ``[B, S, F]`` (detached).
    cond
        IMU condition ``[B, S, D]`` (detached).
    psi
        Gradient-penalty weight.
    eps
        ``[B I]`` interpolation factors in [0, 1]; uniform random when None.
    beta
        Rotation weight of ``w``, as in ``L_pose`` (the paper's beta).
    scale
        ``[6]`` per-component error divisors (target normalisation), or None.
    centre
        Weight of the squared mean score of the centred loss (bounds the scores' common
        offset); None: the paper's plain loss ``mean(w C(y_hat)) - mean(C(y)) + psi GP``.
    rank
        Weight of :func:`ranking_loss` over each window's iterations (0: off).

    """
    b, i, s, d = fake.shape
    fake_flat = fake.reshape(b * i, s, d)  # [B I, S, 6]
    real_rep = real.unsqueeze(1).expand(b, i, s, d).reshape(b * i, s, d)
    feats = features.unsqueeze(1).expand(b, i, s, features.shape[-1]).reshape(b * i, s, -1)
    conds = cond.unsqueeze(1).expand(b, i, s, cond.shape[-1]).reshape(b * i, s, -1)
    err = real_rep - fake_flat
    if scale is not None:
        err = err / scale
    err2 = (err**2).detach()
    weight = err2[..., :3].mean(dim=(1, 2)) + beta * err2[..., 3:].mean(dim=(1, 2))  # [B I]
    c_fake = critic(fake_flat, feats, conds)
    c_real = critic(real, features, cond)
    if eps is None:
        eps = torch.rand(b * i, device=fake.device, dtype=fake.dtype)
    e = eps.view(b * i, 1, 1)
    mixed = (e * real_rep + (1.0 - e) * fake_flat).detach().requires_grad_(True)
    # The penalty needs a double backward, which the fused attention kernels lack.
    with sdpa_kernel(SDPBackend.MATH):
        c_mixed = critic(mixed, feats, conds)
        (grad,) = torch.autograd.grad(c_mixed.sum(), mixed, create_graph=True)
    if scale is not None:
        grad = grad * scale  # the gradient with respect to the normalised pose
    penalty = ((grad.flatten(1).norm(dim=1) - 1.0) ** 2).mean()
    if centre is None:  # the paper's plain scores
        loss = (weight * c_fake).mean() - c_real.mean() + psi * penalty
        zero = c_fake.mean() * 0.0
    else:
        # Centring: the loss sees scores relative to their batch mean m, so a constant offset
        # earns nothing, and centre * m^2 pulls the offset back to zero. The argmax over
        # iterations (the selection) does not depend on the offset.
        m = torch.cat([c_fake, c_real]).mean()
        loss = (weight * (c_fake - m)).mean() - (c_real - m).mean() + psi * penalty
        loss = loss + centre * m * m
        zero = m * 0.0
    ranked = ranking_loss(c_fake.view(b, i), weight.view(b, i)) if rank > 0 else zero
    loss = loss + rank * ranked
    return CriticTerms(loss, c_real.mean(), c_fake.mean(), penalty, weight.mean(), ranked)
