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
Generative-iterative pose transformer G_T: Pre-LN encoder-decoder with FiLM from the IMU.

- Encoder input per step: the weighted features ``[B, S, C N_C]`` projected to N_C, plus a
  learned position embedding. Memory ``[B, S, N_C]`` is computed once per call.
- Decoder input per step: the noise z ``[B, S, Z]`` and the pose accumulator p ``[B, S, 6]``
  (rotation scaled by ``rotation_scale``). Each iteration i predicts a delta and
  ``p_i = p_{i-1} + dp_i``; every p_i is kept: ``[B, I, S, 6]``.
- FiLM: every attention output ``a`` becomes ``a * (1 + gamma) + beta`` with ``gamma, beta``
  linear in the step's IMU encodings ``[B, S, 2 N_C]`` (zero-initialised, so FiLM starts as the
  identity).
- For S = 3 full attention is exact (Informer's ProbSparse would select every query).
"""

import torch
from torch import nn, Tensor
from xirvio_ros.model.config import XirvioConfig


class FiLM(nn.Module):
    """Feature-wise affine conditioning: ``x [B, S, D]``, ``cond [B, S, Dc]`` -> ``[B, S, D]``."""

    def __init__(self, cond_width: int, width: int) -> None:
        """Build a zero-initialised FiLM layer."""
        super().__init__()
        self.proj = nn.Linear(cond_width, 2 * width)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        """Condition ``x`` on ``cond``."""
        gamma, beta = self.proj(cond).chunk(2, dim=-1)  # [B, S, D] each
        return x * (1.0 + gamma) + beta


def _ffn(width: int, hidden: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(width, hidden), nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, width)
    )


class EncoderLayer(nn.Module):
    """Pre-LN self-attention + FiLM, then Pre-LN feed-forward: ``[B, S, D] -> [B, S, D]``."""

    def __init__(self, width: int, hidden: int, heads: int, dropout: float, cond: int) -> None:
        """Build the layer."""
        super().__init__()
        self.norm1 = nn.LayerNorm(width)
        self.attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.film = FiLM(cond, width)
        self.norm2 = nn.LayerNorm(width)
        self.ffn = _ffn(width, hidden, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        """Apply the layer to ``x`` conditioned on ``cond``."""
        h = self.norm1(x)
        a, _ = self.attn(h, h, h, need_weights=False)
        x = x + self.drop(self.film(a, cond))
        return x + self.drop(self.ffn(self.norm2(x)))


class DecoderLayer(nn.Module):
    """Pre-LN self-attention, cross-attention to the memory (both with FiLM), feed-forward."""

    def __init__(self, width: int, hidden: int, heads: int, dropout: float, cond: int) -> None:
        """Build the layer."""
        super().__init__()
        self.norm1 = nn.LayerNorm(width)
        self.self_attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.film1 = FiLM(cond, width)
        self.norm2 = nn.LayerNorm(width)
        self.cross_attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.film2 = FiLM(cond, width)
        self.norm3 = nn.LayerNorm(width)
        self.ffn = _ffn(width, hidden, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: Tensor, memory: Tensor, cond: Tensor) -> Tensor:
        """Apply the layer to ``x`` ``[B, S, D]`` given ``memory`` ``[B, S, D]``."""
        h = self.norm1(x)
        a, _ = self.self_attn(h, h, h, need_weights=False)
        x = x + self.drop(self.film1(a, cond))
        h = self.norm2(x)
        a, _ = self.cross_attn(h, memory, memory, need_weights=False)
        x = x + self.drop(self.film2(a, cond))
        return x + self.drop(self.ffn(self.norm3(x)))


class TransformerEncoder(nn.Module):
    """
    Input projection, position embedding, Pre-LN encoder layers, final LayerNorm.

    ``[B, S, D_in]`` with condition ``[B, S, Dc]`` -> ``[B, S, N_C]``.
    """

    def __init__(self, cfg: XirvioConfig, in_width: int, layers: int) -> None:
        """Build the encoder."""
        super().__init__()
        width = cfg.feature_width
        cond = 2 * cfg.feature_width
        self.proj = nn.Linear(in_width, width)
        self.pos = nn.Parameter(torch.zeros(1, cfg.steps, width))
        nn.init.normal_(self.pos, std=0.02)
        self.layers = nn.ModuleList(
            [
                EncoderLayer(width, cfg.hidden_width, cfg.heads, cfg.dropout, cond)
                for _ in range(layers)
            ]
        )
        self.norm = nn.LayerNorm(width)

    def forward(self, x: Tensor, cond: Tensor, extra: Tensor | None = None) -> Tensor:
        """Encode ``x``; ``extra`` ``[B, S, N_C]``, when given, is added to its projection."""
        h = self.proj(x) + self.pos
        if extra is not None:
            h = h + extra
        for layer in self.layers:
            h = layer(h, cond)
        return self.norm(h)


class PoseTransformer(nn.Module):
    """
    G_T: weighted features, IMU condition and noise -> poses of every iteration.

    ``forward(features [B, S, C N_C], cond [B, S, 2 N_C], z [B, S, Z], iterations)`` returns
    ``[B, I, S, 6]`` poses ``[tx, ty, tz, rx, ry, rz]`` (metres, radians).
    """

    rotation_scale: float

    def __init__(self, cfg: XirvioConfig) -> None:
        """Build G_T for ``cfg``."""
        super().__init__()
        width = cfg.feature_width
        cond = 2 * cfg.feature_width
        self.rotation_scale = cfg.rotation_scale
        in_width = len(cfg.modalities) * cfg.feature_width
        self.encoder = TransformerEncoder(cfg, in_width, cfg.transformer_layers)
        self.query = nn.Linear(cfg.noise_width + 6, width)
        self.query_pos = nn.Parameter(torch.zeros(1, cfg.steps, width))
        nn.init.normal_(self.query_pos, std=0.02)
        self.layers = nn.ModuleList(
            [
                DecoderLayer(width, cfg.hidden_width, cfg.heads, cfg.dropout, cond)
                for _ in range(cfg.transformer_layers)
            ]
        )
        self.norm = nn.LayerNorm(width)
        self.head = nn.Linear(width, 6)
        nn.init.normal_(self.head.weight, std=1e-3)
        nn.init.zeros_(self.head.bias)

    def scale(self) -> Tensor:
        """``[6]`` factors from poses to network units (rotation multiplied)."""
        r = self.rotation_scale
        return torch.tensor([1.0, 1.0, 1.0, r, r, r])

    def forward(
        self,
        features: Tensor,
        cond: Tensor,
        z: Tensor,
        iterations: int,
        start: Tensor | None = None,
    ) -> Tensor:
        """Run ``iterations`` refinements from ``start`` ``[B, S, 6]`` (zero if None)."""
        scale = self.scale().to(features.device, features.dtype)
        memory = self.encoder(features, cond)  # [B, S, N_C], once per call
        if start is None:
            p = torch.zeros(features.shape[0], features.shape[1], 6, device=features.device)
        else:
            p = start
        p = p.to(features.dtype)
        poses: list[Tensor] = []
        for _ in range(iterations):
            h = self.query(torch.cat([z, p * scale], dim=-1)) + self.query_pos  # [B, S, N_C]
            for layer in self.layers:
                h = layer(h, memory, cond)
            p = p + self.head(self.norm(h)) / scale  # dp in poses' units
            poses.append(p)
        return torch.stack(poses, dim=1)  # [B, I, S, 6]
