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
One frozen configuration per variant: all the model sees, and what every checkpoint stores.

The S/M/L presets are the paper's table I: vector width N_C 256/384/512, conditional (feature)
encoder layers 4/6/8, generator and critic layers 4, hidden widths 512/768/1024, dropout 0.1.
``tiny`` is this project's variant for tests, the demo and CPU training.

Decisions the paper leaves open (also in docs/model.md; departures in docs/deviations.md):

- ``transformer_layers`` counts the layers of the G_T encoder and, again, of its decoder; the
  critic has ``critic_layers`` encoder layers. The attention width is N_C, the feed-forward width
  the hidden width, with ``heads`` heads.
- The flow field (pixels at ``image_hw``) is resized to ``flow_input_hw`` and divided by
  ``flow_scale_px`` before the 2-D ResNet.
- IMU samples are normalised with ``imu_mean`` and ``imu_std`` (set from the training data).
- Normalisation: BatchNorm (``norm``), which keeps each sample's magnitude (see encoders).
- ``imu_prior``: p_0 = W g + b for the step's mean gyro g (rad/s) instead of the paper's p_0 = 0,
  a path that carries the gyro's rotation to the output at its full size; W and b are fitted
  before training (``train.prior.fit_prior``) and then stay fixed.
- Poses enter the decoder as ``[t, r * rotation_scale]`` and each iteration's delta is
  predicted in those units, so translation (metres) and rotation (radians) have similar size.
  The critic takes them the same way, or divided by ``critic_pose_std`` when that is set.
- ``rotation_iterations`` k > 0: only the first k iterations refine the rotation; the later
  ones refine the translation and keep the rotation (0: every iteration refines all six).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
import json
import math
from typing import Any

from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.names import MODALITIES


VARIANTS = ('tiny', 's', 'm', 'l')
NORMS = ('batch', 'group', 'none')


