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

"""Camera rates (one drive, its images at 10, 15 or 30 Hz, the IMU the same); the handheld walk."""

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import so3_log
from xirvio_ros.synth.imu import imu_motion, simulate_imu
from xirvio_ros.synth.trajectory import (
    camera_t_ns,
    frames_in,
    poses_covering,
    procedural_trajectory,
    trajectory_from_poses,
)


def test_camera_stamps_round_to_the_nanosecond():
    assert camera_t_ns(4, 30.0).tolist() == [0, 33_333_333, 66_666_667, 100_000_000]
    assert camera_t_ns(3).tolist() == [0, 100_000_000, 200_000_000]
    with pytest.raises(XirvioError, match='camera rate 61 Hz: expected 1 to 60 Hz'):
        camera_t_ns(3, 61.0)


@pytest.mark.parametrize(('hz', 'frames'), [(10.0, 151), (15.0, 226), (30.0, 451), (7.0, 106)])
def test_a_drive_of_some_seconds_holds_every_stamp_inside_it(hz, frames):
    assert frames_in(15_000_000_000, hz) == frames
    assert camera_t_ns(frames, hz)[-1] <= 15_000_000_000 < camera_t_ns(frames + 1, hz)[-1]


def test_the_same_seed_gives_the_same_drive_at_every_rate():
    at10 = procedural_trajectory(31, seed=2)  # 3 s
    at30 = procedural_trajectory(91, seed=2, camera_hz=30.0)
    at15 = procedural_trajectory(46, seed=2, camera_hz=15.0)
    for other in (at30, at15):
        assert np.array_equal(other.t_ns, at10.t_ns)
        assert np.array_equal(other.poses_w_cam, at10.poses_w_cam)
    assert at30.frames == 91 and at30.frame_t_ns[-1] == 3_000_000_000
    # Every third 30 Hz image and every other 15 Hz image is a 10 Hz one: the same pose, exactly.
    assert np.array_equal(at30.frame_poses[::3], at10.frame_poses)
    assert np.array_equal(at15.frame_poses[::3], at10.frame_poses[::2])
    imu = simulate_imu(imu_motion(at10), seed=2)
    assert np.array_equal(simulate_imu(imu_motion(at30), seed=2), imu)


