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
Typed readers for the KITTI odometry and raw layouts, OXTS packets, calibration and IMU files.

Every reader validates its input and raises :class:`xirvio_ros.core.errors.XirvioError` naming the
file, the line and what was expected. Times are integer nanoseconds (``t_ns``), UTC.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'calib': (
        'CameraCalib',
        'OdometryCalib',
        'read_cam_to_cam',
        'read_odometry_calib',
        'read_rigid',
        't_rectcam_cam0unrect',
        'write_cam_to_cam',
        'write_odometry_calib',
        'write_rigid',
    ),
    'drive_map': (
        'ODOMETRY_TO_RAW',
        'raw_drive_for',
    ),
    'imu_mat': (
        'expected_rows',
        'read_vsvio_imu',
        'row_times_ns',
        'write_vsvio_imu',
    ),
    'odometry': (
        'IMU_CALIB_NAME',
        'list_images',
        'OdometrySequence',
        'read_odometry_sequence',
        'require_sequences',
    ),
    'oxts': (
        'FIELD_INDEX',
        'FIELD_NAMES',
        'latlon_to_mercator',
        'mercator_scale',
        'mercator_to_latlon',
        'OXTS_FIELDS',
        'oxts_poses_enu',
        'OxtsData',
        'read_oxts',
        'write_oxts',
    ),
    'poses': (
        'PoseFile',
        'read_poses',
        'write_poses',
    ),
    'raw': (
        'RawDrive',
        'read_raw_drive',
    ),
    'scoring': ('score_files',),
    'sources': (
        'CAMERA_NAMES',
        'KittiSource',
        'open_source',
        'select_frames',
    ),
    'timestamps': (
        'DEFAULT_START_NS',
        'format_utc_stamp',
        'parse_seconds_ns',
        'parse_utc_stamp',
        'read_times_ns',
        'read_utc_stamps',
        'ROS_MAX_S',
        'write_times_ns',
        'write_utc_stamps',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
