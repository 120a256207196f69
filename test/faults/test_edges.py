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
Fault classes: numbers at the edges, frames and time (issue 34, item 7).

IMU values at float32's largest, subnormal or at the limits; TF that loops; one sample or one
image stamped an hour ahead. A value beyond a limit is dropped and counted; a value inside is
used; no loop in TF hangs the lookup.
"""

import numpy as np
import pytest
from xirvio_ros.runtime.extrinsic import chain
from xirvio_ros.runtime.sync import MAX_ACCEL_MPS2, MAX_GYRO_RPS, Synchronizer


F32_MAX = float(np.finfo(np.float32).max)


@pytest.mark.parametrize(
    ('sample', 'valid'),
    [
        ([F32_MAX, 0, 0, 0, 0, 0], False),
        ([0, 0, 0, 0, 0, -F32_MAX], False),
        ([MAX_ACCEL_MPS2, 0, 0, MAX_GYRO_RPS, 0, 0], True),
        ([np.nextafter(MAX_ACCEL_MPS2, np.inf), 0, 0, 0, 0, 0], False),
        ([5e-324, -5e-324, 0, 0, 0, 0], True),
        ([-0.0, -0.0, 9.81, -0.0, 0.0, 0.0], True),
    ],
    ids=['f32_max_accel', 'f32_min_gyro', 'at_the_limits', 'just_beyond', 'subnormal', 'neg_zero'],
)
def test_imu_values_at_the_edges_are_used_or_dropped_and_counted(sample, valid):
    sync = Synchronizer()
    sync.add_imu(1_000, np.array(sample, dtype=np.float64))
    assert sync.stats.invalid_imu == (0 if valid else 1)
    assert sync.buffered_imu == (1 if valid else 0)


def _pose(x: float) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = x
    return t


@pytest.mark.parametrize(
    'transforms',
    [
        {('a', 'b'): _pose(1), ('b', 'a'): _pose(-1)},
        {('a', 'b'): _pose(1), ('b', 'c'): _pose(1), ('c', 'a'): _pose(-2)},
        {('a', 'a'): _pose(5), ('a', 'b'): _pose(1)},
    ],
    ids=['two_way', 'triangle', 'self_loop'],
)
def test_tf_with_loops_resolves_without_hanging(transforms):
    found = chain(transforms, 'a', 'b')
    assert found is not None and found[0, 3] == pytest.approx(1.0)
    assert chain(transforms, 'a', 'nowhere') is None


def test_a_frame_id_that_is_empty_or_has_spaces_is_just_a_name():
    transforms = {('base_link', ''): _pose(1), ('', 'cam era '): _pose(2)}
    assert chain(transforms, 'base_link', 'cam era ')[0, 3] == pytest.approx(3.0)


GRAVITY = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0])
HOUR_NS = 3_600_000_000_000


def test_one_imu_sample_stamped_an_hour_ahead_does_not_reset():
    sync = Synchronizer()
    for i in range(20):
        sync.add_imu(i * 10_000_000, GRAVITY)
    sync.add_imu(HOUR_NS, GRAVITY)
    for i in range(20, 40):
        sync.add_imu(i * 10_000_000, GRAVITY)
    assert sync.stats.resets == 0 and sync.stats.ahead_imu == 1
    assert sync.buffered_imu <= 40 and sync.stats.duplicate_imu == 0


def test_a_stream_that_really_jumps_ahead_is_taken_whole():
    sync = Synchronizer()
    image = np.zeros((2, 2, 3), dtype=np.uint8)
    for i in range(5):
        sync.add_imu(i * 10_000_000, GRAVITY)
        sync.add_image(i * 10_000_000, image)
    for i in range(5):  # both streams paused for an hour, then go on
        sync.add_imu(HOUR_NS + i * 10_000_000, GRAVITY)
        sync.add_image(HOUR_NS + i * 10_000_000, image)
    released = [f.t_ns for f in sync.ready(flush=True)]
    assert HOUR_NS in released and HOUR_NS + 40_000_000 in released
    assert sync.stats.ahead_imu == sync.stats.ahead_images == sync.stats.resets == 0


def test_one_image_stamped_an_hour_ahead_does_not_reset():
    sync = Synchronizer()
    image = np.zeros((2, 2, 3), dtype=np.uint8)
    for i in range(5):
        sync.add_image(i * 100_000_000, image)
    sync.add_image(HOUR_NS, image)
    sync.add_image(5 * 100_000_000, image)
    assert sync.stats.resets == 0 and sync.stats.ahead_images == 1


@pytest.mark.parametrize(
    ('value', 'refused'),
    [('', True), ('   ', True), (' odom', True), ('/odom', True), ('odom frame', False)],
    ids=['empty', 'spaces', 'leading_space', 'leading_slash', 'inner_space'],
)
def test_a_frame_parameter_that_is_empty_or_has_spaces_is_refused_with_the_reason(value, refused):
    from xirvio_ros.core.options import frame_reason

    reason = frame_reason('odom_frame', value)
    assert (reason is not None) == refused
    if refused:
        assert 'odom_frame' in reason and len(reason) < 200


@pytest.mark.parametrize('t_ns', [0, 2**63 - 1], ids=['zero', 'int64_max'])
def test_imu_stamps_at_the_ends_of_int64_are_taken_without_overflow(t_ns):
    sync = Synchronizer()
    sync.add_imu(t_ns, GRAVITY)
    sync.add_image(t_ns, np.zeros((2, 2, 3), dtype=np.uint8))
    (item,) = sync.ready()
    assert item.t_ns == t_ns and item.imu_t_ns.tolist() == [t_ns] and not item.imu_missing
