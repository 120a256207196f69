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
Named training recipes: :class:`~xirvio_ros.learning.train.config.TrainConfig` presets of values.

- ``paper``: exactly the paper's configuration (section III-C, table I): XIRVIO-S with RAFT-S
  flow, p_0 = 0 (no gyro start pose), poses entering the networks unscaled, the plain
  w-weighted WGAN-GP critic (no ranking term, no centring, no critic stage, no batch-mean term,
  dropout 0.1 in the critic as in G_T), AdamW lr 1e-4 for both networks, betas (0.5, 0.9),
  weight decay 1e-3, alpha 100, beta 10, gamma 0.8, I 16, psi 10, batch 64, 2 critic steps a
  generator step, ReduceLROnPlateau (patience 10, factor 0.5), seed 0.
- ``ranked``: what ``xirvio train`` runs without ``--recipe`` (and :class:`TrainConfig`'s
  defaults): the paper's optimiser, schedule and loss weights with XIRVIO-tiny and DIS flow,
  the gyro start pose and the centred critic that also ranks each window's iterations.
- ``xirvio_ros``: the shipped model's (``xirvio bench learn``): ``ranked`` with per-component
  pose normalisation, rotation entering the networks 100x, lr 1e-3 and a 400-step critic stage.
- ``finetune``: a user's fine-tune of a trained model (``--init MODEL.ts`` or a checkpoint, which
  it needs): the shipped model's settings at lr 1e-4 (its last fine-tunes': iteration weights'
  base 0.95, the policy loss), with the variant, flow and view taken from the ``--init`` model,
  a plateau patience of 4 validation rounds (200 steps), a 200-step critic stage, and the
  uncertainty calibrated at the end on the held-out tail (10 %) of every sequence of the user's
  data.

Each departure from the paper is a flag of ``xirvio train``; ``docs/deviations.md`` says why
each is there and what it measured.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.learning.train.config import TrainConfig


#: The paper's hyper-parameters (table I, section III-C), shared by every recipe.
_PAPER_OPTIMISATION: dict[str, Any] = {
    'iterations': 16, 'batch': 64, 'lr': 1e-4, 'betas': (0.5, 0.9), 'weight_decay': 1e-3,
    'patience': 10, 'factor': 0.5, 'seed': 0, 'alpha': 100.0, 'beta': 10.0, 'gamma': 0.8,
    'psi': 10.0, 'critic_steps': 2,
}  # fmt: skip

PAPER: Mapping[str, Any] = MappingProxyType({
    **_PAPER_OPTIMISATION,
    'variant': 's',  # the smallest of the paper's S/M/L (--variant m or l for the others)
    'flow': 'raft_small',  # frozen RAFT-S, 6 updates
    'dropout': 0.1,
    'critic_dropout': 0.1,  # the table's dropout; the critic is G_T's encoder architecture
    'norm': 'batch',  # the standard ResNet's BatchNorm (the paper names no other)
    'imu_prior': False,  # p_0 = 0
    'rotation_scale': 1.0,  # poses enter the networks as they are
    'pose_norm': False,
    'critic_centre': None,  # L_C = E[w C(y_hat)] - E[C(y)] + psi GP
    'critic_rank': 0.0,
    'pose_bias': 0.0,
    'policy_loss': 0.0,
    'critic_stage': 0,
    'imu_10hz_fraction': 0.0,  # 100 Hz IMU only
    'view_hw': (256, 512),  # KITTI's field of view at 256x512: the images the paper feeds RAFT
})  # fmt: skip

RANKED: Mapping[str, Any] = MappingProxyType({
    **_PAPER_OPTIMISATION,
    'variant': 'tiny',  # trains on a CPU
    'flow': 'dis',  # OpenCV DIS outside the network: the real-time choice on a CPU
    'dropout': None,  # the variant's: 0.1
    'critic_dropout': None,  # the model's: 0 (a dropout mask moved the score more than a pose)
    'norm': 'batch',
    'imu_prior': True,  # gives the gyro's rotation a path to the output at its full size
    'rotation_scale': None,  # the model's: 10 (translation and rotation of similar size)
    'pose_norm': False,
    'critic_centre': 1e-2,  # a common offset of the scores earns nothing and is held near 0
    'critic_rank': 20.0,  # the critic selects an iteration, so it learns to order them
    'pose_bias': 0.0,
    'policy_loss': 0.0,
    'critic_stage': 0,
    'imu_10hz_fraction': 0.25,  # KITTI raw synced drives' 10 Hz OXTS is a known input
    'view_hw': (128, 256),  # the canonical camera at the flow's 128x256 (xirvio_ros.core.camera)
})  # fmt: skip

XIRVIO_ROS: Mapping[str, Any] = MappingProxyType({
    **RANKED,
    # A rotation error counts at its own scale (a few mrad a step) next to the translation's.
    'pose_norm': True,
    # With pose normalisation, one optimiser step moves a rotation by a fraction of its spread.
    'rotation_scale': 100.0,
    # For the benchmark's short, time-limited CPU runs (never compared with the paper's 1e-4).
    'lr': 1e-3,
    # The joint training shows the critic the generator in train mode and hardly a standing
    # car; critic-only steps in eval mode with speed-balanced batches, inside the time limit.
    'critic_stage': 400,
})  # fmt: skip

FINETUNE: Mapping[str, Any] = MappingProxyType({
    **XIRVIO_ROS,
    'lr': 1e-4,  # the shipped model's own fine-tunes' rate
    'gamma': 0.95,  # as its last two fine-tunes: iterations that converge early
    'policy_loss': 1.0,  # as its last fine-tune: the flow weight low on degraded frames
    'patience': 4,  # a short run: the rate halves after 200 steps without a better validation
    'critic_stage': 200,  # the critic refreshed on the fine-tuned generator, inside the time
})  # fmt: skip

#: Every recipe by name.
RECIPES: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {'paper': PAPER, 'ranked': RANKED, 'xirvio_ros': XIRVIO_ROS, 'finetune': FINETUNE}
)
#: The recipes that start from a trained model (``--init``), and take its model settings.
FROM_MODEL = ('finetune',)
#: What ``xirvio train`` uses without ``--recipe``: the training it ran before recipes had names.
DEFAULT_RECIPE = 'ranked'


def train_config(recipe: str, resuming: bool = False, **values: Any) -> TrainConfig:
    """
    Return the :class:`TrainConfig` of ``recipe`` with ``values`` over it.

    ``resuming``: the run continues (``--resume``), so a fine-tune needs no ``--init``.
    ``values`` give what a recipe leaves open (``data``, ``out``, the run's length, ...) and
    override the recipe's own values.

    Raises
    ------
    XirvioError
        On an unknown recipe name.

    """
    if recipe not in RECIPES:
        raise XirvioError(f'recipe {recipe!r}: expected one of {", ".join(RECIPES)}')
    if recipe in FROM_MODEL and values.get('init') is None and not resuming:
        raise XirvioError(
            f'--recipe {recipe} fine-tunes a trained model: give --init MODEL.ts (an exported '
            'model file, such as models/xirvio_synth.ts) or --init RUN/ckpt.pt'
        )
    return TrainConfig(**{**RECIPES[recipe], **values, 'recipe': recipe})
