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

"""``xirvio play`` over real DDS (loopback profile from conftest.py) into an rclpy recorder."""

from pathlib import Path
import subprocess
import time

import pytest


rclpy = pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')

import live_ros  # noqa: E402, I100
from rosbags.interfaces import (  # noqa: E402  # noqa: E402
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from xirvio_ros.bag.reader import bag_topics, iter_raw  # noqa: E402
from xirvio_ros.messages.typestore import TYPESTORE  # noqa: E402
from xirvio_ros.ros.play import PlayOptions, qos_profile  # noqa: E402
from xirvio_ros.ros.recorder import Recorder  # noqa: E402


STRING = 'std_msgs/msg/String'


def _qos(durability: QosDurability, reliability: QosReliability) -> Qos:
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1, reliability, durability, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)  # fmt: skip


def _string_bag(path: Path, stamps_s: list[float], latched: bool = False) -> Path:
    """Write a bag with ``/chatter`` strings at ``stamps_s`` (transient-local if ``latched``)."""
    durability = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
    qos = [_qos(durability, QosReliability.RELIABLE)]
    cls = TYPESTORE.types[STRING]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/chatter', STRING, typestore=TYPESTORE,
                                     offered_qos_profiles=qos)  # fmt: skip
        for i, t in enumerate(stamps_s):
            raw = TYPESTORE.serialize_cdr(cls(data=f'm{i}'), STRING)
            writer.write(conn, int((100 + t) * 1e9), raw)
    return path


