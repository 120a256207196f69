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


"""The rest detector and the gyro bias: still steps, a robot at rest, a frozen camera."""

from pathlib import Path

import numpy as np
import pytest
from xirvio_ros.core.imu import GRAVITY_MPS2
from xirvio_ros.runtime.rest import GyroBias, RestDetector, RestSettings


EUROC_IMU = (
    Path(__file__).resolve().parents[2].parent
    / 'shared' / 'data' / 'euroc' / 'V1_01_easy_micro' / 'mav0' / 'imu0' / 'data.csv'
)  # fmt: skip


def _step(accel=(0.0, 0.0, GRAVITY_MPS2), gyro=(0.0, 0.0, 0.0), k=11, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    imu = np.tile(np.array([*accel, *gyro], np.float64), (k, 1))
    return imu + noise * rng.standard_normal(imu.shape)


def test_still_steps_in_a_row_make_a_rest_and_teach_the_bias():
    det = RestDetector()
    bias = np.array([0.01, -0.02, 0.08])
    states = [det.update(_step(gyro=bias, noise=0.01, seed=i), flow_px=0.1) for i in range(6)]
    assert states == [False, False, True, True, True, True]  # after three still steps
    assert det.stops == 1 and det.rest_steps == 4
    np.testing.assert_allclose(det.bias.value, bias, atol=0.01)


def test_motion_in_the_flow_or_the_imu_is_no_rest():
    det = RestDetector()
    for _ in range(5):
        assert not det.update(_step(), flow_px=3.0)  # the camera sees motion
    for _ in range(5):
        assert not det.update(_step(accel=(4.0, 0.0, GRAVITY_MPS2)), flow_px=0.1)  # braking
    for _ in range(5):
        assert not det.update(_step(gyro=(0.0, 0.0, 0.5)), flow_px=0.1)  # turning
    assert det.rest_steps == 0 and not det.bias.known


def test_a_frozen_camera_is_no_rest():
    # A frozen camera repeats its image (zero flow) while the car cruises: the IMU of a car at a
    # constant speed reads as at rest, so the repeated image decides.
    det = RestDetector()
    assert not any(det.update(_step(), flow_px=0.0, repeated=True) for _ in range(6))


def test_one_moving_step_ends_the_rest():
    det = RestDetector(RestSettings(still_steps=2))
    assert [det.update(_step(), 0.1) for _ in range(3)] == [False, True, True]
    assert not det.update(_step(), 5.0)
    assert [det.update(_step(), 0.1) for _ in range(2)] == [False, True]
    assert det.stops == 2


def test_the_bias_is_taken_off_the_gyro_and_bounded():
    bias = GyroBias(max_bias_rps=0.2)
    imu = _step(gyro=(0.0, 0.0, 0.08)).astype(np.float32)
    np.testing.assert_array_equal(bias.removed(imu), imu)  # none known: unchanged
    bias.add(imu[:, 3:])
    np.testing.assert_allclose(bias.removed(imu)[:, 3:], 0.0, atol=1e-7)
    big = GyroBias(max_bias_rps=0.2)
    big.add(np.full((5, 3), 1.0))
    np.testing.assert_allclose(big.value, 0.2)
    big.add(np.full((2, 3), np.nan))  # not finite: not counted
    assert big.samples == 5


@pytest.mark.skipif(not EUROC_IMU.is_file(), reason='../shared/data (the EuRoC excerpt) absent')
def test_the_real_euroc_excerpt_at_rest_is_found_at_rest_and_gives_its_bias():
    data = np.loadtxt(EUROC_IMU, delimiter=',', comments='#')
    imu = np.concatenate([data[:, 4:7], data[:, 1:4]], axis=1)  # accel then gyro, as the model
    det = RestDetector()
    cam = np.loadtxt(
        EUROC_IMU.parents[1] / 'cam0' / 'data.csv', delimiter=',', comments='#', usecols=0
    )
    imu = imu[(data[:, 0] >= cam[0]) & (data[:, 0] <= cam[-1])]  # the camera's 4.7 s
    steps = [imu[i:][:20:2] for i in range(0, len(imu) - 20, 20)]  # 0.1 s steps, K = 10
    states = [det.update(s, flow_px=0.05) for s in steps]
    assert all(states[3:]), 'a MAV on the ground with its rotors running is at rest'
    # The ADIS16448's bias about its z: 0.08 rad/s (24 deg over the 4.7 s).
    np.testing.assert_allclose(det.bias.value, imu[:, 3:].mean(axis=0), atol=0.01)
    assert abs(det.bias.value[2] - 0.08) < 0.01
