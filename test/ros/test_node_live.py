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
``vio_node`` for real: a subprocess fed by ``xirvio play`` over DDS on loopback, recorded by rclpy.

The bag is a kitti2bag-converted synthetic drive (60 frames, 128x256; its first 30 for the runs
that need no more); the model a tiny one trained two steps and exported. The DDS settings come
from ``conftest.py``.
"""

import json
import os
from pathlib import Path
import random
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest


rclpy = pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')

import live_ros  # noqa: E402, I100
from xirvio_ros.bag.reader import bag_custom_data, read_topics  # noqa: E402
from xirvio_ros.core.geometry import matrix_from_quat_xyzw  # noqa: E402
from xirvio_ros.ros.live import wait_until_settled  # noqa: E402
from xirvio_ros.ros.recorder import Recorder  # noqa: E402


pytestmark = pytest.mark.slow

#: Timing-sensitive (a node in real time): one xdist worker runs all of these, one after another.
#: The nodes that fail at start (one FATAL line) are not, and run beside them.
REALTIME = pytest.mark.xdist_group('realtime')

#: A valid extrinsic (identity) for the nodes that fail at start before any image.
IDENTITY = '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]'


@pytest.fixture(scope='module')
def extrinsic(live_bag: Path) -> str:
    """Return the camera extrinsic kitti2bag stored in the bag, as vio_node takes it."""
    return bag_custom_data(live_bag)['xirvio.extrinsic']


@pytest.fixture(scope='module')
def short_bag(live_drive: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return the first 30 frames of the live drive as a bag, for the runs that need no more."""
    from xirvio_ros.app.cli import main

    bag = tmp_path_factory.mktemp('short_bag') / 'bag'
    src = str(live_drive / 'sequences' / '00')
    assert main(['kitti2bag', src, '-o', str(bag), '--frames', '0:30', '--quiet']) == 0
    return bag


def _image_stamps(bag: Path) -> list[int]:
    msgs = read_topics(bag, [live_ros.IMAGE_TOPIC])[live_ros.IMAGE_TOPIC]
    return [live_ros.stamp_ns(msg.header) for _, msg in msgs]


def _run(bag: Path, model: Path, extrinsic: str, params: tuple[str, ...] = (),
         play: tuple[str, ...] = ()) -> tuple[Recorder, str]:  # fmt: skip
    """Play ``bag`` into a fresh node; return the recorder (closed) and the node's output."""
    node = live_ros.start(live_ros.node_command(model, extrinsic, *params))
    try:
        with Recorder(live_ros.OUTPUTS) as rec:
            live_ros.wait_matched(rec, '/xirvio/odom')
            done = subprocess.run(
                live_ros.play_command(bag, '--wait-for-subscribers', '2', *play),
                capture_output=True, text=True, timeout=120,
            )  # fmt: skip
            assert done.returncode == 0, done.stderr
            wait_until_settled(rec, '/xirvio/odom', threading.Event(), quiet_s=1.5)
    finally:
        status, out, _ = live_ros.stop(node)
    assert status == 0, out
    assert 'Traceback' not in out
    return rec, out


#: Play rate of the runs that expect one estimate per frame. The node skips the inference of a
#: frame while a newer one waits (by design: it never builds a backlog), so at 1x on a loaded
#: machine (CI runs the training tests beside these) a frame after the start can get no
#: estimate of its own: with two busy processes beside it, 1x skipped one inference here and
#: half speed skipped none.
EVERY_FRAME_RATE = ('--rate', '0.5')


@pytest.fixture(scope='module')
def live_run(live_bag: Path, live_model: Path, extrinsic: str) -> tuple[Recorder, str]:
    """Return one half-speed run of the bag through the node, seeded 0."""
    return _run(live_bag, live_model, extrinsic, ('seed:=0',), EVERY_FRAME_RATE)


