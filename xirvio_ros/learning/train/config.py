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
One training run's configuration, saved in every checkpoint (``ckpt['train']``).

The defaults are the ``ranked`` recipe of :mod:`xirvio_ros.learning.train.recipes` (what ``xirvio
train`` runs without ``--recipe``); the recipes module names the paper's configuration and the
shipped model's. Every value that is not the paper's is marked below and listed in
``docs/deviations.md``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json
from pathlib import Path
from typing import Any


@dataclass
class TrainConfig:
    """One training run (see the module doc; the fields' comments say what each does)."""

    data: list[Path]  # odometry-layout roots
    out: Path  # the run folder: ckpt.pt, log.csv, critic_stage.csv
    recipe: str = 'ranked'  # the recipe these values started from (train.recipes)
    # The model.
    variant: str = 'tiny'  # tiny (this project's), s, m, l (the paper's table I)
    flow: str = 'dis'  # the frozen flow backend: dis, or raft_small (the paper's RAFT-S)
    dis_preset: str = 'medium'  # DIS preset: ultrafast, fast, medium
    flow_hw: tuple[int, int] = (64, 128)  # the flow grid fed to the ResNet
    # Share of the training windows whose IMU is 10 Hz (KITTI raw synced drives), interpolated.
    imu_10hz_fraction: float = 0.25
    # The canonical view the flow runs on (xirvio_ros.core.camera); None: images as they come.
    view_hw: tuple[int, int] | None = (128, 256)
    iterations: int = 16  # I, refinement iterations
    dropout: float | None = None  # G_T dropout; None: the variant's (0.1, the paper's)
    critic_dropout: float | None = None  # None: the model's 0 (the paper: 0.1)
    norm: str = 'batch'  # encoder and policy normalisation: batch, group, none
    imu_prior: bool = True  # start pose from the gyro (the paper: p_0 = 0)
    # Rotation's factor where poses enter the networks (None: the model's 10; the paper: 1).
    rotation_scale: float | None = None
    # Iterations that refine the rotation, the later ones keep it (0: all; None: the model's,
    # which for --init is the checkpoint's).
    rotation_iterations: int | None = None
    # Whether L_r counts the rotation of the iterations that keep it (True: every iteration's,
    # which trains the rotating iterations with the weight of all; False: only the rotating
    # iterations' own weights).
    kept_rotation_loss: bool = True
    # Optimisers and schedules (the paper's table I).
    batch: int = 64  # the global batch
    lr: float = 1e-4  # AdamW learning rate of both networks
    betas: tuple[float, float] = (0.5, 0.9)
    weight_decay: float = 1e-3
    patience: int = 10  # ReduceLROnPlateau patience, in validation rounds
    factor: float = 0.5  # ReduceLROnPlateau factor
    seed: int = 0
    # Losses (the paper's section III-C).
    alpha: float = 100.0  # weight of the pose loss in L_G
    beta: float = 10.0  # weight of the rotation in the pose loss and in the critic weight w
    gamma: float = 0.8  # the iteration weights' base
    psi: float = 10.0  # gradient-penalty weight
    critic_steps: int = 2  # critic steps a generator step
    pose_norm: bool = False  # divide every pose error by its component's training spread
    # Weight of the centred critic's squared mean score; None: the paper's plain scores.
    critic_centre: float | None = 1e-2
    critic_rank: float = 20.0  # weight of the critic's ranking of a window's iterations (0: off)
    pose_bias: float = 0.0  # weight of the batch-mean pose error (0: off)
    # Weight of the hinge on degraded camera steps' flow weight (losses.policy_loss; 0: off).
    policy_loss: float = 0.0
    critic_stage: int = 0  # critic-only steps on the frozen generator after training (0: none)
    critic_stage_lr: float = 1e-3  # the critic stage's first rate (falls linearly to 0)
    # Validation: what the plateau scheduler steps on (the paper does not say).
    val_fraction: float = 0.1  # the last part of every sequence held out
    val_every: int = 50  # steps between validation rounds (scheduler steps)
    val_windows: int = 512  # held-out windows a round scores at most
    # The run.
    epochs: int = 10
    max_steps: int | None = None
    minutes: float | None = None  # wall-time limit (the critic stage included)
    checkpoint_every: int = 100  # steps between checkpoints
    cache_dir: Path | None = None  # flow cache (None: ~/.cache/xirvio/flows)
    progress: bool = True  # progress bars
    sequences: list[str] = field(default_factory=list)  # --seqs (empty: the paper split)
    device: str = 'auto'  # auto (CUDA if any), cpu, cuda
    # A fine-tune: start from this checkpoint's networks and model configuration (optimisers,
    # schedules and the step count start afresh); None: new weights.
    init: Path | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain types (paths as strings) for the checkpoint."""
        return json.loads(json.dumps(asdict(self), default=str))
