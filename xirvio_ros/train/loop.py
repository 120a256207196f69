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
The training loop behind ``xirvio train``: 2 critic steps, then 1 generator step, a batch.

Paper defaults (table I, DESIGN.md): AdamW lr 1e-4 for both networks, betas (0.5, 0.9), weight
decay 1e-3, ReduceLROnPlateau (patience 10, factor 0.5), batch 64, seed 0, alpha 100, beta 10,
gamma 0.8, I = 16, psi 10.

- Data: KITTI sequence names follow the paper's split unless ``sequences`` is given (train 00,
  01, 02, 06, 08, 09; never 04; a warning for 05, 07 or 10 in training). The last
  ``val_fraction`` of every sequence is held out (no step shared with a training window).
- The schedulers step every ``val_every`` steps on the pose loss of up to ``val_windows``
  held-out windows (eval mode, fixed noise), so ``patience`` counts validation rounds and a
  default run (10 epochs) has enough of them to lower the rate.
- With ``imu_prior`` the refinement starts from a pose linear in the step's mean gyro, fitted
  to the training data before the first step (:func:`fit_prior`) and fixed.
- ``pose_norm``: every pose error (pose loss, critic weight) is divided by the training
  targets' standard deviation of its component; alpha, beta and gamma stay the paper's. The
  critic then sees the poses in the same units (``critic_pose_std``).
- ``critic_rank`` (20 by default, a deviation from the paper): the critic also learns to order
  each window's iterations by their error (``losses.ranking_loss``), since it selects one.
- ``pose_bias`` (0 by default): weight of the batch-mean error term (``losses.bias_losses``).
- ``critic_stage`` (0 by default; 400 in the learning benchmark's recipe): after the joint
  training, that many critic-only steps on the frozen generator in eval mode, the mode the
  critic selects in, the critic's rate falling linearly from ``critic_stage_lr`` to 0 (a
  settled critic at the end). In joint training the critic sees the generator in train mode
  (BatchNorm batch statistics, dropout); trained only so, it picked iteration 1 or 2 in 3-6 %
  of the windows at selection (README, attempt 11). With a time limit the joint stage ends
  early by the stage's estimated time (``STAGE_STEP_COST`` joint steps a stage step), so that
  both fit.

- The critic steps use the generator's poses of this batch, computed once without gradients.
- The adversarial term reaches the generator through its poses only (encodings detached).
- Noise z and the gradient-penalty factors come from a generator seeded by (seed, step) for the
  whole global batch; each rank takes its slice. Together with the data order (a permutation per
  epoch seeded by (seed, epoch)) and the saved torch RNG (dropout), a resumed run continues
  exactly, and N ranks compute what one process computes on the same global batch.
- Several processes (``torchrun``): every rank holds the whole model, takes its share of each
  global batch, and gradients are averaged across ranks after each backward pass (the
  all-reduce that DistributedDataParallel performs, done explicitly because the critic's
  gradient penalty needs a double backward over several critic passes, which DDP's reducer does
  not support). Backend gloo on CPU, nccl on GPU. Rank 0 writes the log and checkpoints.
  BatchNorm: synchronised across ranks on CUDA (SyncBatchNorm); on CPU each rank normalises
  its own slice, so N CPU ranks equal one process only with ``norm='group'``.

