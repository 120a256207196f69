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
ROS messages without rclpy.

- ``convert``: message -> numpy (stamps, images, IMU samples, transforms, poses);
- ``build``: numpy -> message, for rclpy's classes and the ``rosbags`` type store's alike;
- ``typestore``: the ``rosbags`` Jazzy type store, type names, CDR and the recorded QoS;
- ``diagnostics``: the node's ``/diagnostics`` summary.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'build': (
        'body_twist',
        'camera_info',
        'compressed_image',
        'header',
        'image',
        'imu',
        'ImuStd',
        'JPEG_QUALITY',
        'MessageTypes',
        'odometry',
        'odometry_msg',
        'rosbags_types',
        'tf_message',
        'transform',
        'transform_msg',
        'vector3_stamped',
        'weights_msg',
    ),
    'convert': (
        'any_image_to_numpy',
        'BadMessageError',
        'camera_info_intrinsics',
        'check_image',
        'check_stamp',
        'check_tf_message',
        'compressed_to_numpy',
        'image_to_numpy',
        'imu_to_numpy',
        'is_compressed',
        'matrix_from_pose',
        'matrix_from_transform',
        'stamp_ns',
        'truth_pose',
    ),
    'typestore': (
        'CAMERA_INFO',
        'COMPRESSED_IMAGE',
        'deserialize',
        'IMAGE',
        'IMAGE_TYPES',
        'IMU',
        'ODOMETRY',
        'QOS_DEFAULT',
        'QOS_TF_STATIC',
        'serialize',
        'TF_MESSAGE',
        'TYPESTORE',
        'VECTOR3_STAMPED',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
