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

"""The node's pure functions: message building (CDR round trip), parameters, diagnostics."""

import dataclasses

import numpy as np
import pytest
from xirvio_ros.geometry import make_pose, matrix_from_quat_xyzw, so3_exp
from xirvio_ros.messages import build as m
from xirvio_ros.messages.estimate import (
    diagnostics_summary,
    odometry_msg,
    rosbags_types,
    transform_msg,
    validate_parameter,
    weights_msg,
)
from xirvio_ros.runtime.estimator import Estimate
from xirvio_ros.runtime.worker import RuntimeStats


T_NS = 1_317_042_146_070_920_448


def _estimate() -> Estimate:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(6, 6))
    return Estimate(
        t_ns=T_NS,
        pose=make_pose(so3_exp([0.1, -0.2, 0.3]), [4.0, -1.0, 0.5]),
        pose_cov=a @ a.T,
        twist=np.array([5.0, 0.1, 0.0, 0.0, 0.01, 0.2]),
        twist_cov=np.eye(6) * 0.01,
        weights=np.array([0.4, 1.2, 1.0]),
        selected=3,
        scores=np.zeros(8),
        degraded=False,
        rel_cam=np.zeros(6),
    )


def _cdr(msg, msgtype):
    return m.deserialize(bytes(m.serialize(msg, msgtype)), msgtype)


def test_odometry_roundtrip():
    est = _estimate()
    back = _cdr(odometry_msg(rosbags_types(), est, 'odom', 'base_link'), m.ODOMETRY)
    assert m.stamp_ns(back.header) == T_NS
    assert back.header.frame_id == 'odom' and back.child_frame_id == 'base_link'
    np.testing.assert_allclose(m.matrix_from_pose(back.pose.pose), est.pose, atol=1e-12)
    np.testing.assert_array_equal(back.pose.covariance.reshape(6, 6), est.pose_cov)
    np.testing.assert_array_equal(back.twist.covariance.reshape(6, 6), est.twist_cov)
    lin, ang = back.twist.twist.linear, back.twist.twist.angular
    assert [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z] == list(est.twist)


def test_weights_and_transform_roundtrip():
    est = _estimate()
    w = _cdr(weights_msg(rosbags_types(), est, 'base_link'), m.VECTOR3_STAMPED)
    assert (w.vector.x, w.vector.y, w.vector.z) == (0.4, 1.2, 1.0)
    assert m.stamp_ns(w.header) == T_NS
    tf = _cdr(
        m.tf_message([transform_msg(rosbags_types(), est, 'odom', 'base_link')]), m.TF_MESSAGE
    )
    (t,) = tf.transforms
    q = t.transform.rotation
    np.testing.assert_allclose(
        matrix_from_quat_xyzw([q.x, q.y, q.z, q.w]), est.pose[:3, :3], atol=1e-12
    )
    assert t.header.frame_id == 'odom' and t.child_frame_id == 'base_link'


@pytest.mark.parametrize(
    ('name', 'value', 'ok'),
    [
        ('iterations', 4, True), ('iterations', 0, False), ('iterations', 65, False),
        ('iterations', 2.5, False), ('iterations', True, False), ('mc_samples', 8, True),
        ('mc_samples', -1, False), ('device', 'cuda', True), ('device', 'tpu', False),
        ('max_imu_gap', 0.05, True), ('max_imu_gap', 0.0, False),
        ('extrinsic', [0.0], True), ('extrinsic', [0, 0, 0, 0, 0, 0, 1], True),
        ('extrinsic', [1.0, 2.0], False), ('odom_frame', 'odom', True),
    ],
)  # fmt: skip
def test_parameter_validation(name, value, ok):
    reason = validate_parameter(name, value)
    assert (reason is None) == ok
    if not ok:
        assert name in reason


def _stats(**changes) -> RuntimeStats:
    base = RuntimeStats(
        images=10, imu=100, released=10, processed=10, estimates=7, dropped_frames=0,
        duplicate_images=0, late_images=0, duplicate_imu=0, late_imu=0, invalid_imu=0, resets=0,
        degraded_steps=0, errors=0, image_rate_hz=10.0, estimate_rate_hz=10.0, latency_ms=40.0,
        flow_ms=5.0, infer_ms=30.0, weights=(1.0, 0.9, 1.1), last_error='', iterations=16,
    )  # fmt: skip
    return dataclasses.replace(base, **changes)


def test_diagnostics_ok_and_warnings():
    level, message, values = diagnostics_summary(_stats(), 0.1, 0.1)
    assert level == 'OK' and values['iterations'] == '16' and values['weight flow'] == '1.000'
    level, message, _ = diagnostics_summary(_stats(weights=(0.01, 1.0, 1.0)), 0.1, 0.1)
    assert level == 'WARN' and 'flow' in message
    level, message, _ = diagnostics_summary(_stats(), 0.1, 5.0)
    assert level == 'WARN' and 'no input' in message
    level, message, _ = diagnostics_summary(_stats(), 3.0, 0.1)
    assert level == 'WARN' and 'no estimate' in message


def test_diagnostics_say_what_the_runtime_hides_nothing_of():
    level, message, values = diagnostics_summary(
        _stats(
            nonfinite_estimates=2, late_images=3, skipped_inferences=4, bridged_steps=1,
            frame_interval_s=0.05, trained_frame_interval_s=0.1,
            warnings=('camera frame interval 0.050 s is more than 20% off',),
        ),
        0.1,
        0.1,
    )  # fmt: skip
    assert level == 'WARN'
    assert '2 non-finite estimates' in message and '3 late images' in message
    assert 'camera frame interval 0.050 s' in message
    assert values['skipped inferences'] == '4' and values['bridged steps'] == '1'
    assert values['frame interval [s]'] == '0.050'
    assert values['trained frame interval [s]'] == '0.100'
