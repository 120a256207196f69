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
The synthetic KITTI world.

Trajectories, a ray-cast renderer, IMU simulation, degradations and writers for the KITTI
odometry and raw layouts, so every later stage has data without the KITTI download.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'degrade': (
        'CAMERA_KINDS',
        'Degradation',
        'degrade_image',
        'degrade_imu',
        'degraded_frames',
        'IMU_KINDS',
        'parse_degradation',
        'random_degradations',
        'read_sidecar',
        'SIDECAR',
        'write_sidecar',
    ),
    'imu': (
        'imu_motion',
        'ImuMotion',
        'ImuNoise',
        'NO_NOISE',
        'simulate_imu',
        'T_CAM_IMU',
        'T_VELO_IMU',
    ),
    'oxts_synth': (
        'oxts_from_motion',
        'r_enu_w',
    ),
    'render': (
        'Camera',
        'kitti_like_camera',
        'Renderer',
    ),
    'sequence': (
        'SynthConfig',
        'synthesize',
    ),
    'textures': (
        'facade_texture',
        'ground_texture',
        'sample',
        'sky_texture',
        'Texture',
    ),
    'trajectory': (
        'CAMERA_HZ',
        'CAMERA_HZ_RANGE',
        'camera_t_ns',
        'FRAME_EVERY',
        'frames_in',
        'handheld_path',
        'IMU_RATE_HZ',
        'MOTIONS',
        'poses_at',
        'poses_covering',
        'procedural_trajectory',
        'SAMPLE_NS',
        'Trajectory',
        'trajectory_from_poses',
        'WALK_RADIUS_M',
        'WALK_SPEED_MPS',
    ),
    'world': (
        'build_world',
        'CAMERA_HEIGHT_M',
        'GROUND_CELL_M',
        'ROAD_CLEARANCE_M',
        'World',
        'WorldStyle',
    ),
    'writer': (
        'cam_to_cam',
        'gray',
        'odometry_calib',
        'read_depth_png',
        'write_depth_png',
        'write_png',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
