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
XIRVIO: generator (G_E, G_P, G_T) and critic, with critic-guided selection (paper alg. 2).

The network starts from flow fields (the frozen flow backend runs outside it, so flows can be
cached) and IMU windows:

- ``encode_flow(flow [B, 2, H, W]) -> [B, N_C]``: one encoding per frame pair.
- ``generate(visual [B, S, N_C], imu [B, S, K, 6], iterations, z [B, S, Z])`` ->
  poses ``[B, I, S, 6]``, weights ``[B, C, S]``, encodings ``[B, S, C N_C]`` and IMU condition
  ``[B, S, 2 N_C]`` (training uses these).
- ``infer(visual, imu, iterations, samples)`` -> pose ``[B, S, 6]``, covariance ``[B, S, 6, 6]``,
  weights ``[B, C, S]``, critic scores ``[B, I]``, selected iteration ``[B]``.

- ``infer_adaptive(visual, imu, iterations, samples, threshold, patience)``: the same outputs,
  with the iterations stopped once the critic has converged (at most ``iterations``; below).

Monte-Carlo: the batch is repeated for ``samples`` noise draws; each draw's poses are scored by
the critic and the best-scored iteration of that draw is kept. The returned pose is the mean of
the kept poses and the covariance their spread (unbiased; zero for one sample). The returned
scores are averaged over draws and ``selected`` is their argmax.

Adaptive iterations: the critic scores every iteration (a chunk at a time, in one call: the
first ``patience + 1``, then ``ADAPTIVE_CHUNK`` at a time). A row's reference is the first
score, and then any score that beats the reference by more than ``threshold`` (critic units);
at the first iteration after which, in every row, no score has done so for ``patience``
iterations in a row, the refinement stops. The outputs are those of :meth:`Xirvio.infer` over
the iterations up to that one (the scores ``[B, I_run]``, so ``I_run`` is the count used; the
rest of its chunk is dropped); with ``patience >= iterations`` they are ``infer``'s.

