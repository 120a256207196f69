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
from xirvio_ros.core.geometry import make_pose
from xirvio_ros.kitti.oxts import FIELD_INDEX, oxts_poses_enu
from xirvio_ros.kitti.raw import read_raw_drive
from xirvio_ros.synth.imu import imu_motion, NO_NOISE, simulate_imu, T_CAM_IMU
from xirvio_ros.synth.oxts_synth import oxts_from_motion, r_enu_w
from xirvio_ros.synth.trajectory import procedural_trajectory


def test_oxts_pose_recovers_the_imu_path():
    traj = procedural_trajectory(150, seed=1)
    motion = imu_motion(traj)
    imu = simulate_imu(motion, NO_NOISE)
    oxts = oxts_from_motion(traj.t_ns, motion, imu, heading0_rad=0.7)
    poses = oxts_poses_enu(oxts)
    expected = make_pose(r_enu_w(0.7), [0, 0, 0]) @ motion.poses_w_imu
    expected[:, :3, 3] -= expected[0, :3, 3]
    assert np.abs(poses[:, :3, 3] - expected[:, :3, 3]).max() < 1e-5
    assert np.abs(poses[:, :3, :3] - expected[:, :3, :3]).max() < 1e-9
    speed = np.linalg.norm(motion.vel_w_mps, axis=1)
    vf, vl = oxts.values[:, FIELD_INDEX['vf']], oxts.values[:, FIELD_INDEX['vl']]
    assert np.allclose(np.hypot(vf, vl), speed, atol=0.05)  # gentle slopes
    assert np.array_equal(oxts.imu_samples(), imu)


def test_raw_layout_oxts_consistent_with_images(synth_raw):
    drive = read_raw_drive(synth_raw)
    assert np.array_equal(drive.oxts.t_ns, drive.cameras[2].t_ns)
    assert drive.oxts_100hz.t_ns.size == 111
    assert np.all(np.diff(drive.oxts_100hz.t_ns) == 10_000_000)
    assert np.allclose(drive.t_cam_imu(2), T_CAM_IMU, atol=1e-9)
    sync_poses = oxts_poses_enu(drive.oxts)
    fast_poses = oxts_poses_enu(drive.oxts_100hz)
    assert np.allclose(sync_poses[:, :3, 3], fast_poses[::10, :3, 3], atol=1e-6)
