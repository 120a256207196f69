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


"""The shared IMU maths: gyro integrals and strapdown integration under gravity."""

import numpy as np
from xirvio_ros.core.geometry import make_pose, so3_exp
from xirvio_ros.core.imu import GRAVITY_MPS2, GRAVITY_W, gyro_rotation, integrated_gyro, strapdown


#: IMU axes in the KITTI world (camera) axes: x forward = z, y left = -x, z up = -y.
R_W_IMU = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
LEVEL_AT_REST = np.array([0.0, 0.0, GRAVITY_MPS2, 0.0, 0.0, 0.0])


def test_gravity_points_down_the_kitti_world_y():
    assert GRAVITY_MPS2 == 9.81
    np.testing.assert_array_equal(GRAVITY_W, [0.0, GRAVITY_MPS2, 0.0])
    # A level IMU at rest reads +g up: R^T (0 - g_w).
    np.testing.assert_allclose(R_W_IMU.T @ -GRAVITY_W, LEVEL_AT_REST[:3], atol=1e-12)


def test_strapdown_at_rest_stays_put():
    start = make_pose(R_W_IMU, [1.0, 2.0, 3.0])
    poses = strapdown(start, np.zeros(3), np.tile(LEVEL_AT_REST, (500, 1)), np.full(500, 0.01))
    assert poses.shape == (501, 4, 4)
    np.testing.assert_allclose(poses, np.broadcast_to(start, poses.shape), atol=1e-9)


def test_strapdown_is_exact_for_constant_acceleration_and_rate():
    forward = LEVEL_AT_REST + [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]  # 0.5 m/s^2 ahead
    vel = R_W_IMU @ [2.0, 0.0, 0.0]  # 2 m/s ahead
    poses = strapdown(
        make_pose(R_W_IMU, np.zeros(3)), vel, np.tile(forward, (100, 1)), np.full(100, 0.01)
    )
    # 1 s: 2 m + 0.25 m along IMU x, which is the world z.
    np.testing.assert_allclose(poses[-1, :3, 3], [0.0, 0.0, 2.25], atol=1e-9)
    turn = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.3])  # 0.3 rad/s about IMU z (yaw left)
    poses = strapdown(np.eye(4), np.zeros(3), np.tile(turn, (50, 1)), np.full(50, 0.02))
    np.testing.assert_allclose(poses[-1, :3, :3], so3_exp([0.0, 0.0, 0.3]), atol=1e-12)


def test_gyro_rotation_between_any_two_times():
    t_ns = np.arange(0, 1_000_000_001, 10_000_000, dtype=np.int64)  # 100 Hz for 1 s
    samples = np.tile([0.0, 0.0, 9.81, 0.1, -0.2, 0.05], (t_ns.size, 1))
    rot = gyro_rotation(t_ns, samples, 123_000_000, 877_000_000)
    np.testing.assert_allclose(rot, so3_exp(np.array([0.1, -0.2, 0.05]) * 0.754), atol=1e-12)


def test_integrated_gyro_is_rate_times_step():
    t_ns = np.array([0, 100_000_000, 250_000_000], dtype=np.int64)
    imu = np.zeros((2, 11, 6), np.float32)
    imu[0, :, 5], imu[1, :, 3] = 0.2, -0.4
    np.testing.assert_allclose(
        integrated_gyro(imu, t_ns), [[0.0, 0.0, 0.02], [-0.06, 0.0, 0.0]], atol=1e-8
    )