def test_images_between_samples_lie_on_the_path():
    traj = procedural_trajectory(31, seed=4, camera_hz=30.0)
    pos, t = traj.poses_w_cam[:, :3, 3], traj.t_ns
    for k in (1, 2, 13, 29):  # 33.3 ms is a third of the way from sample 3 to sample 4, ...
        i = int(traj.frame_t_ns[k] // 10_000_000)
        w = (traj.frame_t_ns[k] - t[i]) / (t[i + 1] - t[i])
        assert 0 < w < 1
        between = (1 - w) * pos[i] + w * pos[i + 1]
        assert np.linalg.norm(traj.frame_poses[k, :3, 3] - between) < 1e-4  # metres
        rot = traj.frame_poses[k, :3, :3]
        to_a = np.linalg.norm(so3_log(traj.poses_w_cam[i, :3, :3].T @ rot))
        to_b = np.linalg.norm(so3_log(rot.T @ traj.poses_w_cam[i + 1, :3, :3]))
        step = np.linalg.norm(
            so3_log(traj.poses_w_cam[i, :3, :3].T @ traj.poses_w_cam[i + 1, :3, :3])
        )
        assert to_a + to_b == pytest.approx(step, abs=1e-9)
        assert to_a == pytest.approx(w * step, abs=1e-6 + 0.05 * step)


def test_a_drive_of_fixed_length_ignores_the_rate():
    ten = procedural_trajectory(frames_in(2_500_000_000, 10.0), seed=1, span_ns=2_500_000_000)
    other = procedural_trajectory(
        frames_in(2_500_000_000, 12.5), seed=1, camera_hz=12.5, span_ns=2_500_000_000
    )
    assert np.array_equal(ten.poses_w_cam, other.poses_w_cam) and ten.t_ns.size == 251
    assert other.frames == 32 and other.frame_t_ns[-1] == 2_480_000_000


def test_a_pose_file_at_another_rate():
    poses = procedural_trajectory(8, seed=3).frame_poses  # 10 Hz poses, 0.7 s
    count = poses_covering(20, 30.0)  # 20 images at 30 Hz end at 633 ms: 8 poses reach 700 ms
    assert count == 8
    traj = trajectory_from_poses(poses[:count], camera_t_ns(20, 30.0))
    assert np.array_equal(traj.frame_poses[::3], poses[:7])
    with pytest.raises(XirvioError, match='lie outside the samples'):
        trajectory_from_poses(poses[:2], camera_t_ns(20, 30.0))


def _walk(seed: int, seconds: float = 180.0, hz: float = 10.0):
    span = round(seconds * 1e9)
    return procedural_trajectory(frames_in(span, hz), seed, hz, span, motion='handheld')


def _speed_and_yaw_rate(traj):
    """Horizontal speed [m/s] and heading rate [rad/s] between consecutive 10 ms samples."""
    pos, fwd = traj.poses_w_cam[:, :3, 3], traj.poses_w_cam[:, :3, 2]
    speed = np.linalg.norm(np.diff(pos[:, [0, 2]], axis=0), axis=1) / 0.01
    heading = np.unwrap(np.arctan2(fwd[:, 0], fwd[:, 2]))
    return speed, np.diff(heading) / 0.01


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_handheld_walk_is_slow_and_turns_often(seed):
    speed, yaw_rate = _speed_and_yaw_rate(_walk(seed))
    assert speed.max() <= 1.5 and 0.4 <= speed.mean() <= 1.0, (speed.max(), speed.mean())
    walking = speed >= 0.3
    radius_m = speed[walking] / np.maximum(np.abs(yaw_rate[walking]), 1e-12)
    assert radius_m.min() >= 1.0, radius_m.min()  # no tighter turn while walking
    assert np.mean(radius_m <= 5.0) >= 0.2  # a fifth of the walking or more is a turn of 1-5 m
    in_place = (speed < 0.05) & (np.abs(yaw_rate) > 0.3)
    assert np.mean(in_place) >= 0.02  # and it turns in place
    assert np.mean(walking) >= 0.6  # most of the time it walks


def test_a_handheld_camera_bobs_and_sways_within_bounds():
    traj = _walk(3, seconds=60.0)
    height_m = -traj.poses_w_cam[:, 1, 3]
    assert 0.01 <= np.ptp(height_m) <= 0.03
    # Pitch and roll of the camera against the level walker: a few degrees, never zero.
    rot = traj.poses_w_cam[:, :3, :3]
    pitch_deg = np.rad2deg(np.arcsin(np.clip(-rot[:, 1, 2], -1, 1)))
    roll_deg = np.rad2deg(np.arctan2(rot[:, 1, 0], rot[:, 1, 1]))
    for angle in (pitch_deg, roll_deg):
        assert 0.5 <= np.abs(angle).max() <= 7.0, np.abs(angle).max()
    motion = imu_motion(traj)
    accel = np.linalg.norm(motion.accel_w_mps2, axis=1)
    gyro = np.abs(motion.gyro_imu_radps)
    assert np.percentile(accel, 99) < 3.5 and gyro.max() < 1.5
    # Smooth to the second derivative: no jump of the acceleration from one sample to the next.
    assert np.abs(np.diff(motion.accel_w_mps2, axis=0)).max() < 0.5


def test_the_same_seed_gives_the_same_walk():
    a, b, c = _walk(5, 20.0), _walk(5, 20.0, hz=20.0), _walk(6, 20.0)
    assert np.array_equal(a.poses_w_cam, b.poses_w_cam)
    assert not np.allclose(a.poses_w_cam[:, :3, 3], c.poses_w_cam[:, :3, 3])
    assert np.array_equal(b.frame_poses[::2], a.frame_poses)


def test_the_car_path_is_unchanged():
    # The figures of the car-like path before the handheld walk was added (seed 0, 10 s).
    traj = procedural_trajectory(100, seed=0)
    assert np.array_equal(
        procedural_trajectory(100, seed=0, motion='car').poses_w_cam, traj.poses_w_cam
    )
    end_m = [-8.627726512843584, -0.01162738629286652, 46.084872421378655]
    np.testing.assert_allclose(traj.poses_w_cam[-1, :3, 3], end_m, rtol=1e-12, atol=1e-12)
    assert traj.poses_w_cam[-1, 0, 2] == pytest.approx(-0.6992719973371774, abs=1e-12)
    other = procedural_trajectory(301, seed=3, camera_hz=20.0)
    end_m = [4.728804968252038, 0.061962368090375745, 68.60964276471786]
    np.testing.assert_allclose(other.poses_w_cam[-1, :3, 3], end_m, rtol=1e-12, atol=1e-12)


def test_an_unknown_motion_is_refused():
    with pytest.raises(XirvioError, match="motion 'boat': expected one of car, handheld"):
        procedural_trajectory(10, motion='boat')