What a call fixes is computed once per call: the encoders, the policy, G_T's memory with its
cross-attention keys and values and every FiLM (:meth:`PoseTransformer.context
<xirvio_ros.model.transformer.PoseTransformer.context>`) and the critic's encodings and FiLM
(:meth:`Critic.context <xirvio_ros.model.critic.Critic.context>`); an iteration runs only what
depends on the pose accumulator.
"""

import torch
from torch import nn, Tensor
from xirvio_ros.core.adaptive import ADAPTIVE_CHUNK, adaptive_chunk_size, adaptive_scan
from xirvio_ros.core.imu import gyro_step_mean
from xirvio_ros.core.iterations import at_least_one
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.critic import Critic, CriticContext
from xirvio_ros.model.encoders import FlowEncoder, ImuEncoder
from xirvio_ros.model.policy import apply_weights, PolicyEncoder
from xirvio_ros.model.transformer import PoseTransformer


class Xirvio(nn.Module):
    """The XIRVIO network of one :class:`XirvioConfig`."""

    feature_width: int
    use_prior: bool
    steps: int
    imu_samples: int
    noise_width: int
    adaptive_chunk: int

    def __init__(self, cfg: XirvioConfig) -> None:
        """Build every component from ``cfg`` (nothing else)."""
        super().__init__()
        cfg.check()
        self.feature_width = cfg.feature_width
        self.steps = cfg.steps
        self.imu_samples = cfg.imu_samples
        self.noise_width = cfg.noise_width
        #: Iterations the adaptive mode refines before one critic call scores them all.
        self.adaptive_chunk = ADAPTIVE_CHUNK
        self.flow_encoder = FlowEncoder(cfg)
        self.gyro_encoder = ImuEncoder(cfg)
        self.accel_encoder = ImuEncoder(cfg)
        self.policy = PolicyEncoder(cfg)
        self.transformer = PoseTransformer(cfg)
        self.critic = Critic(cfg)
        # The pose the refinement starts from: linear in the step's mean gyro (rad/s), so the
        # rotation that the gyro measures reaches the output through a path that keeps its
        # magnitude; zero (the paper's p_0) when ``imu_prior`` is off. Fitted once to the
        # training data and then fixed (buffers): trained at the network's rate, its weights
        # would wander by the rate every step.
        self.use_prior = cfg.imu_prior
        self.register_buffer('prior_weight', torch.zeros(6, 3))
        self.register_buffer('prior_bias', torch.zeros(6))
        self.register_buffer('imu_mean', torch.tensor(cfg.imu_mean, dtype=torch.float32))
        self.register_buffer('imu_std', torch.tensor(cfg.imu_std, dtype=torch.float32))

    @torch.jit.export
    def encode_flow(self, flow: Tensor) -> Tensor:
        """Visual encodings ``[B, N_C]`` of flow fields ``[B, 2, H, W]`` (pixels at image_hw)."""
        return self.flow_encoder(flow)

    @torch.jit.export
    def encode_imu(self, imu: Tensor) -> tuple[Tensor, Tensor]:
        """Gyro and accel encodings ``[B, S, N_C]`` each of IMU windows ``[B, S, K, 6]``."""
        b, s, k = imu.shape[0], imu.shape[1], imu.shape[2]
        x = (imu - self.imu_mean) / self.imu_std
        acc = x[..., :3].reshape(b * s, k, 3).transpose(1, 2)  # [B S, 3, K]
        gyr = x[..., 3:].reshape(b * s, k, 3).transpose(1, 2)  # [B S, 3, K]
        gyro = self.gyro_encoder(gyr).view(b, s, -1)  # [B, S, N_C]
        accel = self.accel_encoder(acc).view(b, s, -1)  # [B, S, N_C]
        return gyro, accel

    @torch.jit.export
    def start_pose(self, imu: Tensor) -> Tensor:
        """Return the refinement's start ``[B, S, 6]``: linear in the step's mean gyro, or 0."""
        mean = gyro_step_mean(imu[..., 3:])  # [B, S, K, 3] -> [B, S, 3] rad/s
        p0 = mean @ self.prior_weight.t() + self.prior_bias  # [B, S, 6]
        if not self.use_prior:
            p0 = p0 * 0.0
        return p0

    @torch.jit.export
    def noise(self, batch: int, device: torch.device) -> Tensor:
        """Return a draw of z ~ N(0, 1): ``[B, S, Z]``."""
        dtype = self.prior_bias.dtype  # the network's (float32 unless converted)
        return torch.randn(batch, self.steps, self.noise_width, device=device, dtype=dtype)

    @torch.jit.export
    def condition(
        self, visual: Tensor, imu: Tensor
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """
        Return what G_T and the critic take of a window, once per call.

        The weighted encodings ``[B, S, C N_C]``, the policy weights ``[B, C, S]``, the
        encodings ``[B, S, C N_C]``, the IMU condition ``[B, S, 2 N_C]`` and the start pose
        ``[B, S, 6]``.
        """
        gyro, accel = self.encode_imu(imu)
        parts = [visual, gyro, accel]  # flow, imu_rotation, imu_translation
        encodings = torch.cat(parts, dim=-1)  # [B, S, C N_C]
        weights = self.policy(encodings)  # [B, C, S]
        cond = torch.cat([gyro, accel], dim=-1)  # [B, S, 2 N_C]
        return apply_weights(parts, weights), weights, encodings, cond, self.start_pose(imu)

    @torch.jit.export
    def generate(
        self, visual: Tensor, imu: Tensor, iterations: int, z: Tensor
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Poses ``[B, I, S, 6]``, weights ``[B, C, S]``, encodings and IMU condition."""
        weighted, weights, encodings, cond, start = self.condition(visual, imu)
        poses = self.transformer(weighted, cond, z, iterations, start)
        return poses, weights, encodings, cond

    def _draws(self, visual: Tensor, imu: Tensor, m: int) -> tuple[Tensor, Tensor, Tensor]:
        """Return the ``m`` Monte-Carlo draws of a batch as one batch: visual, IMU, noise."""
        vis = visual.repeat(m, 1, 1)  # [M B, S, N_C]
        imus = imu.repeat(m, 1, 1, 1)  # [M B, S, K, 6]
        return vis, imus, self.noise(m * visual.shape[0], visual.device)

    @torch.jit.export
    def infer(
        self, visual: Tensor, imu: Tensor, iterations: int, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Critic-selected poses with Monte-Carlo mean and covariance (see the module doc)."""
        b, m = visual.shape[0], max(samples, 1)
        iterations = at_least_one(iterations)
        vis, imus, z = self._draws(visual, imu, m)
        poses, weights, encodings, cond = self.generate(vis, imus, iterations, z)
        scores = self.critic.score_iterations(poses, encodings, cond)  # [M B, I]
        return self._select(poses, scores, weights, m, b)

    @torch.jit.export
    def infer_adaptive(
        self,
        visual: Tensor,
        imu: Tensor,
        iterations: int,
        samples: int,
        threshold: float,
        patience: int,
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """:meth:`infer`, stopped once the critic has converged (module doc); ``I_run`` scores."""
        b, m = visual.shape[0], max(samples, 1)
        iterations = at_least_one(iterations)
        vis, imus, z = self._draws(visual, imu, m)
        weighted, weights, encodings, cond, start = self.condition(vis, imus)
        g = self.transformer
        scale = g.scale().to(vis.device, vis.dtype)
        gains = g.step_gains(scale, iterations)
        g_ctx = g.context(weighted, cond)
        c_ctx = self.critic.context(encodings, cond)
        p = g.start(weighted, start)
        poses: list[Tensor] = []
        scores: list[Tensor] = []
        reference = torch.zeros([m * b], device=vis.device, dtype=vis.dtype)
        since = torch.zeros([m * b], dtype=torch.long, device=vis.device)  # [M B]
        done = False
        while len(poses) < iterations and not done:
            # A chunk of iterations, then one critic call for all of them; the rule is applied
            # iteration by iteration, and what follows the stop is dropped.
            block: list[Tensor] = []
            size = adaptive_chunk_size(len(poses), iterations, patience, self.adaptive_chunk)
            for _ in range(size):
                p = g.refine(p, z, scale, g_ctx, gains[len(poses) + len(block)])
                block.append(p)
            chunk = self.critic.score_context(torch.stack(block, dim=1), c_ctx)  # [M B, n]
            kept, reference, since, done = adaptive_scan(
                chunk, reference, since, len(poses) == 0, threshold, patience
            )
            poses += block[:kept]
            scores += [chunk[:, j] for j in range(kept)]
        return self._select(torch.stack(poses, dim=1), torch.stack(scores, dim=1), weights, m, b)

    @torch.jit.export
    def iteration_inputs(
        self, visual: Tensor, imu: Tensor, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor, list[Tensor]]:
        """
        Return what G_T's iterations take of a window's draws, for a runner outside the network.

        :meth:`infer` split for :mod:`xirvio_ros.modelfile.native`: the draws as :meth:`infer`
        makes them (the same noise for the same seed), then the start ``[M B, S, 6]``, the noise
        ``[M B, S, Z]``, the policy weights, the encodings, the IMU condition, the pose scale
        ``[6]`` and every decoder layer's :meth:`DecoderLayer.context
        <xirvio_ros.model.transformer.DecoderLayer.context>`, seven contiguous tensors a layer.
        """
        m = max(samples, 1)
        vis, imus, z = self._draws(visual, imu, m)
        weighted, weights, encodings, cond, start = self.condition(vis, imus)
        g = self.transformer
        flat: list[Tensor] = []
        for c in g.context(weighted, cond):
            flat += [c[0], c[1], c[2], c[3], c[4], c[5], c[6]]
        flat = [t.contiguous() for t in flat]
        scale = g.scale().to(vis.device, vis.dtype)
        return g.start(weighted, start), z, weights, encodings, cond, scale, flat

    @torch.jit.export
    def iteration_gains(self, iterations: int, scale: Tensor) -> Tensor:
        """Return each iteration's factors from G_T's head to dp: ``[I, 6]`` (:meth:`infer`'s)."""
        return torch.stack(self.transformer.step_gains(scale, at_least_one(iterations)))

    @torch.jit.export
    def critic_scores(self, poses: Tensor, encodings: Tensor, cond: Tensor) -> Tensor:
        """Critic scores ``[M B, I]`` of poses ``[M B, I, S, 6]`` of :meth:`iteration_inputs`."""
        return self.critic.score_iterations(poses, encodings, cond)

    @torch.jit.export
    def critic_context(self, encodings: Tensor, cond: Tensor) -> CriticContext:
        """Return the critic's per-call part of :meth:`iteration_inputs`' encodings (once)."""
        return self.critic.context(encodings, cond)

    @torch.jit.export
    def critic_scores_in(self, poses: Tensor, ctx: CriticContext) -> Tensor:
        """:meth:`critic_scores` with the call's :meth:`critic_context` (a chunk at a time)."""
        return self.critic.score_context(poses, ctx)

    @torch.jit.export
    def summarise(
        self, poses: Tensor, scores: Tensor, weights: Tensor, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """:meth:`infer`'s outputs from the draws' poses ``[M B, I, S, 6]`` and their scores."""
        m = max(samples, 1)
        return self._select(poses, scores, weights, m, poses.shape[0] // m)

    def _select(
        self, poses: Tensor, scores: Tensor, weights: Tensor, m: int, b: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Critic selection and the Monte-Carlo summary of ``poses`` ``[M B, I, S, 6]``."""
        iterations = scores.shape[1]
        best = scores.argmax(dim=1)  # [M B]
        kept = poses[torch.arange(m * b, device=poses.device), best]  # [M B, S, 6]
        kept = kept.view(m, b, self.steps, 6)
        mean = kept.mean(dim=0)  # [B, S, 6]
        centred = kept - mean.unsqueeze(0)
        cov = torch.einsum('mbsi,mbsj->bsij', centred, centred) / float(max(m - 1, 1))
        weights = weights.view(m, b, weights.shape[1], weights.shape[2]).mean(dim=0)
        scores = scores.view(m, b, iterations).mean(dim=0)  # [B, I]
        return mean, cov, weights, scores, scores.argmax(dim=1)

    def forward(
        self, visual: Tensor, imu: Tensor, iterations: int, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Return the same as :meth:`infer`."""
        return self.infer(visual, imu, iterations, samples)


def parameter_counts(model: Xirvio) -> dict[str, int]:
    """Trainable parameters per component and in total."""
    parts = {
        'flow_encoder': model.flow_encoder,
        'imu_encoders': nn.ModuleList([model.gyro_encoder, model.accel_encoder]),
        'policy': model.policy,
        'transformer': model.transformer,
        'critic': model.critic,
    }
    counts = {k: sum(p.numel() for p in v.parameters()) for k, v in parts.items()}
    counts['total'] = sum(counts.values())
    return counts
