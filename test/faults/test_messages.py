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
Fault class: one bad message (issue 34, item 2). Every message is checked where it enters.

A message that cannot be used (sizes its data cannot hold, a step of 4294967295, an encoding
not supported, a stamp before 1970 or not after the previous, an image of another size than
the camera's) is dropped, counted by reason and warned about at most once a second; the node
and ``xirvio replay`` go on. The checks are the messages layer's, the counting the runtime's
(what ``vio_node`` wires up); one live run shows the node itself surviving such messages.
"""

import subprocess
import threading
import time
import tracemalloc

from faultkit import rewrite_bag, run_replay
import numpy as np
import pytest
from xirvio_ros.core.camera import kitti_camera, pinhole
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import BadMessageError, check_stamp, image_to_numpy
from xirvio_ros.runtime.camera_source import CameraSource
from xirvio_ros.runtime.status import diagnostics_summary
from xirvio_ros.runtime.sync import Drops, MAX_DROP_REASONS, OTHER_REASONS, STAMP_NOT_AFTER


IMAGE = '/kitti/camera_color_left/image_raw'
TYPES = m.rosbags_types()


def _image(height: int = 64, width: int = 128):
    return m.image(TYPES, 5, 'cam', np.zeros((height, width, 3), dtype=np.uint8))


# The checks of the messages layer ------------------------------------------------------------


def _step_of_4294967295(msg) -> None:  # one row of 256 rgb8 pixels: 768 bytes
    msg.height, msg.width, msg.step = 1, 256, 2**32 - 1
    msg.data = np.zeros(768, dtype=np.uint8)


def _data_longer(msg) -> None:
    msg.data = np.zeros(msg.step * msg.height + 5, dtype=np.uint8)


def _too_wide(msg) -> None:  # data that holds it: only the limit refuses it
    msg.encoding, msg.height, msg.width, msg.step = 'mono8', 1, 200_000, 200_000
    msg.data = np.zeros(200_000, dtype=np.uint8)


def _long_encoding(msg) -> None:
    msg.encoding = 'x' * 10_000


@pytest.mark.parametrize(
    ('edit', 'reason'),
    [
        (_step_of_4294967295, 'image: data 768 bytes, expected step*height 4294967295'),
        (_data_longer, 'image: data 24581 bytes, expected step*height 24576'),
        (_too_wide, 'image: size 200000x1 outside 1..100000 px'),
        (_long_encoding, f"image: encoding '{'x' * 37}...' not supported"),
    ],
    ids=['step_4294967295', 'data_longer', 'too_wide', 'long_encoding'],
)
def test_a_bad_image_is_refused_with_its_reason_before_any_allocation(edit, reason):
    # Issue 34: "One sensor_msgs/Image of 768 bytes whose step says 4294967295 makes the node
    # (and replay) allocate step * height and die with a traceback".
    msg = _image()
    edit(msg)
    tracemalloc.start()
    try:
        with pytest.raises(BadMessageError) as bad:
            image_to_numpy(msg)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert bad.value.reason == reason
    assert peak < 1_000_000, peak  # nothing of step * height bytes
    assert len(str(bad.value)) < 400


@pytest.mark.parametrize(
    ('sec', 'nanosec', 'reason'),
    [
        (-5, 0, 'image: stamp negative'),
        (5, 1_500_000_000, 'image: stamp nanosec beyond 999999999'),
    ],
)
def test_a_stamp_no_sensor_gives_is_refused(sec, nanosec, reason):
    msg = _image()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    with pytest.raises(BadMessageError) as bad:
        check_stamp(msg.header, 'image')
    assert bad.value.reason == reason
    msg.header.stamp.sec, msg.header.stamp.nanosec = 5, 999_999_999
    assert check_stamp(msg.header, 'image') == 5_999_999_999


# Counting and warning (the runtime the node wires up) ----------------------------------------


def test_drops_are_counted_by_reason_and_warned_at_most_once_a_second():
    drops = Drops()
    first = drops.add('image: stamp negative', 'the message on /cam', -5, 'before 1970', 10.0)
    assert first == (
        'dropped the message on /cam stamped -5 ns: image: stamp negative (before 1970) (1 '
        'dropped in all)'
    )
    assert drops.add('image: stamp negative', 'the message on /cam', -4, now_s=10.4) is None
    assert drops.add('camera_info: binning not supported', '/cam/info', 7, now_s=10.9) is None
    later = drops.add('image: stamp negative', 'the message on /cam', -3, now_s=11.0)
    assert later is not None and '2 more dropped since the last warning' in later
    assert drops.counts == {'image: stamp negative': 3, 'camera_info: binning not supported': 1}
    assert drops.since_s(12.5) == pytest.approx(1.5)


def test_drop_reasons_are_bounded():
    drops = Drops()
    for i in range(MAX_DROP_REASONS + 10):
        drops.add(f"image: encoding 'e{i}' not supported", 'the message on /cam', i, now_s=i)
    assert len(drops.counts) == MAX_DROP_REASONS + 1 and drops.counts[OTHER_REASONS] == 10


def test_an_image_stamp_not_after_the_previous_is_dropped_counted_and_warned(
    tiny_model, synth_camera
):
    from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime

    runtime = VioRuntime(RuntimeConfig(tiny_model, threaded=False, camera=synth_camera))
    image = np.zeros((64, 128, 3), dtype=np.uint8)
    for t in range(0, 200_000_000, 10_000_000):
        runtime.add_imu(t, np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0]))
    assert runtime.add_image(100_000_000, image, 'the image on /cam') is None
    runtime.poll()
    repeated = runtime.add_image(100_000_000, image, 'the image on /cam')
    assert repeated is not None and 'stamped 100000000 ns: ' + STAMP_NOT_AFTER in repeated
    assert runtime.add_image(50_000_000, image, 'the image on /cam') is None  # within 1 s
    stats = runtime.stats()
    runtime.close()
    assert stats.dropped_messages == {STAMP_NOT_AFTER: 2}
    level, message, values = diagnostics_summary(stats, 0.1, 0.1)
    assert level == 'WARN' and '2 messages dropped (the last: the image on /cam stamped' in message
    assert values['dropped messages'] == '2' and values[f'dropped: {STAMP_NOT_AFTER}'] == '2'


def test_diagnostics_keep_the_counts_and_warn_only_while_drops_are_recent():
    import dataclasses

    from xirvio_ros.runtime.worker import RuntimeStats

    base = RuntimeStats(
        images=10, imu=100, released=10, processed=10, estimates=7, dropped_frames=0,
        duplicate_images=0, late_images=0, duplicate_imu=0, late_imu=0, invalid_imu=0, resets=0,
        degraded_steps=0, errors=0, image_rate_hz=10.0, estimate_rate_hz=10.0, latency_ms=40.0,
        flow_ms=5.0, infer_ms=30.0, weights=(1.0, 0.9, 1.1), last_error='', iterations=16,
    )  # fmt: skip
    counts = {'image: step 7 < width*channels 384': 3}
    old = dataclasses.replace(base, dropped_messages=counts, last_dropped='x', since_dropped_s=30)
    level, _, values = diagnostics_summary(old, 0.1, 0.1)
    assert level == 'OK' and values['dropped: image: step 7 < width*channels 384'] == '3'


# Cameras whose size changes ------------------------------------------------------------------


def test_camera_k_and_an_image_of_another_size_mid_stream_drops_it_never_raises():
    # Issue 34: "one valid image of another size mid-stream stops the node with FATAL (exit 1)
    # because camera_k is re-checked against each image".
    src = CameraSource(True, fixed_k=(718.9, 718.9, 607.2, 185.2))
    ok, cam = src.for_image(375, 1242, 0.0)
    assert ok and cam is not None and src.refusal == ''
    for height, width in ((32, 64), (480, 640)):  # principal point outside; or just other
        assert src.for_image(height, width, 1.0) == (False, None)
        assert src.refusal == (
            f'image: size {width}x{height} differs from the camera 1242x375 (only camera_k known)'
        )
    assert src.for_image(375, 1242, 2.0) == (True, None) and src.refused == 2
    assert src.camera == pinhole((718.9, 718.9, 607.2, 185.2), (375, 1242))


def test_camera_k_and_a_first_image_it_does_not_fit_drops_that_image():
    src = CameraSource(True, fixed_k=(718.9, 718.9, 607.2, 185.2))
    assert src.for_image(32, 64, 0.0) == (False, None)
    assert src.refusal == 'image: size 64x32 does not fit camera_k'
    assert 'principal point' in src.error
    ok, cam = src.for_image(375, 1242, 1.0)
    assert ok and cam is not None and cam.size_hw == (375, 1242) and src.error == ''


def test_camera_info_and_an_image_of_another_size_gives_the_reason_then_the_new_camera():
    src = CameraSource(True, topic='/cam/camera_info')
    src.on_info(kitti_camera())
    assert src.for_image(188, 620, 0.0) == (False, None)
    assert src.refusal == 'image: size 620x188 differs from camera_info 1241x376'
    changed = pinhole((359.4, 359.4, 303.4, 92.4), (188, 620))
    assert src.on_info(changed) == changed  # a CameraInfo of the new size: the warp is rebuilt
    assert src.for_image(188, 620, 1.0) == (True, None) and src.refusal == ''


# Replay ----------------------------------------------------------------------------------------


def _image_change(edit, only: int):
    def change(topic: str, index: int, raw: bytes) -> bytes:
        if topic != IMAGE or index != only:
            return raw
        msg = ts.deserialize(raw, ts.IMAGE)
        edit(msg)
        return ts.serialize(msg, ts.IMAGE)

    return change


def _yuv(msg) -> None:
    msg.encoding = 'yuv422'


@pytest.mark.parametrize(
    ('edit', 'reason'),
    [
        (_step_of_4294967295, 'image: data 768 bytes, expected step*height 4294967295'),
        (_yuv, "image: encoding 'yuv422' not supported"),
    ],
    ids=['step_4294967295', 'yuv'],
)
def test_replay_drops_one_bad_image_counts_it_and_goes_on(
    xirvio, synth_bag, tiny_model, tmp_path, edit, reason
):
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _image_change(edit, only=5))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    assert rc == 0, err
    said = f'1 message(s) dropped where they entered: 1 {reason} (the last: {bag}: {IMAGE}: '
    assert said in out, out
    assert ' 8 estimates, 1 dropped' in out, out  # 11 images: a window of 3 steps, then 1 each
    assert f'8 of the 9 estimates the 12 images allow: 1 image(s) dropped ({reason})' in out, out


# The node over DDS -----------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.xdist_group('realtime')
def test_the_node_drops_bad_images_warns_and_keeps_running(live_bag, live_model, tmp_path):
    # Issue 34: the node died with a traceback (step 4294967295), or with FATAL (exit 1) on an
    # image of another size with camera_k.
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    import live_ros
    from xirvio_ros.bag.reader import bag_custom_data, read_topics
    from xirvio_ros.ros.live import wait_until_settled
    from xirvio_ros.ros.recorder import Recorder

    def change(topic: str, index: int, raw: bytes) -> bytes:
        if topic != IMAGE or index not in (20, 30):
            return raw
        msg = ts.deserialize(raw, ts.IMAGE)
        if index == 20:
            _step_of_4294967295(msg)
        else:  # a valid image, 64x32
            msg.height, msg.width, msg.step = 32, 64, 64 * 3
            msg.data = np.zeros(32 * 64 * 3, dtype=np.uint8)
        return ts.serialize(msg, ts.IMAGE)

    bag = rewrite_bag(live_bag, tmp_path / 'bag', change)
    info = read_topics(live_bag, ['/kitti/camera_color_left/camera_info'])
    k = info['/kitti/camera_color_left/camera_info'][0][1].k
    camera_k = f'camera_k:=[{k[0]}, {k[4]}, {k[2]}, {k[5]}]'
    extrinsic = bag_custom_data(live_bag)['xirvio.extrinsic']
    node = live_ros.start(live_ros.node_command(live_model, extrinsic, camera_k))
    try:
        with Recorder(live_ros.OUTPUTS) as rec:
            live_ros.wait_matched(rec, '/xirvio/odom')
            done = subprocess.run(
                live_ros.play_command(bag, '--wait-for-subscribers', '2'),
                capture_output=True, text=True, timeout=120,
            )  # fmt: skip
            assert done.returncode == 0, done.stderr
            wait_until_settled(rec, '/xirvio/odom', threading.Event(), quiet_s=1.5)
            time.sleep(1.2)  # one more /diagnostics
    finally:
        status, out, _ = live_ros.stop(node)
    assert status == 0 and 'Traceback' not in out and '[FATAL]' not in out, out
    warns = [line for line in out.splitlines() if '[WARN]' in line and 'dropped' in line]
    assert any('image: data 768 bytes, expected step*height 4294967295' in w for w in warns), out
    values = {kv.key: kv.value for kv in rec.decoded('/diagnostics')[-1].status[0].values}
    assert values['dropped: image: data 768 bytes, expected step*height 4294967295'] == '1'
    assert values['dropped: image: size 64x32 differs from the camera 256x128 (only camera_k '
                  'known)'] == '1'  # fmt: skip
    assert len(rec.decoded('/xirvio/odom')) > 40  # 58 images of 60 went on
