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

"""rosbag2 via rosbags: the KITTI and EuRoC converters, bag reading, and ``xirvio replay``."""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'bag2kitti': (
        'Bag2KittiOptions',
        'Bag2KittiSummary',
        'bag_to_kitti',
        'imu_rows',
        'KITTI_OUTPUT',
        'undistortion_maps',
    ),
    'conversion': (
        'BAG_OUTPUT',
        'BagOptions',
        'BagPlan',
        'BagSummary',
        'check_downscale',
        'decoded',
        'downscaled',
        'Event',
        'EXTRINSIC_KEY',
        'extrinsic_parameter',
        'IMU_EXTRINSIC_KEY',
        'IMU_KEY',
        'scaled_projection',
        'SOURCE_KEY',
        'topic_counts',
        'truth_twists',
        'write_bag',
    ),
    'euroc': (
        'EurocSource',
        'open_euroc',
        'select_euroc_frames',
    ),
    'euroc2bag': (
        'convert_euroc',
        'R_BASE_BODY',
        'T_BASE_BODY',
        'TOOL',
    ),
    'euroc_csv': (
        'EurocTruth',
        'read_camera_csv',
        'read_imu_csv',
        'read_truth',
    ),
    'euroc_yaml': (
        'read_camera_yaml',
        'read_imu_yaml',
    ),
    'kitti2bag': (
        'camera_topics',
        'convert',
        'read_image',
    ),
    'plots': (
        'check_plots',
        'write_plots',
    ),
    'reader': (
        'bag_custom_data',
        'BAG_READS',
        'bag_topics',
        'BagReader',
        'BagTopic',
        'iter_messages',
        'iter_raw',
        'read_topics',
        'require_topics',
    ),
    'references': (
        'END_SLACK_NS',
        'gap_reason',
        'OUTSIDE',
        'POSE_TYPES',
        'reference_poses_at',
        'ReferenceStream',
    ),
    'replay': (
        'replay',
        'static_transforms',
    ),
    'summary': (
        'consistency',
        'ReplaySummary',
    ),
    'writer': (
        'add_topic',
        'open_writer',
        'STORAGES',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