@REALTIME
def test_one_estimate_per_frame_with_image_stamps(live_run, live_bag: Path) -> None:
    rec, _ = live_run
    stamps = _image_stamps(live_bag)
    odom = rec.decoded('/xirvio/odom')
    skipped = _last_diagnostic(rec, 'skipped inferences')
    assert [live_ros.stamp_ns(m.header) for m in odom] == stamps[3:], (
        f'not one estimate per frame after the first window (skipped inferences: {skipped})'
    )
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {('odom', 'base_link')}
    weights = rec.decoded('/xirvio/policy_weights')  # a reliable, default-QoS subscriber
    assert [live_ros.stamp_ns(m.header) for m in weights] == stamps[3:]


def _last_diagnostic(rec: Recorder, key: str) -> str:
    """Return the node's last published diagnostic value ``key`` ('' before any)."""
    msgs = rec.decoded('/diagnostics')
    return {kv.key: kv.value for kv in msgs[-1].status[0].values}.get(key, '') if msgs else ''


@pytest.fixture(scope='module')
def offline(live_bag: Path, live_model: Path):
    """Return ``xirvio replay`` of the bag, seeded 0 (what the node's runs must equal)."""
    from xirvio_ros.bag.replay import replay

    return replay(live_bag, live_model, seed=0, progress=False)


