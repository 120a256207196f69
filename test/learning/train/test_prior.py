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


"""The gyro start pose's fit: a rotation and a scale, on every axis."""

import numpy as np
from xirvio_ros.learning.train.prior import fit_prior
from xirvio_ros.learning.windows import WindowSet
from xirvio_ros.model.config import preset
from xirvio_ros.model.xirvio import Xirvio


def test_prior_fit_recovers_the_gyro_to_camera_rotation(steps_of):
    rng = np.random.default_rng(0)
    gyro = rng.normal(0, [0.02, 0.02, 0.3], size=(400, 3))  # small roll/pitch, large yaw
    r_cam_imu = np.array([[0.0, -1, 0], [0, 0, -1], [1, 0, 0]])  # KITTI: x fwd, y left, z up
    targets = np.zeros((400, 6))
    targets[:, 2] = 1.0
    targets[:, 3:] = 0.1 * gyro @ r_cam_imu.T + rng.normal(0, 2e-4, size=(400, 3))
    model = Xirvio(preset('tiny'))
    fit_prior(model, WindowSet([steps_of(gyro, targets)]))
    w = model.prior_weight.numpy()
    np.testing.assert_allclose(w[3:], 0.1 * r_cam_imu, atol=2e-3)  # no shrinking on any axis
    np.testing.assert_allclose(w[:3], 0.0)
    assert 'prior_weight' not in dict(model.named_parameters())  # fixed, not trained
    np.testing.assert_allclose(model.prior_bias.numpy()[:3], [0, 0, 1], atol=1e-6)
