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

The encodings and the IMU condition are the same for every iteration of a call, so their part
of the critic is computed once (:meth:`Critic.context`: the encodings' projection with the
position embedding and every layer's FiLM scale and shift) and shared by every pose scored with
it (:meth:`Critic.score_context`, a whole stack of iterations or one at a time).
"""

from dataclasses import replace

import torch
from torch import nn, Tensor
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.transformer import Film, TransformerEncoder


#: The critic's per-call inputs: the projected encodings with positions ``[B, S, N_C]`` and
#: every layer's FiLM scale and shift ``[B, S, N_C]``.
CriticContext = tuple[Tensor, list[Film]]


def _repeat(x: Tensor, i: int) -> Tensor:
    """``[B, S, D]`` -> ``[B I, S, D]``: each row ``i`` times, row-major (``b * I + i``)."""
    b, s, d = x.shape[0], x.shape[1], x.shape[2]
    return x.unsqueeze(1).expand(b, i, s, d).reshape(b * i, s, d)  # [B I, S, D]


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

    def context(self, features: Tensor, cond: Tensor) -> CriticContext:
        """Return the part of the critic that ``features`` and ``cond`` fix (once per call)."""
        return self.encoder.context(features, cond)

    def score_context(self, poses: Tensor, ctx: CriticContext) -> Tensor:
        """Scores of ``poses`` ``[B, I, S, 6]`` given the call's :meth:`context`: ``[B, I]``."""
        b, i, s, d = poses.shape
        scale = torch.tensor(self.pose_weight, device=poses.device, dtype=poses.dtype)
        extra = self.pose_embed(poses.reshape(b * i, s, d) * scale)  # [B I, S, N_C]
        base, films = ctx
        repeated: list[Film] = []
        for film in films:
            repeated.append((_repeat(film[0], i), _repeat(film[1], i)))
        h = self.encoder.run(_repeat(base, i) + extra, repeated)  # [B I, S, N_C]
        return self.score(h.mean(dim=1)).view(b, i)  # [B, I]

    def score_iterations(self, poses: Tensor, features: Tensor, cond: Tensor) -> Tensor:
        """Scores of every iteration: ``poses`` ``[B, I, S, 6]`` -> ``[B, I]``."""
        return self.score_context(poses, self.context(features, cond))
