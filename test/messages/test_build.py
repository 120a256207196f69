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

import dataclasses
import hashlib

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import (
    make_pose,
    matrix_from_quat_xyzw,
    quat_xyzw_from_matrix,
    se3_exp,
    so3_exp,
)
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import matrix_from_pose, matrix_from_transform, stamp_ns
from xirvio_ros.runtime.estimator import Estimate


TYPES = m.rosbags_types()
T_NS = 1_317_042_146_070_920_448


def _roundtrip(msg, msgtype):
    return ts.deserialize(bytes(ts.serialize(msg, msgtype)), msgtype)


def _estimate(pose=None, cov=None) -> Estimate:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(6, 6)) if cov is None else cov
    return Estimate(
        t_ns=T_NS,
        pose=make_pose(so3_exp([0.1, -0.2, 0.3]), [4.0, -1.0, 0.5]) if pose is None else pose,
        pose_cov=a @ a.T,
        twist=np.array([5.0, 0.1, 0.0, 0.0, 0.01, 0.2]),
        twist_cov=np.eye(6) * 0.01,
        weights=np.array([0.4, 1.2, 1.0]),
        selected=3,
        scores=np.zeros(8),
        degraded=False,
        rel_cam=np.zeros(6),
    )


def test_header_splits_ns_exactly():
    t_ns = 1_317_042_145_964_389_445
    back = _roundtrip(m.image(TYPES, t_ns, 'cam', np.zeros((2, 3), np.uint8)), ts.IMAGE)
    assert back.header.stamp.sec == 1_317_042_145
    assert back.header.stamp.nanosec == 964_389_445
    assert stamp_ns(back.header) == t_ns
    with pytest.raises(XirvioError, match='before 1970'):
        m.header(TYPES, -1, 'cam')


@pytest.mark.parametrize(('shape', 'encoding'), [((4, 5), 'mono8'), ((4, 5, 3), 'rgb8')])
def test_image_roundtrip(shape, encoding):
    pixels = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    back = _roundtrip(m.image(TYPES, 5, 'cam', pixels), ts.IMAGE)
    assert back.encoding == encoding
    assert (back.height, back.width) == shape[:2]
    assert back.step == shape[1] * (1 if len(shape) == 2 else 3)
    assert back.is_bigendian == 0
    assert bytes(back.data) == pixels.tobytes()


def test_image_rejects_other_layouts():
    with pytest.raises(XirvioError, match='expected uint8'):
        m.image(TYPES, 0, 'cam', np.zeros((4, 5), np.uint16))
    with pytest.raises(XirvioError, match='expected uint8'):
        m.image(TYPES, 0, 'cam', np.zeros((4, 5, 4), np.uint8))


def test_camera_info_is_rectified_monocular():
    proj = np.array([[700.0, 0, 300, -380.0], [0, 710.0, 150, 2.0], [0, 0, 1, 0.004]])
    back = _roundtrip(m.camera_info(TYPES, 7, 'cam', (375, 1242), proj), ts.CAMERA_INFO)
    assert (back.height, back.width) == (375, 1242)
    np.testing.assert_array_equal(back.k.reshape(3, 3), proj[:, :3])
    np.testing.assert_array_equal(back.p.reshape(3, 4)[:, :3], proj[:, :3])
    np.testing.assert_array_equal(back.p.reshape(3, 4)[:, 3], 0.0)
    np.testing.assert_array_equal(back.r.reshape(3, 3), np.eye(3))
    assert back.distortion_model == 'plumb_bob' and not np.any(back.d)


def test_imu_roundtrip_with_and_without_orientation():
    sample = [0.1, -0.2, 9.8, 0.01, -0.02, 0.3]
    rot = so3_exp([0.1, -0.2, 1.5])
    back = _roundtrip(m.imu(TYPES, 9, 'imu_link', sample, quat_xyzw_from_matrix(rot)), ts.IMU)
    got = [back.linear_acceleration.x, back.linear_acceleration.y, back.linear_acceleration.z]
    got += [back.angular_velocity.x, back.angular_velocity.y, back.angular_velocity.z]
    assert got == sample
    q = back.orientation
    np.testing.assert_allclose(matrix_from_quat_xyzw([q.x, q.y, q.z, q.w]), rot, atol=1e-12)
    std = m.ImuStd()
    assert back.orientation_covariance[8] == pytest.approx(std.orientation_rad[2] ** 2)
    assert back.linear_acceleration_covariance[4] == pytest.approx(std.accel_m_s2**2)
    no_ori = _roundtrip(m.imu(TYPES, 9, 'imu_link', sample, None), ts.IMU)
    assert no_ori.orientation_covariance[0] == -1.0


