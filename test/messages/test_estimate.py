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

"""The node's parameter checks."""

import pytest
from xirvio_ros.messages.estimate import validate_parameter


@pytest.mark.parametrize(
    ('name', 'value', 'ok'),
    [
        ('iterations', 4, True), ('iterations', 0, False), ('iterations', 65, False),
        ('iterations', 2.5, False), ('iterations', True, False), ('mc_samples', 8, True),
        ('mc_samples', -1, False), ('device', 'cuda', True), ('device', 'tpu', False),
        ('max_imu_gap', 0.05, True), ('max_imu_gap', 0.0, False),
        ('extrinsic', [0.0], True), ('extrinsic', [0, 0, 0, 0, 0, 0, 1], True),
        ('extrinsic', [1.0, 2.0], False), ('odom_frame', 'odom', True),
    ],
)  # fmt: skip
def test_parameter_validation(name, value, ok):
    reason = validate_parameter(name, value)
    assert (reason is None) == ok
    if not ok:
        assert name in reason