Outputs in the run folder: ``ckpt.pt`` (latest, resumable), ``log.csv`` (every loss term per
step), ``critic_stage.csv`` (the critic stage's terms per step), TensorBoard events when
``tensorboard`` is installed.
"""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass, field
import json
import math
import os
from pathlib import Path
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
import torch
import torch.distributed as dist
from tqdm import tqdm
from xirvio_ros import __version__
from xirvio_ros.checkpoint import (
    checkpoint_config,
    CKPT_FORMAT,
    read_checkpoint,
    upgrade_state,
    write_checkpoint,
)
from xirvio_ros.device import pick_device
from xirvio_ros.errors import XirvioError
from xirvio_ros.fsutil import run_lock
from xirvio_ros.imu import gyro_step_mean_np
from xirvio_ros.model.config import preset, XirvioConfig
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.train.flowcache import FlowSettings
from xirvio_ros.train.losses import (
    adversarial_loss,
    bias_losses,
    critic_loss,
    CriticTerms,
    iteration_weights,
    pose_losses,
)
from xirvio_ros.train.windows import (
    list_sequences,
    load_sequence,
    split_validation,
    WindowSet,
)


LOG_FIELDS = (
    'step', 'epoch', 'lr', 'loss_g', 'loss_pose', 'loss_t', 'loss_r', 'loss_bias', 'loss_adv',
    'loss_c', 'critic_real', 'critic_fake', 'penalty', 'critic_weight', 'critic_rank', 'val_pose',
    'seconds',
)  # fmt: skip
#: The paper's KITTI split: the training sequences (04 is never used) and the evaluated ones.
PAPER_TRAIN = ('00', '01', '02', '06', '08', '09')
EVAL_SEQUENCES = ('05', '07', '10')
KITTI_NAMES = tuple(f'{i:02d}' for i in range(22))
STAGE_FIELDS = (
    'stage_step', 'loss_c', 'critic_real', 'critic_fake', 'penalty', 'critic_rank', 'seconds'
)  # fmt: skip
#: Upper edges of the critic stage's speed bins, m a step (1, 3, 6 and 10 m/s at 10 Hz).
STAGE_SPEED_EDGES_M = (0.1, 0.3, 0.6, 1.0)
#: The time of one critic-stage step in joint steps (measured here: tiny, batch 64, 2 cores).
STAGE_STEP_COST = 0.3


@dataclass
class TrainConfig:
    """One training run (paper defaults; see the module doc)."""

    data: list[Path]
    out: Path
    variant: str = 'tiny'
    flow: str = 'dis'
    dis_preset: str = 'medium'
    flow_hw: tuple[int, int] = (64, 128)
    iterations: int = 16
    dropout: float | None = None
    batch: int = 64
    lr: float = 1e-4
    betas: tuple[float, float] = (0.5, 0.9)
    weight_decay: float = 1e-3
    alpha: float = 100.0
    beta: float = 10.0
    gamma: float = 0.8
    psi: float = 10.0
    critic_steps: int = 2
    patience: int = 10
    factor: float = 0.5
    seed: int = 0
    epochs: int = 10
    max_steps: int | None = None
    minutes: float | None = None
    checkpoint_every: int = 100
    cache_dir: Path | None = None
    progress: bool = True
    sequences: list[str] = field(default_factory=list)
    device: str = 'auto'
    val_fraction: float = 0.1
    val_every: int = 50
    val_windows: int = 512
    pose_norm: bool = False
    critic_centre: float = 1e-2
    critic_rank: float = 20.0
    pose_bias: float = 0.0
    norm: str = 'batch'
    imu_prior: bool = True
    rotation_scale: float | None = None
    critic_stage: int = 0
    critic_stage_lr: float = 1e-3

    def to_dict(self) -> dict[str, Any]:
        """Plain types (paths as strings) for the checkpoint."""
        return json.loads(json.dumps(asdict(self), default=str))


@dataclass
class _State:
    step: int = 0
    epoch: int = 0
    epoch_pose: list[float] = field(default_factory=list)
    stage_step: int = 0
    joint_done: bool = False  # the critic stage has begun: the generator is final


def _frame_interval_s(data: WindowSet) -> float:
    """Return the median frame interval of the training sequences (the export records it)."""
    steps = [np.diff(np.asarray(s.t_ns, np.int64)) for s in data.sequences if len(s.t_ns) > 1]
    return float(np.median(np.concatenate(steps))) * 1e-9 if steps else 0.1


def _world() -> tuple[int, int]:
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def _init_distributed() -> None:
    if int(os.environ.get('WORLD_SIZE', '1')) > 1 and not dist.is_initialized():
        dist.init_process_group('nccl' if torch.cuda.is_available() else 'gloo')


def _average_grads(params: list[torch.nn.Parameter]) -> None:
    _, world = _world()
    if world == 1:
        return
    for p in params:
        if p.grad is not None:
            dist.all_reduce(p.grad, op=dist.ReduceOp.SUM)
            p.grad /= world


def training_sequences(names: list[str], chosen: list[str]) -> tuple[list[str], list[str]]:
    """
    Return the sequences to train on, and the warnings to print.

    ``chosen`` (``--seqs``) wins when given. Otherwise KITTI odometry names (00-21) follow the
    paper's split: only 00, 01, 02, 06, 08 and 09 (never 04, and not the evaluation sequences
    05, 07 and 10); other names are all kept. A warning names every evaluation sequence that
    is trained on.
    """
    if chosen:
        keep = [n for n in names if n in chosen]
    else:
        keep = [n for n in names if n not in KITTI_NAMES or n in PAPER_TRAIN]
    notes = [
        f'warning: sequence {n} is evaluated in the paper split and is in the training set'
        for n in keep
        if n in EVAL_SEQUENCES
    ]
    dropped = sorted(set(names) - set(keep))
    if dropped and not chosen:
        notes.append(f'paper split: not training on {" ".join(dropped)} (--seqs chooses)')
    return keep, notes


def load_data(cfg: TrainConfig) -> WindowSet:
    """Return the training sequences of every ``cfg.data`` root as windows (paper split)."""
    settings = FlowSettings(cfg.flow, cfg.dis_preset, cfg.flow_hw)
    seqs = []
    rank, _ = _world()
    for root in cfg.data:
        names, notes = training_sequences(list_sequences(Path(root)), cfg.sequences)
        if rank == 0:
            for note in notes:
                print(f'{root}: {note}', flush=True)
        seqs += [
            load_sequence(Path(root), n, settings, cache_dir=cfg.cache_dir, progress=cfg.progress)
            for n in names
        ]
    if not seqs:
        raise XirvioError(
            f'no training sequence with poses and imus/*.mat under '
            f'{", ".join(map(str, cfg.data))} (KITTI names outside the paper split 00 01 02 '
            '06 08 09 need --seqs)'
        )
    return WindowSet(seqs)


def model_config(cfg: TrainConfig, data: WindowSet) -> XirvioConfig:
    """Return the model configuration of a new run: the preset with the data's IMU statistics."""
    mean, std = data.imu_statistics()
    changes: dict[str, Any] = {
        'iterations': cfg.iterations,
        'imu_mean': mean,
        'imu_std': std,
        'flow_backend': cfg.flow,
        'flow_input_hw': cfg.flow_hw,
        'norm': cfg.norm,
        'imu_prior': cfg.imu_prior,
    }
    if cfg.dropout is not None:
        changes['dropout'] = cfg.dropout
    if cfg.rotation_scale is not None:
        changes['rotation_scale'] = cfg.rotation_scale
    if cfg.pose_norm:
        changes['critic_pose_std'] = tuple(data.target_std())
    return preset(cfg.variant).with_(**changes)