def test_odometry_and_twist_roundtrip():
    xi = np.array([1.2, 0.1, -0.05, 0.01, 0.02, 0.3])
    prev = make_pose(so3_exp([0, 0, 0.4]), [3.0, 1.0, 0.0])
    curr = prev @ se3_exp(xi * 0.1)
    twist = m.body_twist(prev, curr, 0.1)
    np.testing.assert_allclose(twist, xi, atol=1e-12)
    back = _roundtrip(m.odometry(TYPES, 11, 'odom', 'base_link', curr, twist), ts.ODOMETRY)
    assert back.header.frame_id == 'odom' and back.child_frame_id == 'base_link'
    np.testing.assert_allclose(matrix_from_pose(back.pose.pose), curr, atol=1e-12)
    lin = back.twist.twist.linear
    assert [lin.x, lin.y, lin.z] == list(twist[:3])
    assert not np.any(back.pose.covariance) and not np.any(back.twist.covariance)
    with pytest.raises(XirvioError, match='positive'):
        m.body_twist(prev, curr, 0.0)


def test_tf_and_vector3_roundtrip():
    pose = make_pose(so3_exp([0.3, -0.1, 0.2]), [1.0, -0.3, 0.7])
    msg = m.tf_message(TYPES, [m.transform(TYPES, 3, 'base_link', 'cam', pose)])
    back = _roundtrip(msg, ts.TF_MESSAGE)
    (tf,) = back.transforms
    assert tf.header.frame_id == 'base_link' and tf.child_frame_id == 'cam'
    np.testing.assert_allclose(matrix_from_transform(tf.transform), pose, atol=1e-12)
    vec = _roundtrip(m.vector3_stamped(TYPES, 4, 'base_link', [0.5, 1.0, 1.5]), ts.VECTOR3_STAMPED)
    assert [vec.vector.x, vec.vector.y, vec.vector.z] == [0.5, 1.0, 1.5]


def test_estimate_odometry_roundtrip():
    est = _estimate()
    back = _roundtrip(m.odometry_msg(TYPES, est, 'odom', 'base_link'), ts.ODOMETRY)
    assert stamp_ns(back.header) == T_NS
    assert back.header.frame_id == 'odom' and back.child_frame_id == 'base_link'
    np.testing.assert_allclose(matrix_from_pose(back.pose.pose), est.pose, atol=1e-12)
    np.testing.assert_array_equal(back.pose.covariance.reshape(6, 6), est.pose_cov)
    np.testing.assert_array_equal(back.twist.covariance.reshape(6, 6), est.twist_cov)
    lin, ang = back.twist.twist.linear, back.twist.twist.angular
    assert [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z] == list(est.twist)


def test_estimate_covariances_are_copies():
    est = _estimate()
    msg = m.odometry_msg(TYPES, est, 'odom', 'base_link')
    est.pose_cov[0, 0] = est.twist_cov[0, 0] = -1.0  # the runtime's arrays, changed later
    assert msg.pose.covariance[0] > 0 and msg.twist.covariance[0] > 0


def test_estimate_weights_and_transform_roundtrip():
    est = _estimate()
    w = _roundtrip(m.weights_msg(TYPES, est, 'base_link'), ts.VECTOR3_STAMPED)
    assert (w.vector.x, w.vector.y, w.vector.z) == (0.4, 1.2, 1.0)
    assert stamp_ns(w.header) == T_NS
    tf = _roundtrip(
        m.tf_message(TYPES, [m.transform_msg(TYPES, est, 'odom', 'base_link')]), ts.TF_MESSAGE
    )
    (t,) = tf.transforms
    np.testing.assert_allclose(matrix_from_transform(t.transform), est.pose, atol=1e-12)
    assert t.header.frame_id == 'odom' and t.child_frame_id == 'base_link'
    assert stamp_ns(t.header) == T_NS


class _Plain:
    """A message class that takes its fields by keyword, as rclpy's do."""

    def __init__(self, **fields):
        self.__dict__.update(fields)


def _plain_types() -> m.MessageTypes:
    names = [f.name for f in dataclasses.fields(m.MessageTypes)]
    return m.MessageTypes(**{n: type(n, (_Plain,), {}) for n in names})


def _fields(msg):
    """Return a message as nested plain values (rosbags dataclasses and _Plain alike)."""
    if isinstance(msg, _Plain):
        return {k: _fields(v) for k, v in vars(msg).items()}
    if dataclasses.is_dataclass(msg):
        names = [f.name for f in dataclasses.fields(msg) if f.name != '__msgtype__']
        return {n: _fields(getattr(msg, n)) for n in names}
    if isinstance(msg, list):
        return [_fields(v) for v in msg]
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    return msg


def test_the_same_builders_fill_other_message_classes():
    est = _estimate()
    plain = _plain_types()
    for build in (
        lambda t: m.odometry_msg(t, est, 'odom', 'base_link'),
        lambda t: m.weights_msg(t, est, 'base_link'),
        lambda t: m.transform_msg(t, est, 'odom', 'base_link'),
        lambda t: m.imu(t, 9, 'imu_link', [1, 2, 3, 4, 5, 6], None),
        lambda t: m.camera_info(t, 7, 'cam', (2, 3), np.arange(12.0)),
        lambda t: m.image(t, 5, 'cam', np.zeros((2, 3), np.uint8)),
    ):
        assert _fields(build(plain)) == _fields(build(TYPES))
    assert type(m.odometry_msg(plain, est, 'odom', 'base_link')) is plain.Odometry


