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

``forward(poses [B, S, 6], features [B, S, C N_C], cond [B, S, 2 N_C])`` -> ``[B]``; higher
means more like a real (ground-truth) pose sequence (WGAN-GP sign). :func:`score_iterations`
scores all I iterations of a generator output at once: ``[B, I, S, 6]`` -> ``[B, I]``.
"""

import torch
from torch import nn, Tensor
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.transformer import TransformerEncoder


class Critic(nn.Module):
    """Pre-LN transformer encoder with FiLM, mean-pooled over steps, linear score."""

    rotation_scale: float

    def __init__(self, cfg: XirvioConfig) -> None:
        """Build the critic for ``cfg``."""
        super().__init__()
        self.rotation_scale = cfg.rotation_scale
        in_width = 6 + len(cfg.modalities) * cfg.feature_width
        self.encoder = TransformerEncoder(cfg, in_width, cfg.critic_layers)
        self.score = nn.Linear(cfg.feature_width, 1)

    def forward(self, poses: Tensor, features: Tensor, cond: Tensor) -> Tensor:
        """Score ``poses`` ``[B, S, 6]`` given ``features`` and ``cond``: ``[B]``."""
        r = self.rotation_scale
        scale = torch.tensor([1.0, 1.0, 1.0, r, r, r], device=poses.device, dtype=poses.dtype)
        h = self.encoder(torch.cat([poses * scale, features], dim=-1), cond)  # [B, S, N_C]
        return self.score(h.mean(dim=1)).squeeze(-1)  # [B]

    def score_iterations(self, poses: Tensor, features: Tensor, cond: Tensor) -> Tensor:
        """Scores of every iteration: ``poses`` ``[B, I, S, 6]`` -> ``[B, I]``."""
        b, i, s, d = poses.shape
        flat = poses.reshape(b * i, s, d)  # [B I, S, 6]
        feats = features.unsqueeze(1).expand(b, i, s, features.shape[-1]).reshape(b * i, s, -1)
        conds = cond.unsqueeze(1).expand(b, i, s, cond.shape[-1]).reshape(b * i, s, -1)
        return self.forward(flat, feats, conds).view(b, i)  # [B, I]
