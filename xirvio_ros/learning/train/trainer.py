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
The Trainer: model, optimisers, schedulers and loop state of one run, and its kinds of step.

- :meth:`Trainer.train_step`: one global batch, 2 critic steps then 1 generator step. The critic
  steps use the generator's poses of this batch, computed once without gradients; the
  adversarial term reaches the generator through its poses only (encodings detached).
- :meth:`Trainer.end_step`: every ``val_every`` steps the schedulers step on the pose loss of up
  to ``val_windows`` held-out windows (eval mode, fixed noise), so ``patience`` counts
  validation rounds.
- :meth:`Trainer.critic_stage_step`: one step of the critic stage
  (:mod:`xirvio_ros.learning.train.critic_stage`).
- With ``imu_prior`` the start pose's map is fitted before the first step
  (:func:`~xirvio_ros.learning.train.prior.fit_prior`) and fixed; with ``pose_norm`` every pose
  error is divided by the training targets' spread of its component, and the critic sees poses in
  the same units (``critic_pose_std``).

Noise z and the gradient-penalty factors come from a generator seeded by (seed, step) for the
whole global batch; each rank takes its slice. Together with the data order (a permutation per
epoch seeded by (seed, epoch)) and the saved torch RNG (dropout), a resumed run continues
exactly, and N ranks compute what one process computes on the same global batch
(:mod:`xirvio_ros.learning.train.distributed`). BatchNorm: synchronised across ranks on CUDA
(SyncBatchNorm); on CPU each rank normalises its own slice, so N CPU ranks equal one process
only with ``norm='group'``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass, field
import math
from pathlib import Path
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
import torch
from xirvio_ros import __version__
from xirvio_ros.core.device import pick_device
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.learning.checkpoint import CKPT_FORMAT, write_checkpoint
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.critic_stage import SpeedBalancedBatches, stage_lr
from xirvio_ros.learning.train.distributed import (
    average_grads,
    average_terms,
    broadcast_parameters,
    local_rank,
    world,
)
from xirvio_ros.learning.train.losses import (
    adversarial_loss,
    bias_losses,
    critic_loss,
    CriticTerms,
    iteration_weights,
    policy_loss,
    pose_losses,
    rotation_weights,
)
from xirvio_ros.learning.train.prior import fit_prior
from xirvio_ros.learning.train.splits import training_sequences
from xirvio_ros.learning.windows import list_sequences, load_sequence, WindowSet
from xirvio_ros.model.config import preset, XirvioConfig
from xirvio_ros.model.xirvio import Xirvio


@dataclass
class TrainState:
    """Where a run is (saved in the checkpoint)."""

    step: int = 0
    epoch: int = 0
    epoch_pose: list[float] = field(default_factory=list)
    stage_step: int = 0
    joint_done: bool = False  # the critic stage has begun: the generator is final


def load_data(cfg: TrainConfig) -> WindowSet:
    """Return the training sequences of every ``cfg.data`` root as windows (paper split)."""
    settings = FlowSettings(cfg.flow, cfg.dis_preset, cfg.flow_hw, view_hw=cfg.view_hw)
    seqs = []
    slow = cfg.imu_10hz_fraction > 0  # the 10 Hz IMU only where windows use it
    rank, _ = world()
    for root in cfg.data:
        names, notes = training_sequences(list_sequences(Path(root)), cfg.sequences)
        if rank == 0:
            for note in notes:
                print(f'{root}: {note}', flush=True)
        for n in names:
            seq = load_sequence(
                Path(root), n, settings, cache_dir=cfg.cache_dir, progress=cfg.progress,
                imu_10hz=slow,
            )  # fmt: skip
            seqs.append(seq)
    if not seqs:
        where = ', '.join(map(str, cfg.data))
        if cfg.sequences:
            raise XirvioError(
                f'none of the sequences {" ".join(cfg.sequences)} (with poses and imus/*.mat) '
                f'found under {where}; check --seqs and --data'
            )
        raise XirvioError(
            f'no training sequence with poses and imus/*.mat under {where} (KITTI names '
            'outside the paper split 00 01 02 06 08 09 need --seqs)'
        )
    return WindowSet(seqs, imu_10hz_fraction=cfg.imu_10hz_fraction)


