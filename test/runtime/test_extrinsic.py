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

"""The extrinsic resolver: parameters, lookups, waiting, the warning, chains of transforms."""

import numpy as np
from xirvio_ros.core.geometry import make_pose, se3_inverse, so3_exp
from xirvio_ros.runtime.extrinsic import chain, ExtrinsicResolver, static_lookup


T_BASE_CAM = make_pose(so3_exp([-1.2, 0.0, -1.57]), [1.5, 0.0, 1.2])
T_BASE_IMU = make_pose(so3_exp([0.0, 0.0, 0.3]), [0.0, 0.5, 0.9])
T_CAM_LENS = make_pose(so3_exp([0.01, 0.02, 0.0]), [0.0, 0.0, 0.05])


class Tf:
    """A lookup whose transforms arrive later; counts what it was asked."""

    def __init__(self):
        self.transforms = {}
        self.asked = []

    def __call__(self, parent, child):
        self.asked.append((parent, child))
        return static_lookup(self.transforms)(parent, child)


def test_chain_both_ways_and_through_frames():
    tfs = {('base_link', 'cam'): T_BASE_CAM, ('cam', 'lens'): T_CAM_LENS}
    np.testing.assert_allclose(chain(tfs, 'base_link', 'lens'), T_BASE_CAM @ T_CAM_LENS)
    np.testing.assert_allclose(
        chain(tfs, 'lens', 'base_link'), se3_inverse(T_BASE_CAM @ T_CAM_LENS), atol=1e-12
    )
    np.testing.assert_array_equal(chain(tfs, 'cam', 'cam'), np.eye(4))
    assert chain(tfs, 'base_link', 'imu_link') is None
    assert static_lookup(tfs)('base_link', 'imu_link') is None


def test_parameters_win_over_lookups():
    tf = Tf()
    tf.transforms = {('base_link', 'cam'): np.eye(4), ('base_link', 'imu'): np.eye(4)}
    r = ExtrinsicResolver('base_link', T_BASE_CAM, T_BASE_IMU)
    assert r.resolve(tf, 'cam', 'imu', 0.0) and tf.asked == []
    np.testing.assert_array_equal(r.t_base_cam, T_BASE_CAM)
    np.testing.assert_array_equal(r.r_base_imu, T_BASE_IMU[:3, :3])
    assert (r.camera_source, r.imu_source) == ('parameter', 'imu_extrinsic parameter')
    assert r.held_back == 0 and r.missing() == [] and r.waiting_for() == []


def test_waiting_then_resolving():
    tf = Tf()
    r = ExtrinsicResolver('base_link', t_base_cam=T_BASE_CAM)
    assert not r.resolve(tf, 'cam', None, 0.0)  # no IMU message yet: nothing to look up
    assert tf.asked == [] and r.waiting_for() == ['IMU'] and r.imu_source == 'waiting for TF'
    assert not r.resolve(tf, 'cam', 'imu', 0.1)
    tf.transforms[('base_link', 'imu')] = T_BASE_IMU
    assert r.resolve(tf, 'cam', 'imu', 0.2)
    assert r.resolved_now == ('IMU',) and r.held_back == 2
    np.testing.assert_allclose(r.r_base_imu, T_BASE_IMU[:3, :3])
    assert r.imu_source == 'TF base_link -> imu' and r.camera_source == 'parameter'
    assert r.resolve(tf, 'cam', 'imu', 0.3) and r.resolved_now == ()  # stays resolved


def test_camera_from_lookup_and_imu_as_received():
    tf = Tf()
    tf.transforms[('cam', 'base_link')] = se3_inverse(T_BASE_CAM)  # published the other way
    r = ExtrinsicResolver('base_link', imu_from_lookup=False)
    assert r.imu_source == 'as received (taken as x forward, y left, z up)'
    assert r.resolve(tf, 'cam', None, 0.0) and r.resolved_now == ('camera',)
    np.testing.assert_allclose(r.t_base_cam, T_BASE_CAM, atol=1e-12)
    assert r.r_base_imu is None and r.camera_source == 'TF base_link -> cam'


def test_missing_frames_are_named():
    r = ExtrinsicResolver('base_link')
    assert r.missing() == ['the camera frame', 'the IMU frame']
    r.resolve(Tf(), 'cam', None, 0.0)
    assert r.missing() == ['cam', 'the IMU frame']
    r.resolve(Tf(), 'cam', 'imu', 0.0)
    assert r.missing() == ['cam', 'imu'] and r.waiting_for() == ['camera', 'IMU']


def test_the_warning_once_after_the_delay():
    r = ExtrinsicResolver('base_link', warn_after_s=5.0)
    assert r.wait_warning(100.0) is None  # not waiting yet
    for now_s in (10.0, 12.0, 15.0):
        assert not r.resolve(Tf(), 'cam', 'imu', now_s)
        assert r.wait_warning(now_s) is None  # 5 s not yet over
    assert not r.resolve(Tf(), 'cam', 'imu', 15.5)
    assert r.waited_s(15.5) == 5.5
    assert r.wait_warning(15.5) == (
        'no TF base_link -> cam, imu after 6 s: 4 images held back; publish it, or pass '
        '-p "extrinsic:=[x, y, z, qx, qy, qz, qw]" and -p "imu_extrinsic:=[x, y, z, qx, qy, '
        'qz, qw]"'
    )
    assert r.wait_warning(30.0) is None  # once


def test_no_warning_once_resolved():
    tf = Tf()
    r = ExtrinsicResolver('base_link', warn_after_s=1.0, imu_from_lookup=False)
    assert not r.resolve(tf, 'cam', None, 0.0)
    tf.transforms[('base_link', 'cam')] = T_BASE_CAM
    assert r.resolve(tf, 'cam', None, 0.5)
    assert r.wait_warning(10.0) is None and r.held_back == 1
