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
Policy encoder G_P: per-step, per-modality weights from the concatenated encodings.

A 1-D ResNet over the S steps of ``[B, S, C * N_C]`` gives logits ``[B, C, S]``, made positive by
a softplus shifted so that ``f(0) = 1`` for any softness beta:
``f(x) = log(1 + exp(beta * x + log(exp(beta) - 1))) / beta``. The weights multiply each
modality's encoding (gated attention); modalities in the order flow, imu_rotation,
imu_translation.
"""

import math

import torch
from torch import nn, Tensor
import torch.nn.functional as F  # noqa: N812
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.encoders import ResBlock1d


def shifted_softplus(x: Tensor, beta: float) -> Tensor:
    """``log(1 + exp(beta x + log(exp(beta) - 1))) / beta``: positive, and 1 at x = 0."""
    shift = math.log(math.expm1(beta))
    return F.softplus(beta * x + shift) / beta


class PolicyEncoder(nn.Module):
    """``[B, S, C * N_C]`` -> weights ``[B, C, S]`` (positive; 1 where the logits are 0)."""

    beta: float

    def __init__(self, cfg: XirvioConfig) -> None:
        """Build G_P for ``cfg``."""
        super().__init__()
        channels = len(cfg.modalities) * cfg.feature_width
        hidden = cfg.feature_width
        self.beta = cfg.softplus_beta
        self.blocks = nn.Sequential(
            ResBlock1d(channels, hidden, cfg.norm), ResBlock1d(hidden, hidden, cfg.norm)
        )
        self.logits = nn.Conv1d(hidden, len(cfg.modalities), 1)
        nn.init.zeros_(self.logits.weight)
        nn.init.zeros_(self.logits.bias)

    def forward(self, features: Tensor) -> Tensor:
        """Weights for ``features`` ``[B, S, C * N_C]``."""
        x = self.blocks(features.transpose(1, 2))  # [B, hidden, S]
        return shifted_softplus(self.logits(x), self.beta)  # [B, C, S]


def apply_weights(features: list[Tensor], weights: Tensor) -> Tensor:
    """Weight each ``[B, S, N_C]`` encoding by its row of ``weights``; concatenated."""
    parts = [f * weights[:, i, :].unsqueeze(-1) for i, f in enumerate(features)]
    return torch.cat(parts, dim=-1)
