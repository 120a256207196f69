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
Critic C: the G_T encoder architecture over (pose sequence, encodings) to one unbounded score.

Poses enter divided by ``critic_pose_std`` when the config has it (each component at unit
spread, so a lateral error of 2 cm counts like its spread, not like 2 % of a metre), otherwise
with rotation multiplied by ``rotation_scale``. The critic has its own dropout,
``critic_dropout`` (0 by default).

``forward(poses [B, S, 6], features [B, S, C N_C], cond [B, S, 2 N_C])`` -> ``[B]``; higher
means more like a real (ground-truth) pose sequence (WGAN-GP sign). :func:`score_iterations`
scores all I iterations of a generator output at once: ``[B, I, S, 6]`` -> ``[B, I]``.
"""

from dataclasses import replace

import torch
from torch import nn, Tensor
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.transformer import TransformerEncoder


class Critic(nn.Module):
    """Pre-LN transformer encoder with FiLM, mean-pooled over steps, linear score."""

    pose_weight: list[float]

    def __init__(self, cfg: XirvioConfig) -> None:
        """
        Build the critic for ``cfg``.

        ``pose_embed``: weighted poses ``[B, S, 6]`` -> ``[B, S, N_C]``, added to the encoder's
        projection of the encodings ``[B, S, C N_C]``; ``score``: ``[B, N_C]`` -> ``[B, 1]``.
        """
        super().__init__()
        r = cfg.rotation_scale
        if cfg.critic_pose_std:
            self.pose_weight = [1.0 / float(v) for v in cfg.critic_pose_std]
        else:
            self.pose_weight = [1.0, 1.0, 1.0, r, r, r]
        own = replace(cfg, dropout=cfg.critic_dropout)
        # The pose has its own embedding, added to the encodings' projection: with the pose
        # concatenated to the encodings, a critic trained the same way selected worse
        # iterations (docs/deviations.md).
        self.pose_embed = nn.Linear(6, cfg.feature_width)
        features = len(cfg.modalities) * cfg.feature_width
        self.encoder = TransformerEncoder(own, features, cfg.critic_layers)
        self.score = nn.Linear(cfg.feature_width, 1)

    def forward(self, poses: Tensor, features: Tensor, cond: Tensor) -> Tensor:
        """Score ``poses`` ``[B, S, 6]`` given ``features`` and ``cond``: ``[B]``."""
        scale = torch.tensor(self.pose_weight, device=poses.device, dtype=poses.dtype)
        h = self.encoder(features, cond, self.pose_embed(poses * scale))  # [B, S, N_C]
        return self.score(h.mean(dim=1)).squeeze(-1)  # [B]

    def score_iterations(self, poses: Tensor, features: Tensor, cond: Tensor) -> Tensor:
        """Scores of every iteration: ``poses`` ``[B, I, S, 6]`` -> ``[B, I]``."""
        b, i, s, d = poses.shape
        flat = poses.reshape(b * i, s, d)  # [B I, S, 6]
        feats = features.unsqueeze(1).expand(b, i, s, features.shape[-1]).reshape(b * i, s, -1)
        conds = cond.unsqueeze(1).expand(b, i, s, cond.shape[-1]).reshape(b * i, s, -1)
        return self.forward(flat, feats, conds).view(b, i)  # [B, I]
