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

"""kitti2bag's vio_node extrinsic: printed, stored in custom_data, equal to the bag's TF."""

import json

import numpy as np
from xirvio_ros.bag.kitti2bag import convert, EXTRINSIC_KEY, extrinsic_parameter, IMU_EXTRINSIC_KEY
from xirvio_ros.bag.reader import bag_custom_data, read_topics
from xirvio_ros.core.geometry import make_pose, matrix_from_quat_xyzw
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.messages.convert import matrix_from_transform


def _pose(text: str) -> np.ndarray:
    values = json.loads(text)
    return make_pose(matrix_from_quat_xyzw(values[3:7]), values[:3])


def test_every_number_is_a_double_for_ros_parameters() -> None:
    text = extrinsic_parameter(np.eye(4))
    assert text == '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]'
    assert all('.' in v for v in text.strip('[]').split(', '))


def test_stored_extrinsic_equals_the_static_tf(synth_odometry, tmp_path) -> None:
    summary = convert(select_frames(open_source(synth_odometry), None, None), tmp_path / 'b',
                      progress=False)  # fmt: skip
    stored = bag_custom_data(tmp_path / 'b')[EXTRINSIC_KEY]
    assert f'-p "extrinsic:={stored}"' in '\n'.join(summary.lines())
    imu = bag_custom_data(tmp_path / 'b')[IMU_EXTRINSIC_KEY]
    assert f'-p "imu_extrinsic:={imu}"' in '\n'.join(summary.lines())
    tf = read_topics(tmp_path / 'b', ['/tf_static'])['/tf_static'][0][1].transforms[0]
    assert tf.header.frame_id == 'base_link'
    np.testing.assert_allclose(_pose(stored), matrix_from_transform(tf.transform), atol=1e-8)