def model_config(cfg: TrainConfig, data: WindowSet) -> XirvioConfig:
    """Return the model configuration of a new run: the preset with the data's IMU statistics."""
    mean, std = data.imu_statistics()
    changes: dict[str, Any] = {
        'iterations': cfg.iterations,
        'imu_mean': mean,
        'imu_std': std,
        'flow_backend': cfg.flow,
        'flow_input_hw': cfg.flow_hw,
        'view_hw': cfg.view_hw or (0, 0),
        'norm': cfg.norm,
        'imu_prior': cfg.imu_prior,
    }
    if cfg.dropout is not None:
        changes['dropout'] = cfg.dropout
    if cfg.critic_dropout is not None:
        changes['critic_dropout'] = cfg.critic_dropout
    if cfg.rotation_scale is not None:
        changes['rotation_scale'] = cfg.rotation_scale
    if cfg.rotation_iterations is not None:
        changes['rotation_iterations'] = cfg.rotation_iterations
    if cfg.pose_norm:
        changes['critic_pose_std'] = tuple(data.target_std())
    return preset(cfg.variant).with_(**changes)


def frame_interval_s(data: WindowSet) -> float:
    """Return the median frame interval of the training sequences (the export records it)."""
    steps = [np.diff(np.asarray(s.t_ns, np.int64)) for s in data.sequences if len(s.t_ns) > 1]
    return float(np.median(np.concatenate(steps))) * 1e-9 if steps else 0.1


