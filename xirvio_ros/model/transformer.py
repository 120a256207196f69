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
  ``p_i = p_{i-1} + dp_i``; every p_i is kept: ``[B, I, S, 6]``. With ``rotation_iterations``
  k > 0 the rotation of dp_i is zero for i > k (those iterations refine the translation).
- FiLM: every attention output ``a`` becomes ``a * (1 + gamma) + beta`` with ``gamma, beta``
  linear in the step's IMU encodings ``[B, S, 2 N_C]`` (zero-initialised, so FiLM starts as the
  identity).
- For S = 3 full attention is exact (Informer's ProbSparse would select every query).

Per call, not per iteration: what does not depend on the pose accumulator is computed once
(:meth:`PoseTransformer.context`): the memory, each decoder layer's cross-attention keys and
values of it (in inference with the query and output projections folded in:
:class:`DecoderLayer`), and every FiLM scale and shift. An iteration
(:meth:`PoseTransformer.refine`) then runs only the query, the self-attention (in inference
the fused kernel of ``nn.MultiheadAttention``'s fast path, called directly:
:func:`fused_self_attention`), the cross-attention's scores and weighted sum, the feed-forward
blocks and the head. The parameters are those of the plain layers (the state dict is
unchanged) and the outputs are the plain loop's up to float32 rounding (relative 1e-7;
``test/model/test_xirvio.py`` holds them within 1e-6 for every variant).
"""

import math

import torch
from torch import nn, Tensor
import torch.nn.functional as F  # noqa: N812
from xirvio_ros.model.config import XirvioConfig


#: FiLM of one attention output, computed once per call: ``(1 + gamma, beta)``, ``[B, S, D]``.
Film = tuple[Tensor, Tensor]
#: One decoder layer's per-call inputs (:meth:`DecoderLayer.context`): the cross-attention's
#: keys, values and score offsets, then the FiLM scale and shift of its self-attention and of
#: its cross-attention.
DecoderContext = tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]


class FiLM(nn.Module):
    """Feature-wise affine conditioning: ``x [B, S, D]``, ``cond [B, S, Dc]`` -> ``[B, S, D]``."""

    def __init__(self, cond_width: int, width: int) -> None:
        """Build a zero-initialised FiLM layer."""
        super().__init__()
        self.proj = nn.Linear(cond_width, 2 * width)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def coefficients(self, cond: Tensor) -> Film:
        """Return the scale ``1 + gamma`` and the shift ``beta`` ``[B, S, D]`` of ``cond``."""
        gamma, beta = self.proj(cond).chunk(2, dim=-1)  # [B, S, D] each
        return 1.0 + gamma, beta

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        """Condition ``x`` on ``cond``."""
        scale, shift = self.coefficients(cond)
        return x * scale + shift


def fused(training: bool, heads: int) -> bool:
    """
    Return whether a self-attention runs its fused kernel (:func:`fused_self_attention`).

    Where ``nn.MultiheadAttention``'s own fast path would: eval mode, no autograd, no autocast,
    an even number of heads.
    """
    if training or torch.is_grad_enabled() or torch.is_autocast_enabled():
        return False
    return heads % 2 == 0


def fused_self_attention(
    h: Tensor, heads: int, in_w: Tensor, in_b: Tensor, out_w: Tensor, out_b: Tensor
) -> Tensor:
    """
    Self-attention of ``h`` ``[B, S, D]`` by the kernel of ``nn.MultiheadAttention``'s fast path.

    The same op with the same weights and outputs as the module (where :func:`fused` says it
    would take that path), called directly: TorchScript would otherwise run the module's
    Python-level checks in every layer of every iteration.
    """
    return torch._native_multi_head_attention(
        h, h, h, h.shape[-1], heads, in_w, in_b, out_w, out_b, None, False, True, None
    )[0]  # [B, S, D]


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

    def conditioned(self, x: Tensor, film: Film) -> Tensor:
        """Apply the layer to ``x`` with the FiLM ``film`` of its condition (precomputed)."""
        h = self.norm1(x)
        at = self.attn
        if fused(self.training, at.num_heads):
            w, b = at.out_proj.weight, at.out_proj.bias
            a = fused_self_attention(h, at.num_heads, at.in_proj_weight, at.in_proj_bias, w, b)
        else:
            a, _ = at(h, h, h, need_weights=False)
        x = x + self.drop(a * film[0] + film[1])
        return x + self.drop(self.ffn(self.norm2(x)))

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        """Apply the layer to ``x`` conditioned on ``cond``."""
        return self.conditioned(x, self.film.coefficients(cond))


class DecoderLayer(nn.Module):
    """
    Pre-LN self-attention, cross-attention to the memory (both with FiLM), feed-forward.

    The cross-attention is ``cross_attn``'s (an ``nn.MultiheadAttention``, whose parameters it
    uses), split so that what the memory fixes is computed once per call (:meth:`context`) and
    only what the queries change each iteration (:meth:`step`). In training that is the keys
    and values (the module's own arithmetic, attention dropout included). In inference the
    query and output projections are folded into them as well: with ``q = W_q h + b_q`` the
    scores of head ``n`` and key ``j`` are ``h . (W_q,n^T k_nj) + b_q,n . k_nj``, and the output
    ``W_o [sum_j a_nj v_nj]_n + b_o = sum_nj a_nj (W_o,n v_nj) + b_o``, so an iteration reads
    ``H S`` folded keys and values instead of ``W_q`` and ``W_o`` (the same result up to the
    rounding of float32 sums: within 1e-6).
    """

    heads: int
    width: int

    def __init__(self, width: int, hidden: int, heads: int, dropout: float, cond: int) -> None:
        """Build the layer."""
        super().__init__()
        self.heads = heads
        self.width = width
        self.norm1 = nn.LayerNorm(width)
        self.self_attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.film1 = FiLM(cond, width)
        self.norm2 = nn.LayerNorm(width)
        self.cross_attn = nn.MultiheadAttention(width, heads, dropout=dropout, batch_first=True)
        self.film2 = FiLM(cond, width)
        self.norm3 = nn.LayerNorm(width)
        self.ffn = _ffn(width, hidden, dropout)
        self.drop = nn.Dropout(dropout)

    def _heads(self, x: Tensor) -> Tensor:
        """``[B, S, D]`` -> ``[B, H, S, D / H]``."""
        b, s, per_head = x.shape[0], x.shape[1], self.width // self.heads
        return x.reshape(b, s, self.heads, per_head).transpose(1, 2)  # [B, H, S, D / H]

    def context(self, memory: Tensor, cond: Tensor) -> DecoderContext:
        """
        Return what :meth:`step` needs of ``memory`` ``[B, S, D]`` and ``cond`` (per call).

        In training: the keys and values ``[B, H, S, D / H]`` and an empty tensor; in
        inference: the folded keys ``[B, H S, D]`` (scaled by ``1 / sqrt(D / H)``), the folded
        values ``[B, H S, D]`` and the score offsets ``[B, 1, H S]``. Then the FiLM scale and
        shift of the self-attention and of the cross-attention.
        """
        d, heads = self.width, self.heads
        w, bias = self.cross_attn.in_proj_weight, self.cross_attn.in_proj_bias
        kv = F.linear(memory, w[d:], bias[d:])  # [B, S, 2 D]
        k, v = self._heads(kv[..., :d]), self._heads(kv[..., d:])  # [B, H, S, D / H] each
        s1, b1 = self.film1.coefficients(cond)
        s2, b2 = self.film2.coefficients(cond)
        if self.training:
            return k, v, torch.zeros(0, device=k.device, dtype=k.dtype), s1, b1, s2, b2
        per_head = d // heads
        root = math.sqrt(per_head)
        w_q = w[:d].view(heads, per_head, d)  # [H, D / H, D]
        keys = torch.matmul(k, w_q).flatten(1, 2) / root  # [B, H, S, D] -> [B, H S, D]
        b_q = bias[:d].view(heads, per_head, 1)  # [H, D / H, 1]
        offsets = torch.matmul(k, b_q).flatten(1).unsqueeze(1) / root  # [B, 1, H S]
        w_o = self.cross_attn.out_proj.weight.view(d, heads, per_head).permute(1, 2, 0)
        values = torch.matmul(v, w_o).flatten(1, 2)  # [B, H, S, D] -> [B, H S, D]
        return keys, values, offsets, s1, b1, s2, b2

    def _cross(self, h: Tensor, ctx: DecoderContext) -> Tensor:
        """Cross-attention of the normed ``h`` ``[B, T, D]`` to the memory of ``ctx``."""
        b, t, d = h.shape[0], h.shape[1], self.width
        if self.training:
            w, bias = self.cross_attn.in_proj_weight, self.cross_attn.in_proj_bias
            q = self._heads(F.linear(h, w[:d], bias[:d]))  # [B, H, T, D / H]
            a = F.scaled_dot_product_attention(
                q, ctx[0], ctx[1], dropout_p=self.cross_attn.dropout
            )
            a = a.transpose(1, 2).reshape(b, t, d)  # [B, T, D]
            return self.cross_attn.out_proj(a)
        keys, values, offsets = ctx[0], ctx[1], ctx[2]
        scores = torch.baddbmm(offsets, h, keys.transpose(1, 2))  # [B, T, H S]
        weights = scores.view(b, t, self.heads, -1).softmax(dim=-1)  # [B, T, H, S]
        return torch.baddbmm(self.cross_attn.out_proj.bias, weights.view(b, t, -1), values)

    def step(self, x: Tensor, ctx: DecoderContext) -> Tensor:
        """Apply the layer to ``x`` ``[B, T, D]`` with the :meth:`context` of its call."""
        h = self.norm1(x)
        at = self.self_attn
        if fused(self.training, at.num_heads):
            w, b = at.out_proj.weight, at.out_proj.bias
            a = fused_self_attention(h, at.num_heads, at.in_proj_weight, at.in_proj_bias, w, b)
        else:
            a, _ = at(h, h, h, need_weights=False)
        x = x + self.drop(a * ctx[3] + ctx[4])
        a = self._cross(self.norm2(x), ctx)
        x = x + self.drop(a * ctx[5] + ctx[6])
        return x + self.drop(self.ffn(self.norm3(x)))

    def forward(self, x: Tensor, memory: Tensor, cond: Tensor) -> Tensor:
        """Apply the layer to ``x`` ``[B, S, D]`` given ``memory`` ``[B, S, D]``."""
        return self.step(x, self.context(memory, cond))


class TransformerEncoder(nn.Module):
    """
    Input projection, position embedding, Pre-LN encoder layers, final LayerNorm.

    ``[B, S, D_in]`` with condition ``[B, S, Dc]`` -> ``[B, S, N_C]``. :meth:`context` and
    :meth:`run` split it for the critic, whose encodings stay fixed while its poses change.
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

    def context(self, x: Tensor, cond: Tensor) -> tuple[Tensor, list[Film]]:
        """Return the projected input with positions ``[B, S, N_C]`` and every layer's FiLM."""
        films: list[Film] = []
        for layer in self.layers:
            films.append(layer.film.coefficients(cond))
        return self.proj(x) + self.pos, films

    def run(self, h: Tensor, films: list[Film]) -> Tensor:
        """Run the layers and the final norm on ``h`` ``[B, S, N_C]`` with their ``films``."""
        for i, layer in enumerate(self.layers):
            h = layer.conditioned(h, films[i])
        return self.norm(h)

    def forward(self, x: Tensor, cond: Tensor, extra: Tensor | None = None) -> Tensor:
        """Encode ``x``; ``extra`` ``[B, S, N_C]``, when given, is added to its projection."""
        h, films = self.context(x, cond)
        if extra is not None:
            h = h + extra
        return self.run(h, films)


class PoseTransformer(nn.Module):
    """
    G_T: weighted features, IMU condition and noise -> poses of every iteration.

    ``forward(features [B, S, C N_C], cond [B, S, 2 N_C], z [B, S, Z], iterations)`` returns
    ``[B, I, S, 6]`` poses ``[tx, ty, tz, rx, ry, rz]`` (metres, radians). The same, an
    iteration at a time: :meth:`context` once, then :meth:`refine` per iteration.
    """

    rotation_scale: float
    rotation_iterations: int

    def __init__(self, cfg: XirvioConfig) -> None:
        """Build G_T for ``cfg``."""
        super().__init__()
        width = cfg.feature_width
        cond = 2 * cfg.feature_width
        self.rotation_scale = cfg.rotation_scale
        self.rotation_iterations = cfg.rotation_iterations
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

    def context(self, features: Tensor, cond: Tensor) -> list[DecoderContext]:
        """Return every decoder layer's per-call inputs: the memory's and the FiLM's."""
        memory = self.encoder(features, cond)  # [B, S, N_C], once per call
        ctx: list[DecoderContext] = []
        for layer in self.layers:
            ctx.append(layer.context(memory, cond))
        return ctx

    def step_gains(self, scale: Tensor, iterations: int) -> list[Tensor]:
        """
        Return each iteration's ``[6]`` factors from the head's output to dp, once a call.

        ``1 / scale`` (network units to poses'); for the iterations after the first
        ``rotation_iterations`` (when > 0) the same with the rotation's zeroed.
        """
        gain = 1.0 / scale
        keeping = gain * torch.tensor([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]).to(gain)
        k = self.rotation_iterations
        return [gain if k <= 0 or i < k else keeping for i in range(iterations)]

    def refine(
        self, p: Tensor, z: Tensor, scale: Tensor, ctx: list[DecoderContext], gain: Tensor
    ) -> Tensor:
        """
        One iteration: ``p_i = p_{i-1} + dp_i`` for ``p`` ``[B, S, 6]`` and noise ``z``.

        ``scale`` is :meth:`scale` on ``p``'s device and dtype, ``ctx`` the call's
        :meth:`context`, ``gain`` the iteration's of :meth:`step_gains`.
        """
        h = self.query(torch.cat([z, p * scale], dim=-1)) + self.query_pos  # [B, S, N_C]
        for i, layer in enumerate(self.layers):
            h = layer.step(h, ctx[i])
        return p + self.head(self.norm(h)) * gain  # dp in poses' units

    def start(self, features: Tensor, start: Tensor | None) -> Tensor:
        """Return the accumulator's start ``[B, S, 6]``: ``start``, or zero when None."""
        if start is None:
            return torch.zeros(
                features.shape[0], features.shape[1], 6, device=features.device,
                dtype=features.dtype,
            )  # fmt: skip
        return start.to(features.dtype)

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
        ctx = self.context(features, cond)
        p = self.start(features, start)
        poses: list[Tensor] = []
        for gain in self.step_gains(scale, iterations):
            p = self.refine(p, z, scale, ctx, gain)
            poses.append(p)
        return torch.stack(poses, dim=1)  # [B, I, S, 6]
