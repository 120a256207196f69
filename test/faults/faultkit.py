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
Helpers that more than one fault class uses: damaged bags and models, and how a run ends.

- :func:`rewrite_bag` copies a bag with a change to its messages; :func:`altered_model` saves
  a model file with other metadata (:func:`with_value` changes one key of it).
- :func:`run_replay` and :func:`replay_fails` run ``xirvio replay`` in this process (through
  the ``xirvio`` fixture); :func:`run_xirvio` runs ``xirvio`` in a child process, where a crash
  cannot take the tests down.
- :func:`eval_command` is the argument list of ``xirvio eval`` on a model.
- :func:`flood_imu` publishes IMU messages at a high rate over DDS (its own rclpy context);
  :func:`publish_clock` publishes ``/clock`` values; :func:`rss_mb` is a process's resident
  memory.
"""

import json
from pathlib import Path
import subprocess
import sys
import time

from rosbags.rosbag2 import StoragePlugin, Writer
import torch
from xirvio_ros.bag.reader import bag_topics, iter_raw
from xirvio_ros.messages import typestore as ts
from xirvio_ros.modelfile.load import METADATA_NAME, read_metadata


#: The folder of the ``xirvio`` executable of this Python.
BIN = Path(sys.executable).parent


# Bags --------------------------------------------------------------------------------------


def rewrite_bag(src: Path, dst: Path, change) -> Path:
    """
    Copy the bag ``src`` to ``dst`` with ``change(topic, index, raw) -> raw`` on every message.

    ``index`` counts the topic's messages from 0; ``change`` returns the CDR bytes to write.
    """
    have = bag_topics(src)
    counts: dict[str, int] = {}
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            t: writer.add_connection(
                t, i.msgtype, typestore=ts.TYPESTORE, offered_qos_profiles=i.qos
            )
            for t, i in have.items()
        }
        for topic, _, t_log, raw in iter_raw(src):
            index = counts.get(topic, 0)
            counts[topic] = index + 1
            writer.write(conns[topic], t_log, change(topic, index, raw))
    return dst


# Model files -------------------------------------------------------------------------------


def altered_model(src: Path, dst: Path, meta) -> Path:
    """Save the module of ``src`` to ``dst`` with ``meta`` as its metadata (any JSON value)."""
    module, _ = read_metadata(src)
    torch.jit.save(module, str(dst), _extra_files={METADATA_NAME: json.dumps(meta)})
    return dst


def with_value(meta: dict, key: str, value) -> dict:
    """Return ``meta`` with ``key`` (``a.b`` for nested) set to ``value`` (None: removed)."""
    out = json.loads(json.dumps(meta))
    *parents, last = key.split('.')
    inner = out
    for part in parents:
        inner = inner[part]
    if value is None:
        del inner[last]
    else:
        inner[last] = value
    return out


# Runs --------------------------------------------------------------------------------------


def run_replay(xirvio, bag: Path, model: Path, tmp_path: Path) -> tuple[int, str, str]:
    """Run ``xirvio replay`` of ``bag`` with ``model`` (output and plots under ``tmp_path``)."""
    return xirvio('replay', bag, '--model', model, '-o', tmp_path / 'out', '--quiet',
                  '--plots', tmp_path / 'plots')  # fmt: skip


def replay_fails(xirvio, bag, model, tmp_path, *parts: str) -> str:
    """Replay ``bag``; expect one error line (no warning) that holds each of ``parts``."""
    rc, _, err = run_replay(xirvio, bag, model, tmp_path)
    assert rc == 1, err
    line = err.strip()
    assert len(line.splitlines()) == 1, err  # one line: no numpy warning either
    assert 'internal error' not in line, line
    for part in parts:
        assert part in line, line
    return line


def run_xirvio(*args: object, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run ``xirvio ARGS`` in a child process (a crash there cannot take the tests down)."""
    cmd = [str(BIN / 'xirvio'), *(str(a) for a in args)]
    return subprocess.run(
        cmd, capture_output=True, text=True, errors='surrogateescape', timeout=timeout
    )


def eval_command(
    model: Path, data: Path, cache: Path, out: Path, *seqs: str
) -> tuple[object, ...]:
    """Return the arguments of ``xirvio eval`` of ``model`` on ``seqs`` of ``data``, one repeat."""
    return ('eval', '--model', model, '--data', data, '--out', out, '--repeats', 1, '--quiet',
            '--cache', cache, '--seqs', *seqs)  # fmt: skip


# DDS ---------------------------------------------------------------------------------------


def _context():
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.context.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    return context


def flood_imu(topic: str, seconds: float, rate_hz: float, t0_ns: int = 1_000_000_000) -> int:
    """Publish ``sensor_msgs/Imu`` on ``topic`` at ``rate_hz`` for ``seconds``; the count sent."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    context = _context()
    try:
        node = rclpy.create_node('xirvio_test_flood', context=context)
        pub = node.create_publisher(Imu, topic, qos_profile_sensor_data)
        time.sleep(1.0)  # discovery
        msg = Imu()
        msg.header.frame_id = 'imu'
        msg.linear_acceleration.z = 9.81
        step_ns = int(1e9 / rate_hz)
        sent, began = 0, time.monotonic()
        while (now := time.monotonic() - began) < seconds:
            while sent < now * rate_hz:
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
                    t0_ns + sent * step_ns, 1_000_000_000
                )
                pub.publish(msg)
                sent += 1
        node.destroy_node()
        return sent
    finally:
        rclpy.try_shutdown(context=context)


def publish_clock(values_ns: list[int], period_s: float = 0.1) -> None:
    """Publish each of ``values_ns`` on ``/clock``, ``period_s`` apart."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    context = _context()
    try:
        node = rclpy.create_node('xirvio_test_clock', context=context)
        pub = node.create_publisher(Clock, '/clock', 10)
        time.sleep(1.0)  # discovery
        msg = Clock()
        for value in values_ns:
            msg.clock.sec, msg.clock.nanosec = divmod(int(value), 1_000_000_000)
            pub.publish(msg)
            time.sleep(period_s)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def rss_mb(pid: int) -> float:
    """Return the resident memory of process ``pid`` in MB (from ``/proc``)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024
    return 0.0


def set_parameter(name: str, value: object, node: str = '/xirvio') -> tuple[bool, str]:
    """Set ``name`` of ``node`` to ``value`` through its set_parameters service; (ok, reason)."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import SetParameters
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    context = _context()
    try:
        client_node = rclpy.create_node('xirvio_test_parameters', context=context)
        client = client_node.create_client(SetParameters, f'{node}/set_parameters')
        assert client.wait_for_service(timeout_sec=30.0), f'no {node}/set_parameters service'
        msg: ParameterMsg = Parameter(name, value=value).to_parameter_msg()
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(client_node)
        # A request sent just as the server is discovered can be lost by DDS before the
        # server's reply writer matches (rmw's service race): ask again, as a client would.
        for _ in range(3):
            future = client.call_async(SetParameters.Request(parameters=[msg]))
            executor.spin_until_future_complete(future, timeout_sec=15.0)
            if future.done():
                break
            client.remove_pending_request(future)
        executor.shutdown()
        assert future.done(), 'no answer from set_parameters in 3 tries of 15 s'
        result = future.result().results[0]
        client_node.destroy_node()
        return bool(result.successful), str(result.reason)
    finally:
        rclpy.try_shutdown(context=context)