class Trainer:
    """Holds the model, optimisers, schedulers and the loop state of one run."""

    def __init__(
        self,
        cfg: TrainConfig,
        data: WindowSet,
        model_cfg: XirvioConfig,
        val: WindowSet | None = None,
    ) -> None:
        """Build everything for a fresh run (``resume`` loads a checkpoint over it)."""
        self.cfg = cfg
        self.data = data
        self.val = val
        self.model_cfg = model_cfg
        torch.manual_seed(cfg.seed)
        self.device = pick_device(cfg.device, int(os.environ.get('LOCAL_RANK', '0')))
        self.model = Xirvio(model_cfg)
        if model_cfg.imu_prior:
            fit_prior(self.model, data)
        if _world()[1] > 1 and self.device.type == 'cuda':
            # One set of batch statistics across the ranks (the global batch), as one process.
            self.model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(self.model)
        self.model = self.model.to(self.device)
        std = torch.tensor(data.target_std()) if cfg.pose_norm else None
        self.pose_scale = None if std is None else std.to(self.device)
        self.critic_params = list(self.model.critic.parameters())
        critic_ids = {id(p) for p in self.critic_params}
        self.gen_params = [p for p in self.model.parameters() if id(p) not in critic_ids]
        opt = {'lr': cfg.lr, 'betas': cfg.betas, 'weight_decay': cfg.weight_decay}
        self.opt_g = torch.optim.AdamW(self.gen_params, **opt)
        self.opt_c = torch.optim.AdamW(self.critic_params, **opt)
        sched = {'patience': cfg.patience, 'factor': cfg.factor}
        self.sched_g = torch.optim.lr_scheduler.ReduceLROnPlateau(self.opt_g, **sched)
        self.sched_c = torch.optim.lr_scheduler.ReduceLROnPlateau(self.opt_c, **sched)
        self.lam = iteration_weights(model_cfg.iterations, cfg.gamma).to(self.device)
        self.state = _State()
        self.first_step = 0  # the step this process began at (a resumed run's is later)
        self._speed_bins: list[np.ndarray] | None = None
        rank, world = _world()
        if world > 1:
            for p in self.model.parameters():
                dist.broadcast(p.data, 0)
        self.rank, self.world = rank, world

    @property
    def steps_per_epoch(self) -> int:
        """Global batches per epoch (the last partial batch is dropped)."""
        return max(len(self.data) // self.cfg.batch, 1)

    def _batch_indices(self, step: int) -> np.ndarray:
        epoch, pos = divmod(step, self.steps_per_epoch)
        order = np.random.default_rng([self.cfg.seed, epoch]).permutation(len(self.data))
        if len(order) < self.cfg.batch:
            order = np.resize(order, self.cfg.batch)
        return order[slice(pos * self.cfg.batch, (pos + 1) * self.cfg.batch)]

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
        _average_grads(self.critic_params)
        self.opt_c.step()
        return terms

    def _averaged(self, terms: dict[str, torch.Tensor]) -> dict[str, float]:
        """Return the logged terms as floats, averaged over the ranks."""
        values = torch.stack([v.detach().float() for v in terms.values()])
        if self.world > 1:
            dist.all_reduce(values)
            values /= self.world
        return dict(zip(terms, values.tolist(), strict=True))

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
        flows, imu, target, z, eps = self._local_batch(self._batch_indices(step), step)
        self.model.train()
        with torch.no_grad():
            fake, _, enc, cond = self._generate(flows, imu, z)
        for k in range(cfg.critic_steps):
            terms = self._critic_update(fake, target, enc, cond, eps[k])
        poses, _, enc, cond = self._generate(flows, imu, z)
        loss_t, loss_r = pose_losses(poses, target, self.lam.to(poses.dtype), self.pose_scale)
        loss_pose = loss_t + cfg.beta * loss_r
        bias_t, bias_r = bias_losses(poses, target, self.lam.to(poses.dtype), self.pose_scale)
        loss_bias = bias_t + cfg.beta * bias_r
        scores = self.model.critic.score_iterations(poses, enc.detach(), cond.detach())
        loss_adv = adversarial_loss(scores, self.lam)
        loss_g = cfg.alpha * (loss_pose + cfg.pose_bias * loss_bias) + loss_adv
        self.opt_g.zero_grad(set_to_none=True)
        self.opt_c.zero_grad(set_to_none=True)
        loss_g.backward()
        _average_grads(self.gen_params)
        self.opt_g.step()
        self.opt_c.zero_grad(set_to_none=True)
        out = {
            'loss_g': loss_g, 'loss_pose': loss_pose, 'loss_t': loss_t, 'loss_r': loss_r,
            'loss_bias': loss_bias,
            'loss_adv': loss_adv, 'loss_c': terms.loss, 'critic_real': terms.real,
            'critic_fake': terms.fake, 'penalty': terms.penalty, 'critic_weight': terms.weight,
            'critic_rank': terms.rank,
        }  # fmt: skip
        return self._averaged(out)

    def _stage_indices(self, step: int) -> NDArray[np.int64]:
        """
        Return a batch balanced over speed: for each window a non-empty speed bin, then a window.

        KITTI's training split barely stops (45 of 17060 steps under 0.05 m), the evaluated
        sequences do (05, 07, 10: 73, 77, 22 steps), and a critic trained on uniform batches
        picked iteration 1 in almost exactly those windows (README, attempt 11).
        """
        if self._speed_bins is None:
            bins = np.digitize(self.data.window_speeds_m(), STAGE_SPEED_EDGES_M)
            self._speed_bins = [np.flatnonzero(bins == b) for b in np.unique(bins)]
        rng = np.random.default_rng([self.cfg.seed, 1, step])
        chosen = rng.integers(len(self._speed_bins), size=self.cfg.batch)
        return np.array([rng.choice(self._speed_bins[c]) for c in chosen], dtype=np.int64)

    def critic_stage_step(self) -> dict[str, float]:
        """
        One critic-only step on the frozen generator in eval mode; returns the critic's terms.

        The batch is balanced over speed (:meth:`_stage_indices`); it, the noise and the
        penalty factors are drawn from ``state.step + state.stage_step`` (so a resumed stage
        continues exactly).
        """
        cfg = self.cfg
        step = self.state.step + self.state.stage_step
        done = min(self.state.stage_step / max(cfg.critic_stage, 1), 1.0)
        for group in self.opt_c.param_groups:  # from critic_stage_lr down to 0 at the end
            group['lr'] = cfg.critic_stage_lr * (1.0 - done)
        flows, imu, target, z, eps = self._local_batch(self._stage_indices(step), step)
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
        return self._averaged(out)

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
                lt, lr = pose_losses(poses, target, self.lam.to(poses.dtype), self.pose_scale)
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
            'frame_interval_s': _frame_interval_s(self.data),
            'model': self.model.state_dict(),
            'opt_g': self.opt_g.state_dict(),
            'opt_c': self.opt_c.state_dict(),
            'sched_g': self.sched_g.state_dict(),
            'sched_c': self.sched_c.state_dict(),
            'state': asdict(self.state),
            'rng_torch': torch.get_rng_state(),
            'rng_cuda': torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        }

    def save(self, path: Path) -> None:
        """Write the checkpoint atomically (rank 0 only)."""
        if self.rank == 0:
            write_checkpoint(self.checkpoint(), path)

    def load(self, ckpt: dict[str, Any]) -> None:
        """Restore a checkpoint written by :meth:`save`."""
        state = upgrade_state(ckpt['model'])
        self.model.load_state_dict({k: v.to(self.device) for k, v in state.items()})
        self.opt_g.load_state_dict(ckpt['opt_g'])
        self.opt_c.load_state_dict(ckpt['opt_c'])
        self.sched_g.load_state_dict(ckpt['sched_g'])
        self.sched_c.load_state_dict(ckpt['sched_c'])
        self.state = _State(**ckpt['state'])
        self.first_step = self.state.step
        torch.set_rng_state(ckpt['rng_torch'])
        if torch.cuda.is_available() and ckpt.get('rng_cuda'):
            torch.cuda.set_rng_state_all(ckpt['rng_cuda'])


