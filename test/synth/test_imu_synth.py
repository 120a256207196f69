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

import numpy as np
import pytest
from xirvio_ros.core.geometry import make_pose, so3_exp, so3_log
from xirvio_ros.core.imu import GRAVITY_MPS2
from xirvio_ros.synth.imu import (
    imu_motion,
    ImuNoise,
    NO_NOISE,
    simulate_imu,
    T_CAM_IMU,
)
from xirvio_ros.synth.trajectory import procedural_trajectory, SAMPLE_NS, Trajectory


def circle(speed, radius, seconds=6.0):
    """Camera driving a left (counter-clockwise from above) circle at constant speed."""
    n = int(seconds * 100) + 1
    t = np.arange(n) * 0.01
    heading = speed / radius * t
    rot = so3_exp(np.outer(-heading, [0, 1, 0]))  # yaw about up (-y)
    # Left of forward z is -x; the centre sits `radius` to the left of the start.
    pos = np.stack([-radius * (1 - np.cos(heading)), np.zeros(n), radius * np.sin(heading)], -1)
    t_ns = np.arange(n, dtype=np.int64) * SAMPLE_NS
    return Trajectory(t_ns, make_pose(rot, pos), t_ns[::10])


def test_at_rest_reads_gravity_up():
    n = 301
    t_ns = np.arange(n, dtype=np.int64) * SAMPLE_NS
    traj = Trajectory(t_ns, np.repeat(np.eye(4)[None], n, 0), t_ns[::10])
    imu = simulate_imu(imu_motion(traj), NO_NOISE)
    assert np.allclose(imu, [0, 0, GRAVITY_MPS2, 0, 0, 0], atol=1e-9)


def test_circle_gives_yaw_rate_and_centripetal_accel():
    speed, radius = 10.0, 40.0
    imu = simulate_imu(
        imu_motion(circle(speed, radius), make_pose(T_CAM_IMU[:3, :3], [0, 0, 0])), NO_NOISE
    )
    mid = imu[100:-100]
    assert np.allclose(mid[:, 5], speed / radius, atol=1e-6)  # wz, left turn positive
    assert np.allclose(mid[:, 1], speed**2 / radius, atol=1e-3)  # ay (left), centripetal
    assert np.allclose(mid[:, 2], GRAVITY_MPS2, atol=1e-6)
    assert np.allclose(mid[:, 0], 0, atol=1e-3)


def test_gyro_integrates_to_the_trajectory_rotation():
    traj = procedural_trajectory(80, seed=5)
    motion = imu_motion(traj)
    imu = simulate_imu(motion, NO_NOISE)
    rot = motion.poses_w_imu[:, :3, :3]
    for k in range(0, 700, 37):
        step = so3_log(rot[k].T @ rot[k + 1])
        assert np.allclose(step, 0.005 * (imu[k, 3:] + imu[k + 1, 3:]), atol=1e-6)


def test_noise_statistics_and_seed():
    traj = procedural_trajectory(200, seed=1)
    motion = imu_motion(traj)
    clean = simulate_imu(motion, NO_NOISE)
    noise = ImuNoise(0.05, 0.003, 0.0, 0.0, 0.0, 0.0)
    noisy = simulate_imu(motion, noise, seed=2)
    err = noisy - clean
    assert err[:, :3].std() == pytest.approx(0.05, rel=0.05)
    assert err[:, 3:].std() == pytest.approx(0.003, rel=0.05)
    assert np.array_equal(noisy, simulate_imu(motion, noise, seed=2))
    drift = simulate_imu(motion, ImuNoise(0, 0, 0.01, 0, 0, 0), seed=3) - clean
    assert abs(drift[-1, 0] - drift[0, 0]) > 0.005  # the bias walks


def test_procedural_paths_are_car_like():
    for seed in range(3):
        traj = procedural_trajectory(400, seed=seed)
        pos = traj.poses_w_cam[:, :3, 3]
        speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / 0.01
        assert speed.max() <= 15.0 + 1e-6 and speed.min() >= 0.0
        accel = np.abs(np.diff(speed)) / 0.01
        assert accel.max() < 4.0
        # The camera stays level in roll: its x axis stays horizontal.
        assert np.abs(traj.poses_w_cam[:, 1, 0]).max() < 1e-9


def test_motion_between_samples_at_a_camera_stamp():
    speed, radius = 10.0, 40.0
    traj = circle(speed, radius)
    at = np.array([0, 33_333_333, 3_016_666_667], dtype=np.int64)
    mount = make_pose(T_CAM_IMU[:3, :3], [0, 0, 0])  # at the camera: the camera's circle
    motion = imu_motion(traj, mount, at_t_ns=at)
    on_samples = imu_motion(traj, mount)
    assert np.array_equal(motion.poses_w_imu[0], on_samples.poses_w_imu[0])
    assert np.allclose(np.linalg.norm(motion.vel_w_mps, axis=1), speed, atol=1e-4)
    assert np.allclose(
        np.linalg.norm(motion.accel_w_mps2[1:], axis=1), speed**2 / radius, atol=1e-2
    )
    expected = traj.poses_w_cam[301] @ mount  # 3.01 s; the stamp is 6.7 ms later
    heading = speed / radius * 0.006_666_667
    assert np.linalg.norm(motion.poses_w_imu[2, :3, 3] - expected[:3, 3]) == pytest.approx(
        speed * 0.006_666_667, rel=1e-3
    )
    assert np.linalg.norm(so3_log(expected[:3, :3].T @ motion.poses_w_imu[2, :3, :3])) == (
        pytest.approx(heading, rel=1e-4)
    )