class Trainer:
    """Holds the model, optimisers, schedulers and the loop state of one run."""

    def __init__(
        self,
        cfg: TrainConfig,
        data: WindowSet,
        model_cfg: XirvioConfig,
        val: WindowSet | None = None,
    ) -> None:
        """Build everything for a fresh run (:meth:`load` restores a checkpoint over it)."""
        self.cfg = cfg
        self.data = data
        self.val = val
        self.model_cfg = model_cfg
        #: The uncertainty calibration fitted after training (metadata values), if any.
        self.calibration: dict[str, Any] | None = None
        torch.manual_seed(cfg.seed)
        self.device = pick_device(cfg.device, local_rank())
        self.model = Xirvio(model_cfg)
        if model_cfg.imu_prior:
            fit_prior(self.model, data)
        if world()[1] > 1 and self.device.type == 'cuda':
            # One set of batch statistics across the ranks (the global batch), as one process.
            self.model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(self.model)
        self.model = self.model.to(self.device)
        std = torch.tensor(data.target_std()) if cfg.pose_norm else None
        self.pose_scale = None if std is None else std.to(self.device)
        self.critic_params = list(self.model.critic.parameters())
        critic_ids = {id(p) for p in self.critic_params}
        self.gen_params = [p for p in self.model.parameters() if id(p) not in critic_ids]
        self.opt_g, self.opt_c = (
            torch.optim.AdamW(ps, lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay)
            for ps in (self.gen_params, self.critic_params)
        )
        self.sched_g, self.sched_c = (
            torch.optim.lr_scheduler.ReduceLROnPlateau(o, patience=cfg.patience, factor=cfg.factor)
            for o in (self.opt_g, self.opt_c)
        )
        self.lam = iteration_weights(model_cfg.iterations, cfg.gamma).to(self.device)
        # L_r's iteration weights: every iteration's, or only those that refine the rotation.
        k = 0 if cfg.kept_rotation_loss else model_cfg.rotation_iterations
        self.lam_r = rotation_weights(self.lam, k)
        self.state = TrainState()
        self._stage_batches: SpeedBalancedBatches | None = None
        # Seconds of the joint steps' stage-like work in this process, and how many were timed.
        self._stage_like_s: deque[float] = deque(maxlen=50)  # the last timed steps [s]
        self._timed_steps = 0
        self._time_stage = bool(cfg.minutes) and cfg.critic_stage > 0
        broadcast_parameters(self.model)
        self.rank, self.world = world()

    @property
    def steps_per_epoch(self) -> int:
        """Global batches per epoch (the last partial batch is dropped)."""
        return max(len(self.data) // self.cfg.batch, 1)

    @property
    def stage_step_s(self) -> float | None:
        """
        Estimated seconds of one critic-stage step, from this process's joint steps.

        The joint steps' parts that a stage step repeats (the batch, the forward pass without
        gradients, one of the critic updates) are timed when the run has a time limit and a
        critic stage: the median of the last 50 after the first (which warms up: 29 s where the
        later ones took 6 s on a loaded CPU, and the reserve took the whole time limit); None
        before the second such step.
        """
        if self._timed_steps < 2:
            return None
        return float(np.median(list(self._stage_like_s)))

    def _clock(self) -> float:
        if self.device.type == 'cuda':
            torch.cuda.synchronize(self.device)
        return time.perf_counter()

    def batch_indices(self, step: int) -> NDArray[np.int64]:
        """Return the global batch of joint ``step``: a permutation per epoch, in order."""
        epoch, pos = divmod(step, self.steps_per_epoch)
        order = np.random.default_rng([self.cfg.seed, epoch]).permutation(len(self.data))
        if len(order) < self.cfg.batch:
            order = np.resize(order, self.cfg.batch)
        return order[slice(pos * self.cfg.batch, (pos + 1) * self.cfg.batch)]

    def stage_indices(self, step: int) -> NDArray[np.int64]:
        """Return the critic stage's global batch at ``step``, balanced over speed."""
        if self._stage_batches is None:
            self._stage_batches = SpeedBalancedBatches(
                self.data.window_speeds_m(), self.cfg.seed, self.cfg.batch
            )
        return self._stage_batches.indices(step)

    def _draws(self, step: int, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        gen = torch.Generator().manual_seed(self.cfg.seed * 1_000_003 + step)
        z = torch.randn(batch, self.model_cfg.steps, self.model_cfg.noise_width, generator=gen)
        eps = torch.rand(self.cfg.critic_steps, batch * self.model_cfg.iterations, generator=gen)
        return z, eps

    def _critic_update(
        self, fake: torch.Tensor, target: torch.Tensor, enc: torch.Tensor, cond: torch.Tensor,
        eps: torch.Tensor,
    ) -> CriticTerms:  # fmt: skip
        """One optimiser step of the critic on these poses (``critic_loss``'s terms)."""
        cfg = self.cfg
        terms = critic_loss(
            self.model.critic, fake, target, enc, cond, cfg.psi, eps, cfg.beta,
            self.pose_scale, cfg.critic_centre, cfg.critic_rank,
        )  # fmt: skip
        self.opt_c.zero_grad(set_to_none=True)
        terms.loss.backward()
        average_grads(self.critic_params)
        self.opt_c.step()
        return terms

    def _local_batch(self, idx: NDArray[np.int64], step: int) -> tuple[torch.Tensor, ...]:
        """
        Return this rank's share of the global batch ``idx``, with the draws of ``step``.

        That is flows ``[b, S, 2, h, w]``, IMU ``[b, S, K, 6]``, targets ``[b, S, 6]``, noise
        ``[b, S, noise]`` and penalty factors ``[critic_steps, b I]``, on the device.
        """
        z, eps = self._draws(step, len(idx))
        mine = slice(self.rank, None, self.world)
        flows, imu, target = self.data.batch(idx[mine])
        steps = self.cfg.critic_steps
        eps = eps.view(steps, len(idx), self.model_cfg.iterations)[:, mine].reshape(steps, -1)
        return tuple(t.to(self.device) for t in (flows, imu, target, z[mine], eps))

    def _generate(
        self, flows: torch.Tensor, imu: torch.Tensor, z: torch.Tensor
    ) -> tuple[torch.Tensor, ...]:
        """Encode ``flows`` ``[B, S, 2, h, w]`` and run G with the trained iteration count."""
        b, s = flows.shape[:2]
        visual = self.model.encode_flow(flows.flatten(0, 1)).view(b, s, -1)  # [B, S, N_C]
        return self.model.generate(visual, imu, self.model_cfg.iterations, z)

    def train_step(self) -> dict[str, float]:
        """One global batch: critic steps, then a generator step. Returns the logged terms."""
        cfg, step = self.cfg, self.state.step
        began = self._clock() if self._time_stage else 0.0
        idx = self.batch_indices(step)
        flows, imu, target, z, eps = self._local_batch(idx, step)
        self.model.train()
        with torch.no_grad():
            fake, _, enc, cond = self._generate(flows, imu, z)
        generated = self._clock() if self._time_stage else 0.0
        for k in range(cfg.critic_steps):
            terms = self._critic_update(fake, target, enc, cond, eps[k])
        if self._time_stage:
            critic_s = (self._clock() - generated) / max(cfg.critic_steps, 1)
            if self._timed_steps > 0:  # the first step warms up (module doc of stage_step_s)
                self._stage_like_s.append(generated - began + critic_s)
            self._timed_steps += 1
        poses, weights, enc, cond = self._generate(flows, imu, z)
        loss_t, loss_r = pose_losses(
            poses, target, self.lam.to(poses.dtype), self.pose_scale, self.lam_r.to(poses.dtype)
        )
        loss_pose = loss_t + cfg.beta * loss_r
        bias_t, bias_r = bias_losses(
            poses, target, self.lam.to(poses.dtype), self.pose_scale, self.lam_r.to(poses.dtype)
        )
        loss_bias = bias_t + cfg.beta * bias_r
        scores = self.model.critic.score_iterations(poses, enc.detach(), cond.detach())
        loss_adv = adversarial_loss(scores, self.lam)
        loss_w = self._policy_loss(weights, idx)
        loss_g = cfg.alpha * (loss_pose + cfg.pose_bias * loss_bias + cfg.policy_loss * loss_w)
        loss_g = loss_g + loss_adv
        self.opt_g.zero_grad(set_to_none=True)
        self.opt_c.zero_grad(set_to_none=True)
        loss_g.backward()
        average_grads(self.gen_params)
        self.opt_g.step()
        self.opt_c.zero_grad(set_to_none=True)
        out = {
            'loss_g': loss_g, 'loss_pose': loss_pose, 'loss_t': loss_t, 'loss_r': loss_r,
            'loss_bias': loss_bias, 'loss_policy': loss_w,
            'loss_adv': loss_adv, 'loss_c': terms.loss, 'critic_real': terms.real,
            'critic_fake': terms.fake, 'penalty': terms.penalty, 'critic_weight': terms.weight,
            'critic_rank': terms.rank,
        }  # fmt: skip
        return average_terms(out)

    def _policy_loss(self, weights: torch.Tensor, idx: NDArray[np.int64]) -> torch.Tensor:
        """``L_w`` of this rank's share of the global batch ``idx`` (0 without the option)."""
        if self.cfg.policy_loss <= 0:
            return weights.sum() * 0.0
        degraded, blind = self.data.step_flags(idx[slice(self.rank, None, self.world)])
        flow = weights[:, 0, :]  # [B, S]: the modalities' order is flow, imu_rotation, ...
        return policy_loss(flow, degraded.to(flow.device), blind.to(flow.device))

    def critic_stage_step(self) -> dict[str, float]:
        """
        One critic-only step on the frozen generator in eval mode; returns the critic's terms.

        The batch is balanced over speed (:meth:`stage_indices`); it, the noise and the
        penalty factors are drawn from ``state.step + state.stage_step`` (so a resumed stage
        continues exactly); the rate is :func:`~xirvio_ros.learning.train.critic_stage.stage_lr`.
        """
        cfg = self.cfg
        step = self.state.step + self.state.stage_step
        for group in self.opt_c.param_groups:
            group['lr'] = stage_lr(self.state.stage_step, cfg.critic_stage, cfg.critic_stage_lr)
        flows, imu, target, z, eps = self._local_batch(self.stage_indices(step), step)
        self.model.eval()  # BatchNorm running statistics, no dropout: as at selection
        with torch.no_grad():
            fake, _, enc, cond = self._generate(flows, imu, z)
        self.model.critic.train()
        terms = self._critic_update(fake, target, enc, cond, eps[0])
        self.opt_c.zero_grad(set_to_none=True)
        self.state.stage_step += 1
        out = {
            'loss_c': terms.loss, 'critic_real': terms.real, 'critic_fake': terms.fake,
            'penalty': terms.penalty, 'critic_rank': terms.rank,
        }  # fmt: skip
        return average_terms(out)

    def validate(self) -> float:
        """Return the pose loss ``L_t + beta L_r`` of the held-out windows (eval, fixed noise)."""
        data = self.val if self.val is not None else self.data
        n = min(len(data), self.cfg.val_windows)
        idx = np.linspace(0, len(data) - 1, n).astype(np.int64)
        gen = torch.Generator().manual_seed(self.cfg.seed + 7)
        was_training = self.model.training
        self.model.eval()
        total = 0.0
        with torch.no_grad():
            for a in range(0, n, 256):
                end = a + 256
                part = idx[a:end]
                flows, imu, target = (t.to(self.device) for t in data.batch(part))
                b, s = flows.shape[:2]
                z = torch.randn(b, s, self.model_cfg.noise_width, generator=gen).to(self.device)
                poses = self._generate(flows, imu, z)[0]
                lam, lam_r = self.lam.to(poses.dtype), self.lam_r.to(poses.dtype)
                lt, lr = pose_losses(poses, target, lam, self.pose_scale, lam_r)
                total += float(lt + self.cfg.beta * lr) * len(part)
        self.model.train(was_training)
        return total / n

    def end_step(self, pose_loss: float) -> float:
        """
        Advance the step; every ``val_every`` steps, step the schedulers on the validation loss.

        Returns that validation pose loss, NaN at the other steps. The schedulers' epoch is a
        validation round, so ``patience`` counts rounds of ``val_every`` steps.
        """
        self.state.epoch_pose.append(pose_loss)
        self.state.step += 1
        if self.state.step % self.steps_per_epoch == 0:
            self.state.epoch += 1
            self.state.epoch_pose = []
        if self.state.step % max(self.cfg.val_every, 1):
            return math.nan
        loss = self.validate()
        self.sched_g.step(loss)
        self.sched_c.step(loss)
        return loss

    def checkpoint(self) -> dict[str, Any]:
        """Everything a resumed run needs."""
        return {
            'format': CKPT_FORMAT,
            'package_version': __version__,
            'config': self.model_cfg.to_dict(),
            'train': self.cfg.to_dict(),
            'data': [s.name for s in self.data.sequences],
            'windows': len(self.data),
            'target_mean': self.data.target_mean(),
            'frame_interval_s': frame_interval_s(self.data),
            'model': self.model.state_dict(),
            'opt_g': self.opt_g.state_dict(),
            'opt_c': self.opt_c.state_dict(),
            'sched_g': self.sched_g.state_dict(),
            'sched_c': self.sched_c.state_dict(),
            'state': asdict(self.state),
            'rng_torch': torch.get_rng_state(),
            'rng_cuda': torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            'calibration': self.calibration,
        }

    def save(self, path: Path) -> None:
        """Write the checkpoint atomically (rank 0 only)."""
        if self.rank == 0:
            write_checkpoint(self.checkpoint(), path)

    def load(self, ckpt: dict[str, Any]) -> None:
        """Restore a checkpoint written by :meth:`save`."""
        self.model.load_state_dict({k: v.to(self.device) for k, v in ckpt['model'].items()})
        self.opt_g.load_state_dict(ckpt['opt_g'])
        self.opt_c.load_state_dict(ckpt['opt_c'])
        self.sched_g.load_state_dict(ckpt['sched_g'])
        self.sched_c.load_state_dict(ckpt['sched_c'])
        self.state = TrainState(**ckpt['state'])
        self.calibration = ckpt.get('calibration')
        torch.set_rng_state(ckpt['rng_torch'])
        if torch.cuda.is_available() and ckpt.get('rng_cuda'):
            torch.cuda.set_rng_state_all(ckpt['rng_cuda'])
