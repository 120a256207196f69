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
launch_testing: a converted synthetic bag played into vio_node (runs under colcon test).

The node must publish ``/xirvio/odom`` and ``/xirvio/policy_weights`` with increasing stamps and
finite values, accept ``iterations`` at run time (its diagnostics then report it) and refuse an
invalid value with a reason. Skipped where rclpy or launch_testing is not available.
"""

import math
from pathlib import Path
import tempfile
import time
import unittest

import pytest


rclpy = pytest.importorskip('rclpy', reason='rclpy not available')
launch_testing = pytest.importorskip('launch_testing', reason='launch_testing not available')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402, I100
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
import launch  # noqa: E402
import launch_ros.actions  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402


WORK = Path(tempfile.mkdtemp(prefix='xirvio_launch_'))


def _prepare() -> tuple[Path, Path]:
    """Return a 30-frame synthetic sequence as a bag, and a tiny model trained briefly on it."""
    from xirvio_ros.bag.kitti2bag import convert
    from xirvio_ros.kitti.sources import open_source, select_frames
    from xirvio_ros.learning.export import export_checkpoint
    from xirvio_ros.learning.train.config import TrainConfig
    from xirvio_ros.learning.train.loop import train
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    data = WORK / 'data'
    synthesize(SynthConfig(frames=30, height=64, width=128, seed=8), data, progress=False)
    bag = WORK / 'bag'
    convert(select_frames(open_source(data), None, None), bag, progress=False)
    train(TrainConfig(data=[data], out=WORK / 'run', batch=4, iterations=4, max_steps=2,
                      progress=False, cache_dir=WORK / 'cache'))  # fmt: skip
    model = WORK / 'tiny.ts'
    export_checkpoint(WORK / 'run' / 'ckpt.pt', model)
    return bag, model


@pytest.mark.launch_test
def generate_test_description():
    bag, model = _prepare()
    node = launch_ros.actions.Node(
        package='xirvio_ros',
        executable='vio_node',
        name='xirvio',
        parameters=[{'model_path': str(model), 'use_sim_time': True}],
        remappings=[('image', '/kitti/camera_color_left/image_raw'), ('imu', '/kitti/oxts/imu')],
    )
    play = launch.actions.ExecuteProcess(
        cmd=['ros2', 'bag', 'play', str(bag), '--clock', '--rate', '0.5', '--loop'],
        output='screen',
    )
    ready = launch.actions.TimerAction(period=3.0, actions=[play])
    return launch.LaunchDescription([node, ready, launch_testing.actions.ReadyToTest()])


class TestVioNode(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rclpy.init()
        cls.node = rclpy.create_node('xirvio_probe')

    @classmethod
    def tearDownClass(cls):
        cls.node.destroy_node()
        rclpy.shutdown()

    def _collect(self, msg_type, topic, count, timeout_s=90.0):
        got = []
        sub = self.node.create_subscription(msg_type, topic, got.append, 50)
        deadline = time.time() + timeout_s
        while len(got) < count and time.time() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.1)
        self.node.destroy_subscription(sub)
        return got

    def test_odometry_and_weights_arrive(self):
        odoms = self._collect(Odometry, '/xirvio/odom', 8)
        weights = self._collect(Vector3Stamped, '/xirvio/policy_weights', 8)
        self.assertGreaterEqual(len(odoms), 8)
        self.assertGreaterEqual(len(weights), 8)
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in odoms[:5]]
        self.assertEqual(stamps, sorted(stamps))
        self.assertEqual(len(set(stamps)), len(stamps))
        for m in odoms:
            p = m.pose.pose.position
            self.assertTrue(all(math.isfinite(v) for v in (p.x, p.y, p.z)))
        for w in weights:
            self.assertTrue(
                all(math.isfinite(v) and v > 0 for v in (w.vector.x, w.vector.y, w.vector.z))
            )

    def _set_iterations(self, value):
        client = self.node.create_client(SetParameters, '/xirvio/set_parameters')
        self.assertTrue(client.wait_for_service(timeout_sec=10.0))
        param = Parameter(
            name='iterations',
            value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value),
        )
        future = client.call_async(SetParameters.Request(parameters=[param]))
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        return future.result().results[0]

    def test_iterations_change_at_run_time(self):
        self.assertTrue(self._set_iterations(2).successful)
        deadline = time.time() + 30.0
        reported = None
        while time.time() < deadline and reported != '2':
            for array in self._collect(DiagnosticArray, '/diagnostics', 1, timeout_s=5.0):
                for status in array.status:
                    for kv in status.values:
                        if kv.key == 'iterations':
                            reported = kv.value
        self.assertEqual(reported, '2')
        refused = self._set_iterations(1000)
        self.assertFalse(refused.successful)
        self.assertTrue(refused.reason)