def _header(path: Path) -> list[str]:
    """Return the column names on the first line of the CSV file at ``path``."""
    with path.open(newline='') as f:
        first = next(csv.reader(f), [])
    return first or list(LOG_FIELDS)


class _Log:
    def __init__(self, out: Path, enabled: bool) -> None:
        self.enabled = enabled
        self.path = out / 'log.csv'
        self.tb = None
        if not enabled:
            return
        new = not self.path.is_file() or self.path.stat().st_size == 0
        columns = list(LOG_FIELDS) if new else _header(self.path)
        self.file = self.path.open('a', newline='')
        # A resumed run keeps the columns its log.csv was started with (an older version's
        # log lacks the newer terms): rows stay aligned with the header.
        self.writer = csv.DictWriter(
            self.file, fieldnames=columns, extrasaction='ignore', restval=''
        )
        if new:
            self.writer.writeheader()
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(out / 'tensorboard'))
        except ImportError:
            self.tb = None

    def write(self, row: dict[str, float]) -> None:
        if not self.enabled:
            return
        self.writer.writerow(row)
        self.file.flush()
        if self.tb is not None:
            for k in LOG_FIELDS[2:-1]:
                self.tb.add_scalar(k, row[k], int(row['step']))

    def close(self) -> None:
        if self.enabled:
            self.file.close()
            if self.tb is not None:
                self.tb.close()


