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
The ROS layer, the only one that imports rclpy.

The node and its entry point, ``xirvio play``, the recorder and the live runs over DDS. It
wires ROS to the ROS-free runtime and decides nothing itself.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'live': (
        'dds_environment',
        'image_topic',
        'run_node_on_bag',
        'wait_until_settled',
    ),
    'node': (
        'run',
        'VioNode',
    ),
    'play': (
        'message_class',
        'play',
        'PlayOptions',
        'qos_profile',
        'require_rclpy',
        'run_play',
    ),
    'recorder': ('Recorder',),
    'vio_node': (
        'entry_point',
        'main',
        'START_GRACE_S',
        'StopRequest',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
