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

"""rosbag2 via rosbags: the KITTI converter, bag reading, and ``xirvio replay``."""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'kitti2bag': (
        'BagOptions',
        'camera_topics',
        'convert',
        'EXTRINSIC_KEY',
        'extrinsic_parameter',
        'IMU_EXTRINSIC_KEY',
        'read_image',
        'scaled_projection',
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
