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

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from xirvio_ros.core import geometry as g
from xirvio_ros.core.errors import XirvioError


unit = st.tuples(*[st.floats(-1, 1) for _ in range(3)]).filter(lambda v: np.linalg.norm(v) > 1e-3)
angle = st.floats(0.0, np.pi)
near_pi = st.floats(np.pi - 1e-6, np.pi)
trans = st.tuples(*[st.floats(-100, 100) for _ in range(3)])


def rotvec(axis, theta):
    a = np.asarray(axis, dtype=float)
    return a / np.linalg.norm(a) * theta


def same_rotation_vector(a, b):
    """Rotation vectors equal, allowing the sign flip of the axis at exactly pi."""
    if np.allclose(a, b, atol=1e-7):
        return True
    return abs(np.linalg.norm(a) - np.pi) < 1e-6 and np.allclose(a, -b, atol=1e-6)


@given(unit, angle)
def test_so3_exp_log_round_trip(axis, theta):
    w = rotvec(axis, theta)
    assert same_rotation_vector(g.so3_log(g.so3_exp(w)), w)


@given(unit, near_pi)
def test_so3_log_accurate_near_pi(axis, theta):
    w = rotvec(axis, theta)
    rot = g.so3_exp(w)
    assert np.allclose(g.so3_exp(g.so3_log(rot)), rot, atol=1e-9)
    assert abs(np.linalg.norm(g.so3_log(rot)) - theta) < 1e-7


def test_so3_exp_is_a_rotation_and_small_angles():
    for w in ([0, 0, 0], [1e-9, 0, 0], [0.3, -0.2, 0.1]):
        rot = g.so3_exp(w)
        assert np.allclose(rot @ rot.T, np.eye(3))
        assert np.isclose(np.linalg.det(rot), 1.0)
        assert np.allclose(g.so3_log(rot), w, atol=1e-12)


def test_so3_exp_known_value():
    rot = g.so3_exp([0, 0, np.pi / 2])
    assert np.allclose(rot @ [1, 0, 0], [0, 1, 0])


@settings(max_examples=50)
@given(unit, angle, trans)
def test_se3_exp_log_round_trip(axis, theta, t):
    xi = np.concatenate([t, rotvec(axis, min(theta, np.pi - 1e-3))])
    assert np.allclose(g.se3_log(g.se3_exp(xi)), xi, atol=1e-6)


@given(unit, angle, trans)
def test_pose6_round_trip_and_inverse(axis, theta, t):
    pose = g.matrix_from_pose6(np.concatenate([t, rotvec(axis, theta)]))
    assert np.allclose(g.matrix_from_pose6(g.pose6_from_matrix(pose)), pose, atol=1e-9)
    assert np.allclose(g.se3_compose(pose, g.se3_inverse(pose)), np.eye(4), atol=1e-9)


@given(unit, angle, trans)
def test_vsvio_conversion_round_trip(axis, theta, t):
    pose6 = np.concatenate([t, rotvec(axis, theta)])
    back = g.pose6_from_vsvio6(g.vsvio6_from_pose6(pose6))
    assert np.allclose(g.matrix_from_pose6(back), g.matrix_from_pose6(pose6), atol=1e-8)


def test_vsvio_layout_and_zyx_order():
    euler = np.array([0.1, -0.2, 0.3])
    rot = g.matrix_from_euler_zyx(euler)
    rz = g.so3_exp([0, 0, 0.3])
    ry = g.so3_exp([0, -0.2, 0])
    rx = g.so3_exp([0.1, 0, 0])
    assert np.allclose(rot, rz @ ry @ rx)
    vs = g.vsvio6_from_pose6(np.concatenate([[1, 2, 3], g.so3_log(rot)]))
    assert np.allclose(vs, [0.1, -0.2, 0.3, 1, 2, 3])


def test_euler_gimbal_lock_reconstructs_matrix():
    rot = g.matrix_from_euler_zyx([0.4, np.pi / 2, -0.3])
    assert np.allclose(g.matrix_from_euler_zyx(g.euler_zyx_from_matrix(rot)), rot, atol=1e-9)


@given(unit, angle)
def test_quaternion_round_trip(axis, theta):
    rot = g.so3_exp(rotvec(axis, theta))
    q = g.quat_xyzw_from_matrix(rot)
    assert q[3] >= 0 and np.isclose(np.linalg.norm(q), 1)
    assert np.allclose(g.matrix_from_quat_xyzw(q), rot, atol=1e-9)


def test_relative_and_accumulate_are_inverse():
    rng = np.random.default_rng(0)
    poses = g.matrix_from_pose6(rng.normal(size=(6, 6)))
    rel = g.relative_poses(poses)
    assert np.allclose(rel[0], np.linalg.inv(poses[0]) @ poses[1])
    assert np.allclose(g.accumulate_relative(rel, poses[0]), poses)


def test_kitti_row_round_trip_and_batch_shapes():
    poses = g.matrix_from_pose6(np.random.default_rng(1).normal(size=(2, 3, 6)))
    rows = g.kitti_row_from_matrix(poses)
    assert rows.shape == (2, 3, 12)
    assert np.allclose(g.matrix_from_kitti_row(rows), poses)


def test_pose_from_xyz_quat_xyzw_normalises_and_checks():
    np.testing.assert_allclose(
        g.pose_from_xyz_quat_xyzw([1, 2, 3, 0, 0, 0, 1.0005]), g.make_pose(np.eye(3), [1, 2, 3])
    )
    rot = g.so3_exp([0.3, -0.2, 0.1])
    pose = g.pose_from_xyz_quat_xyzw([0.5, 0, 0, *(0.9995 * g.quat_xyzw_from_matrix(rot))])
    np.testing.assert_allclose(pose, g.make_pose(rot, [0.5, 0, 0]), atol=1e-12)
    with pytest.raises(XirvioError, match='pose: a pose is x y z qx qy qz qw'):
        g.pose_from_xyz_quat_xyzw([0, 0, 0, 1])
    for bad in ([0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 2], [0, 0, 0, float('nan'), 0, 0, 1]):
        with pytest.raises(XirvioError, match='expected a unit quaternion'):
            g.pose_from_xyz_quat_xyzw(bad)
    with pytest.raises(XirvioError, match='translation .* expected finite metres'):
        g.pose_from_xyz_quat_xyzw([0, 0, float('nan'), 0, 0, 0, 1])


def test_one_quaternion_rule_for_every_pose_input():
    """TF, the CLI's pose options and the node's pose parameters refuse the same quaternions."""
    from xirvio_ros.core.options import pose_option, pose_parameter

    near, far = [0, 0, 0, 0, 0, 0, 1 + 0.9 * g.QUAT_NORM_TOLERANCE], [0, 0, 0, 0, 0, 0, 1.01]
    for read in (
        lambda v: g.rigid_pose(v[:3], v[3:]),
        lambda v: pose_option(v, '--extrinsic'),
        lambda v: pose_parameter('extrinsic', v),
    ):
        np.testing.assert_allclose(read(near), np.eye(4))
        with pytest.raises(XirvioError, match='expected a unit quaternion'):
            read(far)