@dataclass(frozen=True)
class TrainSummary:
    """What a run did."""

    out: Path
    steps: int
    windows: int
    seconds: float
    last: dict[str, float]
    stage_steps: int = 0

    def lines(self) -> list[str]:
        """Human-readable report."""
        rate = self.seconds / max(self.steps, 1)
        last = (
            '  last step: '
            + ', '.join(
                f'{k} {self.last[k]:.4g}'
                for k in ('loss_pose', 'loss_adv', 'loss_c', 'critic_rank')
                if k in self.last
            )
            if self.last
            else '  no step taken: the run had reached its stop (raise --max-steps or --epochs)'
        )
        stage = f' and {self.stage_steps} critic-stage steps' if self.stage_steps else ''
        return [
            f'trained {self.steps} steps{stage} on {self.windows} windows in {self.seconds:.0f}'
            f' s ({rate:.2f} s/step); checkpoint {self.out / "ckpt.pt"}',
            last,
        ]


def fit_prior(model: Xirvio, data: WindowSet) -> None:
    """
    Fit the start pose's map from each step's mean gyro to its relative pose.

    Rotation: ``r = c R g`` with R a rotation and c a scale (the step's duration), the
    orthogonal Procrustes fit over every training step. Unlike a free least-squares matrix it
    does not shrink the small roll and pitch rates towards zero, so the start rotation follows
    the gyro on every axis. Translation: the mean training step (no gyro term).
    """
    gyro, target = [], []
    for seq in data.sequences:
        gyro.append(gyro_step_mean_np(seq.imu[..., 3:]))  # [N-1, K, 3] -> [N-1, 3]
        target.append(seq.targets.astype(np.float64))
    g, t = np.concatenate(gyro), np.concatenate(target)  # [N, 3], [N, 6]
    gc, rc = g - g.mean(axis=0), t[:, 3:] - t[:, 3:].mean(axis=0)
    u, _, vt = np.linalg.svd(rc.T @ gc)
    rot = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    scale = float(np.trace(rot.T @ (rc.T @ gc)) / max(float((gc * gc).sum()), 1e-12))
    weight = np.zeros((6, 3))
    weight[3:] = scale * rot
    bias = np.concatenate([t[:, :3].mean(axis=0), np.zeros(3)])
    with torch.no_grad():
        model.prior_weight.copy_(torch.from_numpy(weight))
        model.prior_bias.copy_(torch.from_numpy(bias))