@REALTIME
def test_node_equals_replay_with_the_same_seed(live_run, offline) -> None:
    rec, _ = live_run
    node_xyz = np.array([
        [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
        for m in rec.decoded('/xirvio/odom')
    ])  # fmt: skip
    replay_xyz = np.array([est.pose[:3, 3] for est in offline.estimates])
    assert node_xyz.shape == replay_xyz.shape
    assert np.abs(node_xyz - replay_xyz).max() < 1e-6
    last = rec.decoded('/xirvio/odom')[-1].pose.pose.orientation
    rot = matrix_from_quat_xyzw([last.x, last.y, last.z, last.w])
    assert np.abs(rot - offline.estimates[-1].pose[:3, :3]).max() < 1e-6


@REALTIME
def test_diagnostics_say_tf_is_off(live_run) -> None:
    rec, out = live_run
    assert 'tf2_ros is not installed' in out
    status = rec.decoded('/diagnostics')[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert values['TF'].startswith('off')
    assert values['camera extrinsic'] == 'parameter'
    assert status.hardware_id == 'xirvio'


@REALTIME
def test_the_camera_comes_from_the_sibling_camera_info(live_run) -> None:
    rec, out = live_run
    info = '/kitti/camera_color_left/camera_info'
    assert f'from CameraInfo on {info}: images are warped' in out
    values = {kv.key: kv.value for kv in rec.decoded('/diagnostics')[-1].status[0].values}
    assert values['camera intrinsics'] == f'CameraInfo on {info}'
    assert values['camera'].startswith('256x128 fx') and float(values['view coverage [%]']) > 95


def _xyz(rec: Recorder) -> np.ndarray:
    return np.array([
        [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
        for m in rec.decoded('/xirvio/odom')
    ])  # fmt: skip


@REALTIME
def test_node_with_camera_k_equals_replay(
    live_bag: Path, live_model: Path, extrinsic: str, offline
) -> None:
    """A camera that publishes no CameraInfo: the parameter gives the same estimates."""
    topic = '/kitti/camera_color_left/camera_info'
    k = read_topics(live_bag, [topic])[topic][0][1].k
    param = 'camera_k:=[' + ', '.join(repr(float(k[i])) for i in (0, 4, 2, 5)) + ']'
    rec, out = _run(live_bag, live_model, extrinsic, ('seed:=0', param), EVERY_FRAME_RATE)
    assert 'from camera_k parameter' in out
    node_xyz = _xyz(rec)
    assert node_xyz.shape == (len(offline.estimates), 3)
    assert np.abs(node_xyz - np.array([e.pose[:3, 3] for e in offline.estimates])).max() < 1e-6


def _set_parameter(name: str, value: int) -> tuple[bool, str]:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node('xirvio_test_client', context=context)
        client = node.create_client(SetParameters, '/xirvio/set_parameters')
        assert client.wait_for_service(timeout_sec=20.0), 'no /xirvio/set_parameters service'
        value_msg = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
        future = client.call_async(
            SetParameters.Request(parameters=[Parameter(name=name, value=value_msg)])
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=20.0)
        executor.shutdown()
        result = future.result().results[0]
        node.destroy_node()
        return bool(result.successful), str(result.reason)
    finally:
        rclpy.try_shutdown(context=context)


def _diagnostic_value(rec: Recorder, key: str, timeout_s: float = 10.0) -> str:
    """
    Return ``key`` of the second ``/diagnostics`` message after this call ('' if none came).

    The node publishes them at 1 Hz: the second one was published after this call began, so
    it shows what a parameter set just before it left (the first may have been on its way).
    """
    since = rec.count('/diagnostics')
    deadline = time.monotonic() + timeout_s
    while rec.count('/diagnostics') < since + 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    msgs = rec.decoded('/diagnostics')
    if len(msgs) < since + 2:
        return ''
    return {kv.key: kv.value for kv in msgs[-1].status[0].values}[key]


@pytest.fixture(scope='module')
def parameter_run(live_model: Path, extrinsic: str) -> dict[str, object]:
    """
    Set the parameters of one node (adaptive iterations on, no bag) at run time.

    Return, by step, the diagnostics value after it or the set's ``(ok, reason)``. One node for
    the iterations and the adaptive settings: they are parameters of their own, and the node
    is stopped (its exit checked) before the tests look at what it said.
    """
    seen: dict[str, object] = {}
    node = live_ros.start(
        live_ros.node_command(live_model, extrinsic, 'adaptive_iterations:=true')
    )
    try:
        with Recorder(live_ros.OUTPUTS) as rec:
            live_ros.wait_matched(rec, '/diagnostics')
            seen['iterations at start'] = _diagnostic_value(rec, 'iterations')
            seen['set iterations 2'] = _set_parameter('iterations', 2)
            seen['iterations after 2'] = _diagnostic_value(rec, 'iterations')
            seen['set iterations 999'] = _set_parameter('iterations', 999)
            seen['iterations after 999'] = _diagnostic_value(rec, 'iterations')
            seen['set iterations 0'] = _set_parameter('iterations', 0)
            seen['iterations after 0'] = _diagnostic_value(rec, 'iterations')
            seen['adaptive as started'] = _diagnostic_value(rec, 'adaptive iterations')
            seen['set patience 3'] = _set_parameter('adaptive_patience', 3)
            seen['adaptive after 3'] = _diagnostic_value(rec, 'adaptive iterations')
            seen['set patience 0'] = _set_parameter('adaptive_patience', 0)
            seen['load'] = _diagnostic_value(rec, 'load (processing / frame interval) mean / max')
    finally:
        status, out, _ = live_ros.stop(node)
    assert status == 0 and 'Traceback' not in out, out
    return seen


@REALTIME
def test_iterations_change_at_run_time(parameter_run: dict[str, object]) -> None:
    assert parameter_run['iterations at start'] == '4'  # as trained
    assert parameter_run['set iterations 2'][0]
    assert parameter_run['iterations after 2'] == '2'
    ok, reason = parameter_run['set iterations 999']
    assert not ok and '64' in reason
    assert parameter_run['iterations after 999'] == '2'
    assert parameter_run['set iterations 0'][0]  # in the range too: back to as trained
    assert parameter_run['iterations after 0'] == '4'


@REALTIME
def test_adaptive_iterations_are_parameters_of_the_running_node(
    parameter_run: dict[str, object],
) -> None:
    assert parameter_run['adaptive as started'] == 'threshold 1, patience 5'
    assert parameter_run['set patience 3'][0]
    assert parameter_run['adaptive after 3'] == 'threshold 1, patience 3'
    ok, reason = parameter_run['set patience 0']
    assert not ok and '64' in reason  # the declared range
    assert parameter_run['load'] == 'unknown'  # no frame yet


@REALTIME
def test_sim_time_with_clock_gives_the_same_stamps(live_run, short_bag: Path, live_model: Path,
                                                   extrinsic: str) -> None:  # fmt: skip
    params, play = ('use_sim_time:=true', 'seed:=0'), ('--clock', *EVERY_FRAME_RATE)
    rec, _ = _run(short_bag, live_model, extrinsic, params, play)
    stamps = [live_ros.stamp_ns(m.header) for m in rec.decoded('/xirvio/odom')]
    images = _image_stamps(short_bag)
    assert len(images) == 30
    assert stamps == images[3:]
    # the node's own clock followed /clock: diagnostics carry bag time, not the wall clock
    diag = [live_ros.stamp_ns(m.header) for m in rec.decoded('/diagnostics')]
    in_bag = [t for t in diag if images[0] <= t <= images[-1] + 1_000_000_000]
    assert in_bag and in_bag == sorted(in_bag)


def _sigint_once(model: Path, bag: Path, extrinsic: str, when: str, delay_s: float) -> None:
    """SIGINT the node ``delay_s`` after start (``load``) or after its first estimate."""
    node = live_ros.start(live_ros.node_command(model, extrinsic))
    player = live_ros.start(
        live_ros.play_command(bag, '--loop', '--rate', '2', '--wait-for-subscribers', '2')
    )
    try:
        if when == 'streaming':
            with Recorder({'/xirvio/odom': 'nav_msgs/msg/Odometry'}) as rec:
                deadline = time.monotonic() + 60.0
                while rec.count('/xirvio/odom') < 1 and time.monotonic() < deadline:
                    time.sleep(0.02)
                assert rec.count('/xirvio/odom') >= 1, 'no estimate to interrupt'
        time.sleep(delay_s)
        status, out, seconds = live_ros.stop(node)
    finally:
        live_ros.stop(player)
    what = f'SIGINT {delay_s:.2f} s after {"start" if when == "load" else "the first estimate"}'
    assert status == 0, f'{what}: {out}'
    assert 'Traceback' not in out and 'RCLError' not in out, f'{what}: {out}'
    assert seconds < 2.0, f'{what}: took {seconds:.2f} s to exit'


@REALTIME
def test_sigint_at_random_moments_exits_cleanly(live_bag: Path, live_model: Path,
                                                extrinsic: str) -> None:  # fmt: skip
    rng = random.Random()
    _sigint_once(live_model, live_bag, extrinsic, 'load', rng.uniform(0.2, 2.0))  # loading
    _sigint_once(live_model, live_bag, extrinsic, 'streaming', rng.uniform(0.0, 0.5))
    _sigint_once(live_model, live_bag, extrinsic, 'streaming', rng.uniform(0.5, 3.0))


def _fatal(cmd: list[str]) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out
    assert 'Traceback' not in out, out
    fatal = [line for line in out.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, out
    return fatal[0]


def test_missing_model_is_one_fatal_line(tmp_path: Path) -> None:
    line = _fatal(live_ros.node_command(tmp_path / 'none.ts', IDENTITY))
    assert 'none.ts' in line


def test_corrupt_model_is_one_fatal_line(tmp_path: Path, tiny_model: Path) -> None:
    bad = tmp_path / 'bad.ts'
    data = bytearray(tiny_model.read_bytes())
    bad.write_bytes(bytes(data[: len(data) // 2]))
    assert 'bad.ts' in _fatal(live_ros.node_command(bad, IDENTITY))


def test_no_extrinsic_without_tf2_is_fatal(tiny_model: Path) -> None:
    try:  # tf2_ros is not a wheel; with it installed, the node waits for TF instead
        import tf2_ros  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip('tf2_ros is installed: the node waits for TF instead')
    line = _fatal(live_ros.node_command(tiny_model, None))
    assert 'extrinsic:=[x, y, z, qx, qy, qz, qw]' in line


def test_invalid_parameter_at_start_is_one_fatal_line(tiny_model: Path) -> None:
    line = _fatal(live_ros.node_command(tiny_model, IDENTITY, 'iterations:=999'))
    assert 'iterations' in line and '64' in line


#: RTPS packets (the payload starts with 'RTPS') from or to anything but 127.0.0.1.
RTPS_NOT_LOOPBACK = 'udp and udp[8:4] = 0x52545053 and not host 127.0.0.1'


@REALTIME
@pytest.mark.skipif(shutil.which('tcpdump') is None, reason='tcpdump is not installed')
def test_no_dds_traffic_leaves_loopback(live_bag: Path, live_model: Path, extrinsic: str) -> None:
    capture = subprocess.Popen(
        ['tcpdump', '-l', '-n', '-i', 'any', RTPS_NOT_LOOPBACK],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        time.sleep(1.0)
        if capture.poll() is not None:
            pytest.skip('tcpdump cannot capture here (needs root)')
        _run(live_bag, live_model, extrinsic, (), ('--rate', '4'))
    finally:
        capture.terminate()
        packets, _ = capture.communicate(timeout=10)
    assert packets.strip() == '', packets


STANDINS = Path(__file__).resolve().parents[1] / 'standins'


def _first_frames(bag: Path) -> tuple[str, str]:
    msgs = read_topics(bag, [live_ros.IMAGE_TOPIC, live_ros.IMU_TOPIC])
    return (msgs[live_ros.IMAGE_TOPIC][0][1].header.frame_id,
            msgs[live_ros.IMU_TOPIC][0][1].header.frame_id)  # fmt: skip


def _with_tf_standin(monkeypatch: pytest.MonkeyPatch, poses: dict[str, str],
                     trigger: Path) -> None:  # fmt: skip
    """Give the node subprocess the tf2_ros stand-in; TF resolves once ``trigger`` exists."""
    path = os.pathsep.join([str(STANDINS), os.environ.get('PYTHONPATH', '')])
    monkeypatch.setenv('PYTHONPATH', path)
    values = {frame: json.loads(pose) for frame, pose in poses.items()}
    monkeypatch.setenv('XIRVIO_TEST_TF', json.dumps(values))
    monkeypatch.setenv('XIRVIO_TEST_TF_FILE', str(trigger))


def _diagnostic_message(rec: Recorder, text: str, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(text in m.status[0].message for m in rec.decoded('/diagnostics')):
            return True
        time.sleep(0.2)
    return False


@REALTIME
def test_images_wait_for_tf_then_estimates_follow(
    monkeypatch: pytest.MonkeyPatch, live_bag: Path, live_model: Path, extrinsic: str,
    tmp_path: Path,
) -> None:  # fmt: skip
    camera, imu = _first_frames(live_bag)
    identity = '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]'
    trigger = tmp_path / 'tf_now'
    _with_tf_standin(monkeypatch, {camera: extrinsic, imu: identity}, trigger)
    node = live_ros.start(live_ros.node_command(live_model, None, 'seed:=0'))
    try:
        with Recorder(live_ros.OUTPUTS) as rec:
            live_ros.wait_matched(rec, '/xirvio/odom')
            player = live_ros.start(
                live_ros.play_command(live_bag, '--rate', '0.5', '--wait-for-subscribers', '2')
            )  # 12 s of images
            assert _diagnostic_message(rec, 'waiting for TF', timeout_s=30.0)  # after 5 s
            assert rec.count('/xirvio/odom') == 0  # held back, not estimated
            trigger.touch()
            out_play, _ = player.communicate(timeout=60)
            assert player.returncode == 0, out_play
            wait_until_settled(rec, '/xirvio/odom', threading.Event(), quiet_s=1.5)
    finally:
        status, out, _ = live_ros.stop(node)
    assert status == 0 and 'Traceback' not in out, out
    assert f'no TF base_link -> {camera}' in out  # the WARN after 5 s
    odom = rec.decoded('/xirvio/odom')
    assert odom, 'no estimate after TF resolved'
    stamps = _image_stamps(live_bag)
    first = stamps.index(live_ros.stamp_ns(odom[0].header))
    assert first > 3 + 10  # the images before TF came were held back, not estimated
    got = [live_ros.stamp_ns(m.header) for m in odom]
    # every frame from there on; the very last one needs IMU after it, which best-effort
    # delivery at the end of the bag may lose (seen once in a fresh clone)
    assert got in (stamps[first:], stamps[first:-1])
    values = {kv.key: kv.value for kv in rec.decoded('/diagnostics')[-1].status[0].values}
    assert values['camera extrinsic'] == f'TF base_link -> {camera}'
    assert values['IMU orientation'] == f'TF base_link -> {imu}'
    assert values['TF'] == 'on'
