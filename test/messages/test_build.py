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

"""Message builders: every one survives a CDR round trip with the Jazzy type store."""

import numpy as np
import pytest
from xirvio_ros.errors import XirvioError
from xirvio_ros.geometry import (
    make_pose,
    matrix_from_quat_xyzw,
    quat_xyzw_from_matrix,
    se3_exp,
    so3_exp,
)
from xirvio_ros.messages import build as m


def _roundtrip(msg, msgtype):
    return m.deserialize(bytes(m.serialize(msg, msgtype)), msgtype)


def test_header_splits_ns_exactly():
    t_ns = 1_317_042_145_964_389_445
    back = _roundtrip(m.image(t_ns, 'cam', np.zeros((2, 3), np.uint8)), m.IMAGE)
    assert back.header.stamp.sec == 1_317_042_145
    assert back.header.stamp.nanosec == 964_389_445
    assert m.stamp_ns(back.header) == t_ns
    with pytest.raises(XirvioError, match='before 1970'):
        m.header(-1, 'cam')


@pytest.mark.parametrize(('shape', 'encoding'), [((4, 5), 'mono8'), ((4, 5, 3), 'rgb8')])
def test_image_roundtrip(shape, encoding):
    pixels = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    back = _roundtrip(m.image(5, 'cam', pixels), m.IMAGE)
    assert back.encoding == encoding
    assert (back.height, back.width) == shape[:2]
    assert back.step == shape[1] * (1 if len(shape) == 2 else 3)
    assert back.is_bigendian == 0
    assert bytes(back.data) == pixels.tobytes()


def test_image_rejects_other_layouts():
    with pytest.raises(XirvioError, match='expected uint8'):
        m.image(0, 'cam', np.zeros((4, 5), np.uint16))
    with pytest.raises(XirvioError, match='expected uint8'):
        m.image(0, 'cam', np.zeros((4, 5, 4), np.uint8))


def test_camera_info_is_rectified_monocular():
    proj = np.array([[700.0, 0, 300, -380.0], [0, 710.0, 150, 2.0], [0, 0, 1, 0.004]])
    back = _roundtrip(m.camera_info(7, 'cam', (375, 1242), proj), m.CAMERA_INFO)
    assert (back.height, back.width) == (375, 1242)
    np.testing.assert_array_equal(back.k.reshape(3, 3), proj[:, :3])
    np.testing.assert_array_equal(back.p.reshape(3, 4)[:, :3], proj[:, :3])
    np.testing.assert_array_equal(back.p.reshape(3, 4)[:, 3], 0.0)
    np.testing.assert_array_equal(back.r.reshape(3, 3), np.eye(3))
    assert back.distortion_model == 'plumb_bob' and not np.any(back.d)


def test_imu_roundtrip_with_and_without_orientation():
    sample = [0.1, -0.2, 9.8, 0.01, -0.02, 0.3]
    rot = so3_exp([0.1, -0.2, 1.5])
    back = _roundtrip(m.imu(9, 'imu_link', sample, quat_xyzw_from_matrix(rot)), m.IMU)
    got = [back.linear_acceleration.x, back.linear_acceleration.y, back.linear_acceleration.z]
    got += [back.angular_velocity.x, back.angular_velocity.y, back.angular_velocity.z]
    assert got == sample
    q = back.orientation
    np.testing.assert_allclose(matrix_from_quat_xyzw([q.x, q.y, q.z, q.w]), rot, atol=1e-12)
    std = m.ImuStd()
    assert back.orientation_covariance[8] == pytest.approx(std.orientation_rad[2] ** 2)
    assert back.linear_acceleration_covariance[4] == pytest.approx(std.accel_m_s2**2)
    no_ori = _roundtrip(m.imu(9, 'imu_link', sample, None), m.IMU)
    assert no_ori.orientation_covariance[0] == -1.0


def test_odometry_and_twist_roundtrip():
    xi = np.array([1.2, 0.1, -0.05, 0.01, 0.02, 0.3])
    prev = make_pose(so3_exp([0, 0, 0.4]), [3.0, 1.0, 0.0])
    curr = prev @ se3_exp(xi * 0.1)
    twist = m.body_twist(prev, curr, 0.1)
    np.testing.assert_allclose(twist, xi, atol=1e-12)
    back = _roundtrip(m.odometry(11, 'odom', 'base_link', curr, twist), m.ODOMETRY)
    assert back.header.frame_id == 'odom' and back.child_frame_id == 'base_link'
    np.testing.assert_allclose(m.matrix_from_pose(back.pose.pose), curr, atol=1e-12)
    lin = back.twist.twist.linear
    assert [lin.x, lin.y, lin.z] == list(twist[:3])
    with pytest.raises(XirvioError, match='positive'):
        m.body_twist(prev, curr, 0.0)


def test_tf_and_vector3_roundtrip():
    pose = make_pose(so3_exp([0.3, -0.1, 0.2]), [1.0, -0.3, 0.7])
    msg = m.tf_message([m.transform(3, 'base_link', 'cam', pose)])
    back = _roundtrip(msg, m.TF_MESSAGE)
    (tf,) = back.transforms
    assert tf.header.frame_id == 'base_link' and tf.child_frame_id == 'cam'
    np.testing.assert_allclose(m.matrix_from_transform(tf.transform), pose, atol=1e-12)
    vec = _roundtrip(m.vector3_stamped(4, 'base_link', [0.5, 1.0, 1.5]), m.VECTOR3_STAMPED)
    assert [vec.vector.x, vec.vector.y, vec.vector.z] == [0.5, 1.0, 1.5]