def _stop_step(cfg: TrainConfig, trainer: Trainer) -> int:
    total = cfg.epochs * trainer.steps_per_epoch
    return min(total, cfg.max_steps) if cfg.max_steps is not None else total


def _check_batch(cfg: TrainConfig, windows: int) -> None:
    """Refuse a batch the data cannot fill (it would repeat windows, and grow memory with it)."""
    _, world = _world()
    if cfg.batch > windows:
        raise XirvioError(
            f'--batch {cfg.batch} is more than the {windows} windows of the data; use --batch '
            f'{windows} or less, or add data'
        )
    if cfg.batch < world:
        raise XirvioError(f'--batch {cfg.batch} is less than the {world} processes; raise it')


def _check_finite(
    terms: dict[str, float], step: float, ckpt_path: Path, what: str = 'step', rate: str = '--lr'
) -> None:
    """Stop the run at a NaN or infinite loss, before it is saved over the last good state."""
    bad = [k for k, v in terms.items() if not math.isfinite(v)]
    if not bad:
        return
    kept = (
        f'{ckpt_path} keeps the last good state'
        if ckpt_path.is_file()
        else 'no checkpoint was written'
    )
    raise XirvioError(
        f'{what} {int(step)}: non-finite {", ".join(bad)}; training stopped and {kept} (lower '
        f'{rate}, or check the data and the checkpoint)'
    )


