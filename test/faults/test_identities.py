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
Fault class: duplicated identities (issue 34, item 7). Two ``vio_node`` with one name.

ROS 2 lets two nodes share a name (only ``ros2 node list`` warns); both then publish on
``/xirvio/odom`` and answer ``/xirvio/set_parameters``. Each of our nodes keeps working and
says so once: "2 nodes are named /xirvio: ...". (Two ``xirvio play`` of one bag:
``test_scale.py``.)
"""

import subprocess
import threading
import time

import pytest


pytestmark = [pytest.mark.slow, pytest.mark.xdist_group('realtime')]


def test_two_nodes_with_one_name_both_work_and_each_says_so(live_bag, live_model):
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    import live_ros
    from xirvio_ros.bag.reader import bag_custom_data
    from xirvio_ros.ros.live import wait_until_settled
    from xirvio_ros.ros.recorder import Recorder

    extrinsic = bag_custom_data(live_bag)['xirvio.extrinsic']
    nodes = [live_ros.start(live_ros.node_command(live_model, extrinsic)) for _ in range(2)]
    outs = []
    try:
        with Recorder(live_ros.OUTPUTS) as rec:
            deadline = time.monotonic() + 60
            while rec.matched_publishers('/xirvio/odom') < 2 and time.monotonic() < deadline:
                time.sleep(0.1)
            assert rec.matched_publishers('/xirvio/odom') == 2
            done = subprocess.run(
                live_ros.play_command(live_bag, '--rate', '2', '--wait-for-subscribers', '3'),
                capture_output=True, text=True, timeout=120,
            )  # fmt: skip
            assert done.returncode == 0, done.stderr
            wait_until_settled(rec, '/xirvio/odom', threading.Event(), quiet_s=1.5)
    finally:
        outs = [live_ros.stop(node) for node in nodes]
    for status, out, _ in outs:
        assert status == 0 and 'Traceback' not in out, out
        warns = [line for line in out.splitlines() if '2 nodes are named /xirvio' in line]
        assert len(warns) == 1, out
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in rec.decoded('/xirvio/odom')]
    # Both estimated: the stamps they share come twice (under load either may skip frames).
    assert len(stamps) - len(set(stamps)) >= 5, len(stamps)
