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
Feature encoder G_E: flow field -> visual encoding, IMU -> accel and gyro encodings.

- :class:`FlowEncoder`: a 2-D ResNet over a flow field ``[B, 2, H, W]`` -> ``[B, N_C]``.
- :class:`ImuEncoder`: a 1-D ResNet over the K samples of one step ``[B, 3, K]`` -> ``[B, N_C]``;
  XIRVIO has two identical ones, for the accelerometer and for the gyroscope.
- :class:`RaftBackend`: torchvision's RAFT-S, frozen, for the ``raft_small`` backend:
  two uint8 RGB images ``[B, 3, H, W]`` -> flow ``[B, 2, H, W]`` in pixels.

Normalisation (``XirvioConfig.norm``) is BatchNorm by default, as in the standard ResNet the
paper names: in eval mode it is a fixed affine map, so tripling the flow or the gyro rate changes
the encoding (GroupNorm, the third choice, normalises each sample on its own and erases the flow's
magnitude: speed). ``none`` has no normalisation and biases in the convolutions. Models are
exported in eval mode (running statistics). A full-size flow field reaches the ResNet's grid
through :func:`resize_flow` (area average), the same function the ``raft_small`` cache uses.
"""

from pathlib import Path

import torch
from torch import nn, Tensor
import torch.nn.functional as F  # noqa: N812
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.model.config import XirvioConfig


def _groups(channels: int) -> int:
    for g in (8, 4, 2):
        if channels % g == 0:
            return g
    return 1


def make_norm(kind: str, channels: int, dims: int) -> nn.Module:
    """Return the normalisation ``kind`` (``batch``, ``group``, ``none``) for ``dims``-D maps."""
    if kind == 'batch':
        return nn.BatchNorm2d(channels) if dims == 2 else nn.BatchNorm1d(channels)
    if kind == 'group':
        return nn.GroupNorm(_groups(channels), channels)
    return nn.Identity()


def resize_flow(flow: Tensor, out_h: int, out_w: int) -> Tensor:
    """
    Area-average ``flow`` ``[B, 2, H, W]`` onto an ``out_h x out_w`` grid (vectors unchanged).

    The one resizing of a full-size flow field: the ``raft_small`` flow cache and the model's
    input both use it, so training and the runtime see the same input.
    """
    if flow.shape[-2] == out_h and flow.shape[-1] == out_w:
        return flow
    return F.interpolate(flow, size=[out_h, out_w], mode='area')


class ResBlock2d(nn.Module):
    """Conv-norm-ReLU-conv-norm, projected shortcut: ``[B, Ci, H, W] -> [B, Co, H/s, W/s]``."""

    def __init__(self, c_in: int, c_out: int, stride: int, norm: str = 'batch') -> None:
        """Build the block (convolutions carry a bias only without normalisation)."""
        super().__init__()
        bias = norm == 'none'
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=bias)
        self.norm1 = make_norm(norm, c_out, 2)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=bias)
        self.norm2 = make_norm(norm, c_out, 2)
        self.skip = (
            nn.Identity()
            if c_in == c_out and stride == 1
            else nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=bias))
        )

    def forward(self, x: Tensor) -> Tensor:
        """Apply the block."""
        y = F.relu(self.norm1(self.conv1(x)))
        y = self.norm2(self.conv2(y))
        return F.relu(y + self.skip(x))


class ResBlock1d(nn.Module):
    """1-D :class:`ResBlock2d` (kernel 3, stride 1): ``[B, Ci, L] -> [B, Co, L]``."""

    def __init__(self, c_in: int, c_out: int, norm: str = 'batch') -> None:
        """Build the block."""
        super().__init__()
        bias = norm == 'none'
        self.conv1 = nn.Conv1d(c_in, c_out, 3, 1, 1, bias=bias)
        self.norm1 = make_norm(norm, c_out, 1)
        self.conv2 = nn.Conv1d(c_out, c_out, 3, 1, 1, bias=bias)
        self.norm2 = make_norm(norm, c_out, 1)
        self.skip = nn.Identity() if c_in == c_out else nn.Conv1d(c_in, c_out, 1, bias=bias)

    def forward(self, x: Tensor) -> Tensor:
        """Apply the block."""
        y = F.relu(self.norm1(self.conv1(x)))
        y = self.norm2(self.conv2(y))
        return F.relu(y + self.skip(x))


class FlowEncoder(nn.Module):
    """
    2-D ResNet on the flow field: ``[B, 2, H, W]`` (pixels at ``image_hw``) -> ``[B, N_C]``.

    The flow is resized to ``flow_input_hw`` (vectors rescaled with it) and divided by
    ``flow_scale_px``. A stride-2 stem, then ``encoder_layers`` blocks whose width doubles, with
    stride 2, every second block (from N_C / 8 up to N_C), global average pooling and a linear
    layer.
    """

    input_h: int
    input_w: int
    image_h: int
    image_w: int
    flow_scale_px: float

    def __init__(self, cfg: XirvioConfig) -> None:
        """Build the encoder for ``cfg``."""
        super().__init__()
        self.input_h, self.input_w = cfg.flow_input_hw
        self.image_h, self.image_w = cfg.image_hw
        self.flow_scale_px = cfg.flow_scale_px
        width = max(cfg.feature_width // 8, 8)
        self.stem = nn.Sequential(
            nn.Conv2d(2, width, 5, 2, 2, bias=cfg.norm == 'none'),
            make_norm(cfg.norm, width, 2),
            nn.ReLU(),
        )
        blocks = []
        for i in range(cfg.encoder_layers):
            grow = i % 2 == 0
            out = min(width * 2, cfg.feature_width) if grow else width
            blocks.append(ResBlock2d(width, out, 2 if grow else 1, cfg.norm))
            width = out
        self.blocks = nn.Sequential(*blocks)
        self.head = nn.Linear(width, cfg.feature_width)

    def forward(self, flow: Tensor) -> Tensor:
        """Encode ``flow`` ``[B, 2, H, W]``; any H x W, vectors in pixels at ``image_hw``."""
        flow = resize_flow(flow, self.input_h, self.input_w)
        # Rescale the vectors to the resized grid and normalise.
        sx = float(self.input_w) / float(self.image_w) / self.flow_scale_px
        sy = float(self.input_h) / float(self.image_h) / self.flow_scale_px
        scale = torch.tensor([sx, sy], dtype=flow.dtype, device=flow.device).view(1, 2, 1, 1)
        x = self.blocks(self.stem(flow * scale))  # [B, C, h', w']
        return self.head(x.mean(dim=(2, 3)))  # [B, N_C]


class ImuEncoder(nn.Module):
    """1-D ResNet over one step's K samples of one sensor: ``[B, 3, K] -> [B, N_C]``."""

    def __init__(self, cfg: XirvioConfig) -> None:
        """Build the encoder for ``cfg``."""
        super().__init__()
        width = max(cfg.feature_width // 2, 8)
        blocks = [ResBlock1d(3, width, cfg.norm)]
        blocks += [ResBlock1d(width, width, cfg.norm) for _ in range(cfg.encoder_layers - 1)]
        self.blocks = nn.Sequential(*blocks)
        self.head = nn.Linear(width * 2, cfg.feature_width)

    def forward(self, x: Tensor) -> Tensor:
        """Encode ``x`` ``[B, 3, K]``."""
        y = self.blocks(x)  # [B, C, K]
        pooled = torch.cat([y.mean(dim=2), y.amax(dim=2)], dim=1)  # [B, 2C]
        return self.head(pooled)


def _raft_weights(weights: str | Path | None) -> dict[str, Tensor] | None:
    """RAFT-S weights: a file, torchvision's ``Raft_Small_Weights.DEFAULT`` or None (random)."""
    if weights is None:
        return None
    if str(weights) != 'default':
        path = Path(weights)
        if not path.is_file():
            raise XirvioError(f'{path}: RAFT-S weights file not found')
        return torch.load(path, map_location='cpu', weights_only=True)
    from torchvision.models.optical_flow import Raft_Small_Weights

    try:
        return Raft_Small_Weights.DEFAULT.get_state_dict(progress=False)
    except Exception as exc:  # torchvision raises URLError, OSError, RuntimeError...
        raise XirvioError(
            'RAFT-S weights are not in the torch cache and cannot be downloaded '
            f'({type(exc).__name__}); put raft_small_C_T_V2-01064c6d.pth into '
            '$TORCH_HOME/hub/checkpoints (xirvio export also takes --raft-weights FILE), or use '
            'the dis backend (--flow dis)'
        ) from exc


class RaftBackend(nn.Module):
    """
    Frozen torchvision RAFT-S: uint8 RGB ``[B, 3, H, W]`` pairs -> flow ``[B, 2, H, W]``.

    Images are resized to ``image_hw`` and scaled to [-1, 1] as RAFT expects; the flow is in
    pixels at ``image_hw``.
    """

    image_h: int
    image_w: int
    updates: int

    def __init__(self, cfg: XirvioConfig, weights: str | Path | None = 'default') -> None:
        """Build RAFT-S; ``weights``: ``'default'`` (torchvision), a file, or None (random)."""
        super().__init__()
        from torchvision.models.optical_flow import raft_small

        self.image_h, self.image_w = cfg.image_hw
        self.updates = cfg.raft_updates
        self.raft = raft_small(weights=None, progress=False)
        state = _raft_weights(weights)
        if state is not None:
            self.raft.load_state_dict(state)
        self.raft.eval()
        for p in self.raft.parameters():
            p.requires_grad_(False)

    def _prepare(self, img: Tensor) -> Tensor:
        x = img.float()
        if x.shape[-2] != self.image_h or x.shape[-1] != self.image_w:
            size = [self.image_h, self.image_w]
            x = F.interpolate(x, size=size, mode='bilinear', align_corners=False)
        return x / 127.5 - 1.0

    def forward(self, img0: Tensor, img1: Tensor) -> Tensor:
        """Flow from ``img0`` to ``img1`` (uint8 RGB ``[B, 3, H, W]``)."""
        flows = self.raft(self._prepare(img0), self._prepare(img1), self.updates)
        return flows[-1]  # [B, 2, H, W] at image_hw

    def train(self, mode: bool = True) -> 'RaftBackend':
        """Stay in eval mode: the backend is frozen."""
        super().train(False)
        return self
