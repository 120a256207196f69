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
Fault class: time (issue 34, item 7). Bags whose log times and header stamps disagree.

Replay goes by the header stamps: a bag logged an hour after its stamps, or whose IMU was
logged half a second late (a slow transport), gives the estimates of the original bag.
"""

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from xirvio_ros.bag.reader import bag_topics, iter_raw
from xirvio_ros.messages import typestore as ts


IMU_TOPIC = '/kitti/oxts/imu'


def _shift_log(src: Path, dst: Path, shift) -> Path:
    have = bag_topics(src)
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {t: writer.add_connection(t, i.msgtype, typestore=ts.TYPESTORE,
                                          offered_qos_profiles=i.qos)
                 for t, i in have.items()}  # fmt: skip
        for topic, _, t_log, raw in iter_raw(src):
            writer.write(conns[topic], t_log + shift(topic), raw)
    return dst


@pytest.fixture(scope='module')
def original(synth_bag, tiny_model):
    """Return the replay of the unchanged bag."""
    from xirvio_ros.bag.replay import replay

    return replay(synth_bag, tiny_model, seed=0, progress=False)


@pytest.mark.slow
@pytest.mark.parametrize(
    'shift',
    [lambda _t: 3_600_000_000_000, lambda t: 500_000_000 if t == IMU_TOPIC else 0],
    ids=['logged_an_hour_later', 'imu_logged_half_a_second_late'],
)
def test_log_times_that_disagree_with_the_stamps_give_the_same_estimates(
    synth_bag, tiny_model, tmp_path, shift, original
):
    from xirvio_ros.bag.replay import replay

    bag = _shift_log(synth_bag, tmp_path / 'bag', shift)
    want = original
    got = replay(bag, tiny_model, seed=0, progress=False)
    assert [e.t_ns for e in got.estimates] == [e.t_ns for e in want.estimates]
    assert len(got.estimates) == 9
    pairs = zip(got.estimates, want.estimates, strict=True)
    diff = max(np.abs(a.pose - b.pose).max() for a, b in pairs)
    assert diff < 1e-6  # as the node against replay


@pytest.mark.slow
@pytest.mark.xdist_group('realtime')
def test_sim_time_without_clock_then_a_clock_that_jumps_back_keeps_the_node_estimating(
    live_bag, live_model
):
    """
    ``use_sim_time`` with no ``/clock`` at first, then a ``/clock`` that jumps back and forth.

    Every output carries its image's stamp, so the estimates still come, with the image stamps;
    ``/diagnostics`` keep their 1 Hz (a steady timer), and the node exits 0.
    """
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    import subprocess
    import threading
    import time

    from faultkit import publish_clock
    import live_ros
    from xirvio_ros.bag.reader import bag_custom_data, read_topics
    from xirvio_ros.ros.live import wait_until_settled
    from xirvio_ros.ros.recorder import Recorder

    extrinsic = bag_custom_data(live_bag)['xirvio.extrinsic']
    images = [
        live_ros.stamp_ns(msg.header)
        for _, msg in read_topics(live_bag, [live_ros.IMAGE_TOPIC])[live_ros.IMAGE_TOPIC]
    ]
    node = live_ros.start(live_ros.node_command(live_model, extrinsic, 'use_sim_time:=true'))
    try:
        with Recorder(live_ros.OUTPUTS) as rec:
            live_ros.wait_matched(rec, '/xirvio/odom')
            s = 1_000_000_000
            jumps = [100 * s, 200 * s, 50 * s, 0, 300 * s, 10 * s] * 3
            clock = threading.Thread(target=publish_clock, args=(jumps, 0.15))
            player = subprocess.Popen(
                live_ros.play_command(live_bag, '--rate', '2', '--wait-for-subscribers', '2'),
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
            time.sleep(1.0)  # the first frames without any /clock
            clock.start()
            _, err = player.communicate(timeout=120)
            clock.join(timeout=30)
            assert player.returncode == 0, err
            wait_until_settled(rec, '/xirvio/odom', threading.Event(), quiet_s=1.5)
            diagnostics = rec.count('/diagnostics')
    finally:
        status, out, _ = live_ros.stop(node)
    assert status == 0 and 'Traceback' not in out and '[FATAL]' not in out, out
    stamps = [live_ros.stamp_ns(m.header) for m in rec.decoded('/xirvio/odom')]
    # Most frames estimated through every jump (35 of them on a loaded fresh clone at rate 2,
    # the rest dropped behind the worker and counted): the node went on, at image stamps.
    assert len(stamps) > 30 and set(stamps) <= set(images), out
    assert diagnostics >= 3