#: sha256 of the CDR bytes that the builders wrote before they were merged (kitti2bag's in
#: bag/messages.py, the node's in runtime/ros_messages.py). The inputs are exact numbers, so
#: the bytes do not depend on the machine's floating-point library.
GOLDEN = {
    'odometry_msg': '52a879a9267e4e04925a1c1d5b6144de16e84623637444e353d8c050aaf7c276',
    'weights_msg': '13dca88d0f7dbeec3033e6ee225fa5b375698b9e4135f4c7c9939bf39e501848',
    'transform_msg': '658773341a34c8f7481ad996632c995e89fb977f0fc368819d89db6bfb832958',
    'image_rgb8': '9ba205def95e71af11cf19a12eef0c05afc93a4bb2a0738b48746e3173a1dd46',
    'image_mono8': '85ceaecf89cdf9763a215dde1226a59d239192fa47f0a0089ec1a028ae8caf18',
    'camera_info': '9214100bcf23c81401de30b18eca1c023496a3600e0325984bf7ed94a824c344',
    'imu': '8e76ba38e5e1fd03d1a7535996de57624d0c756868bac753721893af0e5c646f',
    'imu_no_orientation': '6093af5b8ae8d2261a14c5d3c647ce9dd948bf4c953c795e8f18a5e3521e1ba0',
    'odometry_truth': 'ced10154e2b631bcc776f9a7ec455ce1aad443d0296274fb9c70d5d55c3f5082',
    'odometry_cov': 'b0a4949cef9959a51465e987eb850166f2b7c88e488611a5ae19821305300df1',
    'tf_static': 'c19851a25658be5e3443a8a3dca2b55d40912aec31bf348c9e746583dd29f4b4',
    'vector3_stamped': 'cced8a668e0c888d5c9fe3cc1952f3a587bbf12ece488932bbbe34ddbca0bd22',
}


def _golden_messages():
    cov = np.arange(36, dtype=np.float64).reshape(6, 6) - 17.0
    est = _estimate(make_pose(np.diag([1.0, -1.0, -1.0]), [4.0, -1.0, 0.5]), cov)
    pose = make_pose([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], [1.0, -0.3, 0.7])
    proj = np.array([[700.0, 0, 300, -380.0], [0, 710.0, 150, 2.0], [0, 0, 1, 0.004]])
    sample = [0.1, -0.2, 9.8, 0.01, -0.02, 0.3]
    rgb = (np.arange(60) % 256).astype(np.uint8).reshape(4, 5, 3)
    quat = quat_xyzw_from_matrix(pose[:3, :3])
    transforms = [
        m.transform(TYPES, T_NS, 'base_link', 'cam', pose),
        m.transform(TYPES, T_NS, 'base_link', 'imu_link', np.eye(4)),
    ]
    return {
        'odometry_msg': (m.odometry_msg(TYPES, est, 'odom', 'base_link'), ts.ODOMETRY),
        'weights_msg': (m.weights_msg(TYPES, est, 'base_link'), ts.VECTOR3_STAMPED),
        'transform_msg': (
            m.tf_message(TYPES, [m.transform_msg(TYPES, est, 'odom', 'base_link')]),
            ts.TF_MESSAGE,
        ),
        'image_rgb8': (m.image(TYPES, T_NS, 'cam', rgb), ts.IMAGE),
        'image_mono8': (m.image(TYPES, T_NS, 'cam', rgb[..., 0].copy()), ts.IMAGE),
        'camera_info': (m.camera_info(TYPES, T_NS, 'cam', (375, 1242), proj), ts.CAMERA_INFO),
        'imu': (m.imu(TYPES, T_NS, 'imu_link', sample, [0.0, 0.0, 0.6, 0.8]), ts.IMU),
        'imu_no_orientation': (m.imu(TYPES, T_NS, 'imu_link', sample, None), ts.IMU),
        'odometry_truth': (
            m.odometry(TYPES, T_NS, 'odom', 'base_link', pose, est.twist, quat_xyzw=quat),
            ts.ODOMETRY,
        ),
        'odometry_cov': (
            m.odometry(
                TYPES, T_NS, 'odom', 'base_link', pose, est.twist, est.pose_cov, est.twist_cov
            ),
            ts.ODOMETRY,
        ),
        'tf_static': (m.tf_message(TYPES, transforms), ts.TF_MESSAGE),
        'vector3_stamped': (
            m.vector3_stamped(TYPES, T_NS, 'base_link', [0.5, 1.0, 1.5]),
            ts.VECTOR3_STAMPED,
        ),
    }


def test_bytes_are_those_of_the_builders_before_the_merge():
    got = {
        name: hashlib.sha256(bytes(ts.serialize(msg, msgtype))).hexdigest()
        for name, (msg, msgtype) in _golden_messages().items()
    }
    assert got == GOLDEN
