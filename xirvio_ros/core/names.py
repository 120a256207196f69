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
Names shared by every layer: the modalities, the frames and the topics.

One home for each: the node, replay, ``xirvio play``, kitti2bag and the CLI read them from here.
Frames follow REP-105 (``odom`` -> ``base_link``); the node's topics are relative to its
name, so the default name ``xirvio`` puts them at ``/xirvio/odom`` and
``/xirvio/policy_weights``.
"""

#: The model's modalities, in the order of every ``[B, C, S]`` weight tensor.
MODALITIES = ('flow', 'imu_rotation', 'imu_translation')

ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
IMU_FRAME = 'imu_link'

#: The node's default name and its outputs (relative names under it, and the resolved ones).
NODE_NAME = 'xirvio'
ODOM_TOPIC = f'/{NODE_NAME}/odom'
WEIGHTS_TOPIC = f'/{NODE_NAME}/policy_weights'
TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'
DIAGNOSTICS_TOPIC = '/diagnostics'
CLOCK_TOPIC = '/clock'

#: What kitti2bag writes (the camera topics come from :func:`kitti_camera_topics`).
KITTI_IMU_TOPIC = '/kitti/oxts/imu'
KITTI_TRUTH_TOPIC = '/kitti/ground_truth/odom'


def camera_info_topic(image_topic: str) -> str:
    """
    Return the ``sensor_msgs/CameraInfo`` topic beside ``image_topic``.

    As image_transport pairs them: ``/cam/image_raw`` -> ``/cam/camera_info``, and so does
    the compressed transport of that topic, ``/cam/image_raw/compressed``.
    """
    raw = image_topic.removesuffix('/compressed')
    return raw.rsplit('/', 1)[0] + '/camera_info'


def kitti_camera_topics(camera_name: str) -> tuple[str, str]:
    """Return the image and camera-info topics kitti2bag writes for ``camera_name``."""
    image = f'/kitti/{camera_name}/image_raw'
    return image, camera_info_topic(image)


def kitti_camera_frame(camera_name: str) -> str:
    """Return the optical frame id kitti2bag writes for ``camera_name``."""
    return f'{camera_name}_optical_frame'


#: The methods of an exported model file (``xirvio export``'s wrapper exports exactly these):
#: the flow encoder and inference, the adaptive inference, and inference in parts, which a
#: runner of the iterations of its own (the native kernel) calls around them.
INFER_METHODS = ('infer', 'encode_flow', 'encode_pair')
ADAPTIVE_METHOD = 'infer_adaptive'
SPLIT_METHODS = (
    'iteration_inputs', 'iteration_gains', 'critic_scores', 'critic_context', 'critic_scores_in',
    'summarise',
)  # fmt: skip
EXPORTED_METHODS = INFER_METHODS + (ADAPTIVE_METHOD,) + SPLIT_METHODS
