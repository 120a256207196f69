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
The gyro start pose's fit (``imu_prior``): fixed before the first step, never trained.

The refinement starts from ``p_0 = W g + b``, g the step's mean gyro rate; the paper starts
from ``p_0 = 0``. W and b are fitted to the training steps once: trained with the network, W
wandered at the learning rate.
"""

from __future__ import annotations

import numpy as np
import torch
from xirvio_ros.core.imu import gyro_step_mean_np
from xirvio_ros.learning.windows import WindowSet
from xirvio_ros.model.xirvio import Xirvio


def fit_prior(model: Xirvio, data: WindowSet) -> None:
    """
    Fit the start pose's map from each step's mean gyro to its relative pose.

    Rotation: ``r = c R g`` with R a rotation and c a scale (the step's duration), the
    orthogonal Procrustes fit over every training step. Unlike a free least-squares matrix it
    does not shrink the small roll and pitch rates towards zero, so the start rotation follows
    the gyro on every axis. Translation: the mean training step (no gyro term).
    """
    gyro, target = [], []
    for seq in data.sequences:
        gyro.append(gyro_step_mean_np(seq.imu[..., 3:]))  # [N-1, K, 3] -> [N-1, 3]
        target.append(seq.targets.astype(np.float64))
    g, t = np.concatenate(gyro), np.concatenate(target)  # [N, 3], [N, 6]
    gc, rc = g - g.mean(axis=0), t[:, 3:] - t[:, 3:].mean(axis=0)
    u, _, vt = np.linalg.svd(rc.T @ gc)
    rot = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    scale = float(np.trace(rot.T @ (rc.T @ gc)) / max(float((gc * gc).sum()), 1e-12))
    weight = np.zeros((6, 3))
    weight[3:] = scale * rot
    bias = np.concatenate([t[:, :3].mean(axis=0), np.zeros(3)])
    with torch.no_grad():
        model.prior_weight.copy_(torch.from_numpy(weight))
        model.prior_bias.copy_(torch.from_numpy(bias))