def _play(bag: Path, *options: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(live_ros.play_command(bag, *options), capture_output=True, text=True,
                          timeout=120)  # fmt: skip


def test_recorded_qos_is_offered() -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from xirvio_ros.bag.reader import BagTopic

    latched = BagTopic('/tf_static', 'tf2_msgs/msg/TFMessage', 1,
                       [_qos(QosDurability.TRANSIENT_LOCAL, QosReliability.RELIABLE)])  # fmt: skip
    lossy = BagTopic('/imu', 'sensor_msgs/msg/Imu', 1,
                     [_qos(QosDurability.VOLATILE, QosReliability.BEST_EFFORT)])  # fmt: skip
    assert qos_profile(latched).durability == DurabilityPolicy.TRANSIENT_LOCAL
    several = BagTopic('/tf_static', 'tf2_msgs/msg/TFMessage', 3, latched.qos)
    assert qos_profile(several).depth == 3  # a late joiner gets all three
    unrecorded = BagTopic('/tf_static', 'tf2_msgs/msg/TFMessage', 2, [])
    assert qos_profile(unrecorded).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos_profile(lossy).reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos_profile(lossy).durability == DurabilityPolicy.VOLATILE


def test_bytes_order_and_clock(tmp_path: Path) -> None:
    bag = _string_bag(tmp_path / 'b', [0.0, 0.1, 0.2, 0.3, 0.4])
    with Recorder({'/chatter': STRING, '/clock': 'rosgraph_msgs/msg/Clock'}) as rec:
        done = _play(bag, '--clock', '--wait-for-subscribers', '1')
        assert done.returncode == 0, done.stderr
        time.sleep(0.5)
    stored = [TYPESTORE.deserialize_cdr(raw, STRING).data for _, _, _, raw in iter_raw(bag)]
    assert [m.data for m in rec.decoded('/chatter')] == stored  # (DDS may re-pad the CDR)
    clock = [m.clock.sec + m.clock.nanosec * 1e-9 for m in rec.decoded('/clock')]
    assert clock == sorted(clock) and 100.0 <= clock[0] and clock[-1] <= 100.4 + 1e-9
    assert 'played 5 messages on 1 topics' in done.stdout


def test_rate_and_late_joiner_gets_latched_messages(tmp_path: Path) -> None:
    bag = _string_bag(tmp_path / 'b', [0.0, 6.0], latched=True)
    with Recorder({'/chatter': STRING}) as seen:
        player = live_ros.start(
            live_ros.play_command(bag, '--rate', '2', '--wait-for-subscribers', '1')
        )
        deadline = time.monotonic() + 30.0
        while seen.count('/chatter') < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        began = time.monotonic()  # m0 is out; m1 is due 3 s after it
    assert seen.count('/chatter') == 1
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    got: list[str] = []
    try:
        node = rclpy.create_node('late_joiner', context=context)
        # Depth 2 as the player offers (one per recorded message): on a loaded machine discovery
        # can outlast m1's 3 s, and a depth-1 reader would then keep only m1 of the burst.
        qos = QoSProfile(depth=2, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(String, '/chatter', lambda m: got.append(m.data), qos)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    out, _ = player.communicate(timeout=30)
    assert player.returncode == 0, out
    assert got and got[0] == 'm0'  # published before this subscriber existed
    assert 2.0 < time.monotonic() - began  # 6 s of bag at rate 2: m1 came 3 s after m0


def test_unplayable_topic_is_skipped_with_one_line(live_bag: Path) -> None:
    topics = bag_topics(live_bag)
    assert topics['/tf_static'].msgtype == 'tf2_msgs/msg/TFMessage'
    try:
        import tf2_msgs  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip('tf2_msgs is installed here, so /tf_static is playable')
    done = _play(live_bag, '--rate', '20', '--topics', '/tf_static', '/kitti/oxts/imu')
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if 'skipping' in ln]
    assert lines == [
        'skipping /tf_static (tf2_msgs/msg/TFMessage: no Python module tf2_msgs here)'
    ]
    assert f'/kitti/oxts/imu  {topics["/kitti/oxts/imu"].count}' in done.stdout


@pytest.mark.parametrize(
    ('options', 'expected'),
    [
        (('--rate', '0'), '--rate'),
        (('--topics', '/nope'), 'no topic /nope'),
        (('--wait-for-subscribers', '3', '--wait-timeout', '0.5'), 'only 0 of 3 subscribers'),
    ],
)
def test_bad_use_is_one_line(tmp_path: Path, options: tuple[str, ...], expected: str) -> None:
    bag = _string_bag(tmp_path / 'b', [0.0])
    done = _play(bag, *options)
    assert done.returncode == 1 and 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and expected in done.stderr


def test_not_a_bag_is_one_line(tmp_path: Path) -> None:
    done = _play(tmp_path)
    assert done.returncode == 1 and 'not a rosbag2 folder' in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_options_are_checked() -> None:
    from xirvio_ros.core.errors import XirvioError

    with pytest.raises(XirvioError, match='wait-for-subscribers'):
        PlayOptions(wait_for_subscribers=-1).check()


def test_loop_plays_again_until_stopped(tmp_path: Path) -> None:
    bag = _string_bag(tmp_path / 'b', [0.0, 0.1, 0.2])
    with Recorder({'/chatter': STRING}) as rec:
        player = live_ros.start(live_ros.play_command(bag, '--loop', '--rate', '5',
                                                      '--wait-for-subscribers', '1'))  # fmt: skip
        # Three messages a loop: more than six means it played at least three times. The wait is
        # bounded, not fixed, so that slow DDS discovery under a parallel suite cannot miss it.
        deadline = time.monotonic() + 30.0
        while rec.count('/chatter') <= 6 and player.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        status, out, seconds = live_ros.stop(player)
    assert status == 0 and 'Traceback' not in out and seconds < 2.0, out
    assert rec.count('/chatter') > 6 and 'stopped after' in out, (rec.count('/chatter'), out)


@pytest.mark.parametrize(
    ('flag', 'field', 'inside', 'outside'),
    [
        ('--rate', 'rate', 1000.0, 1000.5),
        ('--wait-for-subscribers', 'wait_for_subscribers', 10_000, 10_001),
        ('--wait-timeout', 'wait_timeout_s', 3600.0, 5000.0),
    ],
)
def test_options_and_the_command_line_accept_the_same(flag, field, inside, outside) -> None:
    from xirvio_ros.app.cli import build_parser
    from xirvio_ros.app.cli.args import UsageError
    from xirvio_ros.core.errors import XirvioError

    parser = build_parser()
    args = parser.parse_args(['play', 'bag', flag, str(inside)])
    PlayOptions(**{field: getattr(args, field.removesuffix('_s'))}).check()
    with pytest.raises(UsageError, match=flag):
        parser.parse_args(['play', 'bag', flag, str(outside)])
    with pytest.raises(XirvioError, match=flag):
        PlayOptions(**{field: outside}).check()