def train(cfg: TrainConfig, resume: bool = False) -> TrainSummary:
    """Train (or, with ``resume``, continue) the run in ``cfg.out``; one run there at a time."""
    _init_distributed()
    with run_lock(cfg.out, enabled=_world()[0] == 0):
        return _train(cfg, resume)


def _train(cfg: TrainConfig, resume: bool) -> TrainSummary:
    _init_distributed()
    rank, _ = _world()
    out = Path(cfg.out)
    ckpt_path = out / 'ckpt.pt'
    if ckpt_path.exists() and not resume:
        raise XirvioError(f'{ckpt_path} exists; pass --resume to continue, or another --out')
    data, val = split_validation(load_data(cfg), cfg.val_fraction)
    _check_batch(cfg, len(data))
    if resume:
        ckpt = read_checkpoint(ckpt_path)
        trainer = Trainer(cfg, data, checkpoint_config(ckpt, ckpt_path), val)
        try:
            trainer.load(ckpt)
        except (KeyError, RuntimeError, TypeError, ValueError) as exc:  # another version's state
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise XirvioError(
                f'{ckpt_path}: cannot resume from it ({first}); it was written by xirvio '
                f'{ckpt.get("package_version", "unknown")}'
            ) from exc
        _warn_stage_change(ckpt, cfg, trainer.state.stage_step, ckpt_path, rank)
    else:
        trainer = Trainer(cfg, data, model_config(cfg, data), val)
    out.mkdir(parents=True, exist_ok=True)  # only now: a failed start leaves no empty folder
    log = _Log(out, rank == 0)
    began = time.perf_counter()
    stop = _stop_step(cfg, trainer)
    deadline = began + cfg.minutes * 60 if cfg.minutes else math.inf
    bar = tqdm(
        total=None if cfg.minutes else stop,  # a time limit: show steps and rate, not an ETA
        initial=trainer.state.step,
        desc='train',
        unit='step',
        disable=not cfg.progress or rank != 0,
    )
    row: dict[str, float] = {}
    try:
        # Once the critic stage has begun the generator is final: it is not trained on.
        while (
            not trainer.state.joint_done
            and trainer.state.step < stop
            and time.perf_counter() < deadline - _stage_reserve_s(cfg, trainer, began)
        ):
            terms = trainer.train_step()
            row = {
                'step': trainer.state.step,
                'epoch': trainer.state.epoch,
                'lr': trainer.opt_g.param_groups[0]['lr'],
                **terms,
                'seconds': time.perf_counter() - began,
            }
            row['val_pose'] = trainer.end_step(terms['loss_pose'])
            log.write(row)
            _check_finite(terms, row['step'], ckpt_path)
            bar.update(1)
            left = f'{max(deadline - time.perf_counter(), 0) / 60:.1f} min' if cfg.minutes else ''
            bar.set_postfix(
                pose=f'{terms["loss_pose"]:.4f}', critic=f'{terms["loss_c"]:.3f}', left=left
            )
            if trainer.state.step % cfg.checkpoint_every == 0:
                trainer.save(ckpt_path)
    finally:
        bar.close()
        log.close()
    if cfg.critic_stage > trainer.state.stage_step:
        trainer.state.joint_done = True
    trainer.save(ckpt_path)
    stage_row = _critic_stage(cfg, trainer, ckpt_path, began)
    return TrainSummary(
        out, trainer.state.step, len(data), time.perf_counter() - began, row or stage_row,
        trainer.state.stage_step,
    )  # fmt: skip


