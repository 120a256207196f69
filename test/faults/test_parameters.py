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
Fault class: parameters (issue 34, item 7). Set to every wrong type, many times, while loading.

Every parameter of ``vio_node`` set to a value of another type, out of its range or read-only
is refused with a reason and leaves the value and the runtime as they were; a thousand quick
sets end at the last value; a set sent while the model loads is answered once it has loaded,
and applied. The node runs in this process for the first (no DDS), and over DDS for the last.
"""

import math
import time

import pytest


rclpy = pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')

from rclpy.parameter import Parameter  # noqa: E402, I100


IDENTITY = '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]'


@pytest.fixture(scope='module')
def node(tiny_model):
    """Return a ``VioNode`` of the tiny model in this process (rclpy's default context)."""
    from xirvio_ros.ros.node import VioNode

    args = ['--ros-args', '-p', f'model_path:={tiny_model}', '-p', f'extrinsic:={IDENTITY}']
    rclpy.init(args=args)
    made = VioNode()
    yield made
    made.destroy_node()
    rclpy.try_shutdown()


@pytest.mark.parametrize(
    ('name', 'value', 'reason'),
    [
        ('iterations', 'four', 'Wrong parameter type'),
        ('iterations', 2.5, 'Wrong parameter type'),
        ('iterations', True, 'Wrong parameter type'),
        ('iterations', [1, 2], 'Wrong parameter type'),
        ('iterations', -1, 'out of range'),
        ('iterations', 65, 'out of range'),
        ('mc_samples', 0, 'out of range'),
        ('mc_samples', 'one', 'Wrong parameter type'),
        ('adaptive_iterations', 1, 'Wrong parameter type'),
        ('adaptive_threshold', math.nan, 'out of range'),
        ('adaptive_threshold', math.inf, 'out of range'),
        ('adaptive_patience', 0, 'out of range'),
        ('max_imu_gap', -1.0, 'out of range'),
        ('max_imu_gap', math.nan, 'out of range'),
        ('publish_tf', 'yes', 'Wrong parameter type'),
        ('model_path', '/tmp/other.ts', 'read-only'),
        ('device', 'cuda', 'read-only'),
        ('extrinsic', [1.0, 2.0], 'read-only'),
        ('seed', 3, 'read-only'),
    ],
)
def test_a_wrong_value_of_any_type_is_refused_and_changes_nothing(node, name, value, reason):
    before = node.get_parameter(name).value
    iterations = node._runtime.estimator.iterations
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and reason in result.reason, result.reason
    after = node.get_parameter(name).value
    assert after == before or (isinstance(before, float) and math.isnan(before))
    assert node._runtime.estimator.iterations == iterations


def test_a_batch_with_one_wrong_value_changes_none_of_them(node):
    before = node.get_parameter('iterations').value
    params = [Parameter('iterations', value=3), Parameter('mc_samples', value=0)]
    results = node.set_parameters_atomically(params)
    assert not results.successful
    assert node.get_parameter('iterations').value == before


def test_a_thousand_quick_sets_end_at_the_last_value(node):
    for i in range(1000):
        assert node.set_parameters([Parameter('iterations', value=1 + i % 8)])[0].successful
    assert node.get_parameter('iterations').value == 8
    assert node._runtime.estimator.iterations == 8
    assert node.set_parameters([Parameter('iterations', value=0)])[0].successful  # as trained
    assert node._runtime.estimator.iterations == node._runtime.engine.iterations_trained


@pytest.mark.slow
@pytest.mark.xdist_group('realtime')
def test_parameters_set_while_the_model_loads_are_answered_then_applied(live_model, live_bag):
    from faultkit import set_parameter
    import live_ros
    from xirvio_ros.bag.reader import bag_custom_data
    from xirvio_ros.ros.recorder import Recorder

    extrinsic = bag_custom_data(live_bag)['xirvio.extrinsic']
    node = live_ros.start(live_ros.node_command(live_model, extrinsic))
    try:
        began = time.monotonic()
        ok, reason = set_parameter('iterations', 2)  # sent while torch and the model load
        assert ok, reason
        ok, reason = set_parameter('iterations', 'two')
        assert not ok and 'type' in reason.lower(), reason
        ok, reason = set_parameter('no_such_parameter', 1)
        assert not ok, reason
        assert time.monotonic() - began < 60
        with Recorder(live_ros.OUTPUTS) as rec:
            live_ros.wait_matched(rec, '/diagnostics')
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and not rec.decoded('/diagnostics'):
                time.sleep(0.1)
            values = {kv.key: kv.value for kv in rec.decoded('/diagnostics')[-1].status[0].values}
    finally:
        status, out, _ = live_ros.stop(node)
    assert status == 0 and 'Traceback' not in out, out
    assert values['iterations'] == '2'
