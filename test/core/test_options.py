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

"""Option ranges: parsed on the command line, checked in library options and node parameters."""

import argparse

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.options import (
    ITERATIONS,
    NODE_ITERATIONS,
    Number,
    pose_parameter,
    Size,
    validate_parameter,
)


def test_number_ranges():
    batch = Number(int, 1, 4096)
    assert batch('64') == 64
    for bad in ('0', '4097', '2.5', 'x'):
        with pytest.raises(argparse.ArgumentTypeError, match='1..4096'):
            batch(bad)
    lr = Number(float, 0.0, 1.0, lo_open=True)
    assert lr('1e-4') == 1e-4
    for bad in ('0', 'nan', 'inf', '-1'):
        with pytest.raises(argparse.ArgumentTypeError, match='> 0 and <= 1'):
            lr(bad)


def test_size_keeps_its_text():
    size = Size(16, 4096)
    assert size('256x512') == '256x512'
    with pytest.raises(argparse.ArgumentTypeError, match='each side 16..4096'):
        size('8x512')


def test_a_range_checks_parsed_values_as_it_parses_text():
    assert ITERATIONS('64') == 64 and ITERATIONS.reason(64, 'iterations') is None
    assert ITERATIONS.reason(0, 'iterations') == 'iterations must be an integer 1..64, got 0'
    assert NODE_ITERATIONS.reason(0, 'iterations') is None  # 0: as trained
    with pytest.raises(XirvioError, match='--iterations must be an integer 1..64, got 65'):
        ITERATIONS.check(65, '--iterations')
    with pytest.raises(XirvioError, match='must be a number'):
        Number(float, 0.0, 1.0).check(float('nan'), 'x')


@pytest.mark.parametrize(
    ('name', 'value', 'ok'),
    [
        ('iterations', 4, True), ('iterations', 0, True), ('iterations', -1, False),
        ('iterations', 65, False), ('iterations', 2.5, False), ('iterations', True, False),
        ('mc_samples', 8, True), ('mc_samples', 0, False), ('device', 'cuda', True),
        ('device', 'tpu', False), ('max_imu_gap', 0.05, True), ('max_imu_gap', 0.0, False),
        ('extrinsic', [0.0], True), ('extrinsic', [0, 0, 0, 0, 0, 0, 1], True),
        ('extrinsic', [1.0, 2.0], False), ('extrinsic', [0, 0, 0, 0, 0, 0, float('inf')], False),
        ('odom_frame', 'odom', True),
    ],
)  # fmt: skip
def test_parameter_validation(name, value, ok):
    reason = validate_parameter(name, value)
    assert (reason is None) == ok
    if not ok:
        assert name in reason


def test_pose_parameter():
    assert pose_parameter('extrinsic', [0.0]) is None
    pose = pose_parameter('extrinsic', [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0005])  # normalised
    np.testing.assert_allclose(pose, [[1, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])
    with pytest.raises(XirvioError, match='imu_extrinsic: a single number must be 0.0'):
        pose_parameter('imu_extrinsic', [1.0])
    with pytest.raises(XirvioError, match='has norm 10; expected a unit .*; pass -p "extrinsic:='):
        pose_parameter('extrinsic', [0, 0, 0, 0, 0, 0, 10.0])