@dataclass(frozen=True)
class XirvioConfig:
    """
    Hyper-parameters of one XIRVIO model.

    Attributes
    ----------
        variant: ``tiny``, ``s``, ``m`` or ``l``.
        feature_width: N_C, the width of each modality's encoding and of attention.
        encoder_layers: Residual blocks in each feature encoder (flow, accel, gyro).
        transformer_layers: G_T encoder layers, and as many decoder layers.
        critic_layers: Critic encoder layers.
        hidden_width: Feed-forward width of G_T and the critic.
        heads: Attention heads.
        dropout: Dropout in G_T (the critic has ``critic_dropout``).
        noise_width: Width of the noise vector z per step.
        iterations: I, refinement iterations the model is trained with.
        window_frames: W, frames per window (S = W - 1 steps).
        imu_samples: K, IMU samples per step.
        image_hw: Model image size (height, width); flow is in pixels at this size.
        flow_input_hw: Size the flow field is resized to before the 2-D ResNet.
        view_hw: Size of the canonical view the flow backend sees (KITTI 00's field of view,
            :func:`xirvio_ros.core.camera.canonical_camera`): every image is warped into it from
            its own camera. ``(0, 0)``: none (a model from before the canonical camera, which
            takes images as they come).
        flow_scale_px: Flow is divided by this before the ResNet.
        flow_backend: ``dis`` (OpenCV DIS, outside the network) or ``raft_small``.
        raft_updates: RAFT's ``num_flow_updates`` (the paper: 6).
        softplus_beta: Softness of the shifted softplus of the policy.
        rotation_scale: Rotation (rad) is multiplied by this where poses enter the networks.
        imu_mean: Per-channel mean of ``[ax, ay, az, wx, wy, wz]``.
        imu_std: Per-channel standard deviation.
        norm: Encoder and policy normalisation: ``batch`` (default), ``group`` or ``none``.
        imu_prior: The refinement starts from a pose linear in the step's mean gyro (fitted
            to the training data) instead of zero.
        critic_dropout: Dropout in the critic (0: none; a dropout mask moved the score more
            than a pose did, and the scores then ignored the pose).
        critic_pose_std: Six per-component spreads the critic divides the poses by (the
            training targets' std under pose normalisation); empty: ``rotation_scale`` as in
            G_T.
        rotation_iterations: How many of the first iterations refine the rotation (0: all).
            The later ones keep it and refine the translation only: on the models trained
            with every iteration refining all six, rotation drift grew with each iteration
            while translation fell (docs/model.md).

    """

    variant: str
    feature_width: int
    encoder_layers: int
    transformer_layers: int
    critic_layers: int
    hidden_width: int
    heads: int
    dropout: float
    noise_width: int = 16
    iterations: int = 16
    window_frames: int = 4
    imu_samples: int = 11
    image_hw: tuple[int, int] = (256, 512)
    flow_input_hw: tuple[int, int] = (64, 128)
    view_hw: tuple[int, int] = (0, 0)
    flow_scale_px: float = 8.0
    flow_backend: str = 'dis'
    raft_updates: int = 6
    softplus_beta: float = 1.0
    rotation_scale: float = 10.0
    imu_mean: tuple[float, ...] = (0.0, 0.0, 9.81, 0.0, 0.0, 0.0)
    imu_std: tuple[float, ...] = (1.0, 1.0, 1.0, 0.05, 0.05, 0.05)
    norm: str = 'batch'
    imu_prior: bool = True
    critic_dropout: float = 0.0
    critic_pose_std: tuple[float, ...] = ()
    rotation_iterations: int = 0
    modalities: tuple[str, ...] = field(default=MODALITIES)

    @property
    def steps(self) -> int:
        """S, relative poses per window."""
        return self.window_frames - 1

    def check(self) -> None:
        """Raise :class:`XirvioError` on an inconsistent configuration."""
        if self.variant not in VARIANTS:
            raise XirvioError(f'variant {self.variant!r}: expected one of {", ".join(VARIANTS)}')
        if self.feature_width % self.heads:
            raise XirvioError(
                f'feature width {self.feature_width} is not divisible by {self.heads} heads'
            )
        if self.flow_backend not in ('dis', 'raft_small'):
            raise XirvioError(f'flow backend {self.flow_backend!r}: expected dis or raft_small')
        if self.norm not in NORMS:
            raise XirvioError(f'norm {self.norm!r}: expected one of {", ".join(NORMS)}')
        if tuple(self.view_hw) != (0, 0) and min(self.view_hw) < 16:
            raise XirvioError(f'view_hw {self.view_hw}: expected at least 16x16 (or 0x0: none)')
        if self.iterations < 1 or self.window_frames < 2 or self.imu_samples < 2:
            raise XirvioError('iterations >= 1, window_frames >= 2 and imu_samples >= 2 needed')
        if len(self.imu_mean) != 6 or len(self.imu_std) != 6 or min(self.imu_std) <= 0:
            raise XirvioError('imu_mean and imu_std need 6 values each, std > 0')
        std = self.critic_pose_std
        if std and (len(std) != 6 or not all(math.isfinite(v) and v > 0 for v in std)):
            raise XirvioError('critic_pose_std needs 6 finite values > 0 (or none)')
        if not 0.0 <= self.critic_dropout < 1.0:
            raise XirvioError(f'critic_dropout {self.critic_dropout}: expected 0 <= p < 1')
        if self.rotation_iterations < 0:
            raise XirvioError(
                f'rotation_iterations {self.rotation_iterations}: expected >= 0 (0: all)'
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain types, for checkpoints and JSON."""
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> XirvioConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise XirvioError(f'model config: unknown keys {", ".join(unknown)}')
        tuples = {k: tuple(v) for k, v in data.items() if isinstance(v, list)}
        cfg = cls(**{**data, **tuples})
        cfg.check()
        return cfg

    def with_(self, **changes: Any) -> XirvioConfig:
        """Return a copy with ``changes`` applied and checked."""
        cfg = replace(self, **changes)
        cfg.check()
        return cfg


def _config(
    variant: str,
    feature_width: int,
    encoder_layers: int,
    transformer_layers: int,
    critic_layers: int,
    hidden_width: int,
    heads: int,
    dropout: float,
) -> XirvioConfig:
    cfg = XirvioConfig(
        variant=variant,
        feature_width=feature_width,
        encoder_layers=encoder_layers,
        transformer_layers=transformer_layers,
        critic_layers=critic_layers,
        hidden_width=hidden_width,
        heads=heads,
        dropout=dropout,
    )
    cfg.check()
    return cfg


def xirvio_tiny() -> XirvioConfig:
    """Test, the demo and CPU training: N_C 32, 2 encoder layers, 1+1 G_T layers."""
    return _config('tiny', 32, 2, 1, 1, 64, 4, 0.1)


def xirvio_s() -> XirvioConfig:
    """XIRVIO-S (paper table I): N_C 256, encoder layers 4, G_T/C 4 layers, hidden 512."""
    return _config('s', 256, 4, 4, 4, 512, 8, 0.1)


def xirvio_m() -> XirvioConfig:
    """XIRVIO-M (paper table I): N_C 384, encoder layers 6, G_T/C 4 layers, hidden 768."""
    return _config('m', 384, 6, 4, 4, 768, 8, 0.1)


def xirvio_l() -> XirvioConfig:
    """XIRVIO-L (paper table I): N_C 512, encoder layers 8, G_T/C 4 layers, hidden 1024."""
    return _config('l', 512, 8, 4, 4, 1024, 8, 0.1)


PRESETS = {'tiny': xirvio_tiny, 's': xirvio_s, 'm': xirvio_m, 'l': xirvio_l}


def preset(variant: str) -> XirvioConfig:
    """Return the preset of ``variant`` (``tiny``, ``s``, ``m``, ``l``)."""
    if variant not in PRESETS:
        raise XirvioError(f'variant {variant!r}: expected one of {", ".join(PRESETS)}')
    return PRESETS[variant]()
