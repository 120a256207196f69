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
The ``rosbags`` type store of ROS 2 Jazzy: type names, CDR, and the QoS that bags record.

Always ``Stores.ROS2_JAZZY``; never ``LATEST``, which is a later distribution.
"""

from __future__ import annotations

from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as _QosTime
from rosbags.typesys import get_typestore, Stores


TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

IMAGE = 'sensor_msgs/msg/Image'
COMPRESSED_IMAGE = 'sensor_msgs/msg/CompressedImage'
#: The image types the node, replay and play take (image_transport's raw and compressed).
IMAGE_TYPES = (IMAGE, COMPRESSED_IMAGE)
CAMERA_INFO = 'sensor_msgs/msg/CameraInfo'
IMU = 'sensor_msgs/msg/Imu'
ODOMETRY = 'nav_msgs/msg/Odometry'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
VECTOR3_STAMPED = 'geometry_msgs/msg/Vector3Stamped'

_INFINITE = _QosTime(0x7FFFFFFF, 0xFFFFFFFF)


def _qos(depth: int, durability: QosDurability) -> Qos:
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE,
        durability,
        _INFINITE,
        _INFINITE,
        QosLiveliness.AUTOMATIC,
        _INFINITE,
        False,
    )


#: What a stock ``rclpy`` publisher offers (reliable, volatile, depth 10): sensor topics.
QOS_DEFAULT = _qos(10, QosDurability.VOLATILE)
#: What ``tf2_ros.StaticTransformBroadcaster`` offers: ``ros2 bag play`` then serves the static
#: transforms to subscribers that join late.
QOS_TF_STATIC = _qos(1, QosDurability.TRANSIENT_LOCAL)


def serialize(msg: Any, msgtype: str) -> memoryview:
    """CDR bytes of ``msg`` (a message of the Jazzy type store)."""
    return TYPESTORE.serialize_cdr(msg, msgtype)


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """Return the message of type ``msgtype`` in CDR ``data``."""
    return TYPESTORE.deserialize_cdr(data, msgtype)
