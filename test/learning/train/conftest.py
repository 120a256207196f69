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


"""Helpers of the training tests: per-step arrays built by hand."""

import numpy as np
import pytest
from xirvio_ros.learning.windows import SequenceSteps


def _steps(gyro: np.ndarray, targets: np.ndarray) -> SequenceSteps:
    n = gyro.shape[0]
    imu = np.zeros((n, 11, 6), dtype=np.float32)
    imu[..., 3:] = gyro[:, None, :]
    return SequenceSteps(
        name='x/00', sequence='00', t_ns=np.arange(n + 1) * 100_000_000,
        poses=np.tile(np.eye(4), (n + 1, 1, 1)), flows=np.zeros((n, 2, 4, 8), np.float16),
        imu=imu, targets=targets.astype(np.float32), degraded_visual=np.zeros(n, bool),
        degraded_imu=np.zeros(n, bool),
    )  # fmt: skip


@pytest.fixture
def steps_of():
    """Return a function: (gyro [N, 3], targets [N, 6]) -> a sequence with those steps."""
    return _steps