def _warn_stage_change(
    ckpt: dict[str, Any], cfg: TrainConfig, stage_step: int, ckpt_path: Path, rank: int
) -> None:
    """Print a warning when a begun critic stage is resumed with another length or rate."""
    if stage_step == 0 or rank != 0:
        return
    before = ckpt.get('train', {})
    flags = (('critic_stage', '--critic-stage'), ('critic_stage_lr', '--critic-stage-lr'))
    for key, flag in flags:
        old, new = before.get(key), getattr(cfg, key)
        if old is not None and old != new:
            print(
                f'warning: {ckpt_path} is {stage_step} steps into a critic stage begun with '
                f'{flag} {old}; resuming it with {new} changes its rate schedule',
                flush=True,
            )


def _stage_reserve_s(cfg: TrainConfig, trainer: Trainer, began: float) -> float:
    """Seconds to keep for the critic stage: its steps at the joint steps' mean rate."""
    left = cfg.critic_stage - trainer.state.stage_step
    done = trainer.state.step - trainer.first_step
    if left <= 0 or not cfg.minutes or done == 0:
        return 0.0
    return left * STAGE_STEP_COST * (time.perf_counter() - began) / done


def _stage_log(path: Path, kept_steps: int) -> bool:
    """Keep the rows of ``path`` up to stage step ``kept_steps``; return whether it is new."""
    if not path.is_file() or path.stat().st_size == 0:
        return True
    with path.open(newline='') as f:
        rows = [r for r in csv.DictReader(f) if int(r['stage_step']) <= kept_steps]
    with path.open('w', newline='') as f:  # rows past the checkpoint are written again
        writer = csv.DictWriter(f, fieldnames=STAGE_FIELDS, extrasaction='ignore')
        writer.writeheader()
        writer.writerows(rows)
    return False


def _critic_stage(
    cfg: TrainConfig, trainer: Trainer, ckpt_path: Path, began: float
) -> dict[str, float]:
    """Run what is left of the critic stage, logging to ``critic_stage.csv``; its last terms."""
    row: dict[str, float] = {}
    if trainer.state.stage_step >= cfg.critic_stage:
        return row
    path = ckpt_path.parent / 'critic_stage.csv'
    enabled = trainer.rank == 0
    bar = tqdm(
        total=cfg.critic_stage,
        initial=trainer.state.stage_step,
        desc='critic stage',
        unit='step',
        disable=not cfg.progress or not enabled,
    )
    new = _stage_log(path, trainer.state.stage_step) if enabled else False
    with path.open('a', newline='') if enabled else open(os.devnull, 'w') as f:
        writer = csv.DictWriter(f, fieldnames=STAGE_FIELDS, extrasaction='ignore')
        if new:
            writer.writeheader()
        try:
            while trainer.state.stage_step < cfg.critic_stage:
                terms = trainer.critic_stage_step()
                row = {
                    'stage_step': trainer.state.stage_step,
                    **terms,
                    'seconds': time.perf_counter() - began,
                }
                writer.writerow(row)
                f.flush()
                _check_finite(
                    terms, trainer.state.stage_step, ckpt_path, 'critic-stage step',
                    '--critic-stage-lr',
                )  # fmt: skip
                bar.update(1)
                if trainer.state.stage_step % cfg.checkpoint_every == 0:
                    trainer.save(ckpt_path)
        finally:
            bar.close()
    trainer.save(ckpt_path)
    return row
