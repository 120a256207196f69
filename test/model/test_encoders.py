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

"""The encoders keep the sensors' magnitudes; the start pose follows the gyro; scripting."""

import pytest
import torch
from torch import nn
from xirvio_ros.model.config import preset
from xirvio_ros.model.encoders import resize_flow
from xirvio_ros.model.xirvio import Xirvio


S, K = 3, 11


def _model(norm: str, variant: str = 'tiny') -> Xirvio:
    torch.manual_seed(0)
    return Xirvio(preset(variant).with_(norm=norm)).eval()


def _flow() -> torch.Tensor:
    gen = torch.Generator().manual_seed(1)
    return torch.randn(4, 2, 64, 128, generator=gen) * 4 + torch.tensor([6.0, 1.0]).view(
        1, 2, 1, 1
    )


def _yaw(rate: float) -> torch.Tensor:
    imu = torch.zeros(1, S, K, 6)
    imu[..., 2] = 9.81
    imu[..., 5] = rate
    return imu


def _rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((b - a).norm() / a.norm())


@pytest.mark.parametrize('norm', ['batch', 'none'])
def test_flow_scale_changes_the_encoding(norm):
    model = _model(norm)
    with torch.no_grad():
        assert _rel(model.encode_flow(_flow()), model.encode_flow(3 * _flow())) > 0.05


def test_group_norm_erases_the_flow_scale():
    # The failure the default norm fixes: under GroupNorm, 3x the flow looks the same.
    model = _model('group')
    with torch.no_grad():
        assert _rel(model.encode_flow(_flow()), model.encode_flow(3 * _flow())) < 1e-3


@pytest.mark.parametrize(('norm', 'low', 'high'), [('batch', 2.5, 3.5), ('none', 2.0, 3.5)])
def test_gyro_scale_reaches_the_encoding(norm, low, high):
    model = _model(norm)
    with torch.no_grad():
        slow, fast = model.encode_imu(_yaw(0.1))[0], model.encode_imu(_yaw(0.3))[0]
    assert low < float(fast.norm() / slow.norm()) < high


def test_group_norm_keeps_little_of_the_gyro_scale():
    model = _model('group')
    with torch.no_grad():
        slow, fast = model.encode_imu(_yaw(0.1))[0], model.encode_imu(_yaw(0.3))[0]
    assert float(fast.norm() / slow.norm()) < 1.5


def test_start_pose_is_linear_in_the_mean_gyro():
    model = _model('batch')
    with torch.no_grad():
        model.prior_weight[4, 2] = -0.1  # yaw rate (IMU z up) -> rotation about camera -y
        model.prior_bias[2] = 1.0
        p0 = model.start_pose(torch.cat([_yaw(0.3), _yaw(-0.3)]))  # [2, S, 6]
    torch.testing.assert_close(p0[0, :, 4], torch.full((S,), -0.03))
    torch.testing.assert_close(p0[1, :, 4], torch.full((S,), 0.03))
    torch.testing.assert_close(p0[:, :, 2], torch.ones(2, S))
    # The first iteration refines from there (an untrained head adds little).
    z = model.noise(2, torch.device('cpu'))
    with torch.no_grad():
        vis = torch.zeros(2, S, model.feature_width)
        poses = model.generate(vis, torch.cat([_yaw(0.3), _yaw(-0.3)]), 1, z)[0]
    assert float((poses[:, 0, :, 3:] - p0[..., 3:]).abs().max()) < 2e-3


def test_start_pose_is_zero_without_the_prior():
    torch.manual_seed(0)
    model = Xirvio(preset('tiny').with_(imu_prior=False)).eval()
    with torch.no_grad():
        model.prior_bias.fill_(1.0)
        assert float(model.start_pose(_yaw(0.3)).abs().max()) == 0.0


@pytest.mark.parametrize('norm', ['batch', 'group', 'none'])
def test_eager_and_scripted_agree_for_every_norm(norm):
    model = _model(norm)
    with torch.no_grad():  # non-trivial running statistics and prior
        for mod in model.modules():
            if isinstance(mod, nn.BatchNorm1d | nn.BatchNorm2d):  # the two the encoders use
                mod.running_mean.uniform_(-0.5, 0.5)
                mod.running_var.uniform_(0.5, 2.0)
        model.prior_weight.normal_(0, 0.1)
    scripted = torch.jit.script(model)
    flow, imu = _flow(), torch.randn(2, S, K, 6)
    torch.testing.assert_close(
        scripted.encode_flow(flow), model.encode_flow(flow), atol=1e-5, rtol=0
    )
    vis = model.encode_flow(flow[:3]).view(1, S, -1).repeat(2, 1, 1)
    torch.manual_seed(2)
    eager = model.infer(vis, imu, 4, 2)
    torch.manual_seed(2)
    script = scripted.infer(vis, imu, 4, 2)
    for a, b in zip(eager, script, strict=True):
        torch.testing.assert_close(b, a, atol=1e-5, rtol=0)


def test_resize_flow_averages_areas_and_keeps_vectors():
    flow = torch.arange(2 * 4 * 4, dtype=torch.float32).view(1, 2, 4, 4)
    out = resize_flow(flow, 2, 2)
    torch.testing.assert_close(out[0, 0, 0, 0], flow[0, 0, :2, :2].mean())
    assert resize_flow(flow, 4, 4) is flow
