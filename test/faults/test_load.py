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
Fault class: load and floods (issue 34, item 7). More input than the model can take.

The ROS-free runtime (what ``vio_node`` drives) under an IMU flood at 10 kHz, images faster
than the model runs, image stamps packed a microsecond apart and iterations changed from
another thread while it works: its buffers stay bounded (by count and by memory, measured with
tracemalloc), every message is either used or counted, and no error reaches the estimates. One
live run floods the node itself over DDS.
"""

from pathlib import Path
import threading
import time
import tracemalloc

import numpy as np
import pytest
from xirvio_ros.runtime.sync import IMU_KEEP_NS, MAX_BUFFERED_IMAGES, Synchronizer
from xirvio_ros.runtime.worker import MAX_PENDING, RuntimeConfig, VioRuntime


GRAVITY = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0])
#: 10 kHz: the IMU stamps 100 us apart.
FLOOD_STEP_NS = 100_000
FRAME_NS = 100_000_000


@pytest.fixture(scope='module')
def engine(tiny_model):
    """Return the tiny model loaded once for the module (runtimes share it)."""
    from xirvio_ros.runtime.engine import Engine

    return Engine(tiny_model, 'cpu')


def _runtime(engine, camera, threaded: bool) -> VioRuntime:
    cfg = RuntimeConfig(Path('tiny.ts'), device='cpu', threaded=threaded, camera=camera, seed=0)
    return VioRuntime(cfg, engine=engine)


def _image(height: int = 64, width: int = 128) -> np.ndarray:
    return np.zeros((height, width, 3), dtype=np.uint8)


def test_an_imu_flood_at_10_khz_without_images_keeps_5_s_of_samples_and_bounded_memory():
    # 6 s of stamps at 10 kHz (60,000 samples): the history never exceeds IMU_KEEP_NS.
    sync = Synchronizer()
    tracemalloc.start()
    began = time.monotonic()
    most = 0
    try:
        for i in range(60_000):
            sync.add_imu(i * FLOOD_STEP_NS, GRAVITY)
            if i % 10_000 == 0:
                most = max(most, sync.buffered_imu)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    seconds = time.monotonic() - began
    assert sync.buffered_imu <= IMU_KEEP_NS // FLOOD_STEP_NS + 1 and most <= 50_001
    assert sync.stats.imu == 60_000 and sync.stats.invalid_imu == 0
    assert peak < 16_000_000, peak  # 5 s at 10 kHz of six doubles
    assert seconds < 20.0, seconds


def test_an_imu_flood_at_10_khz_with_images_at_10_hz_uses_every_sample(engine, synth_camera):
    runtime = _runtime(engine, synth_camera, threaded=False)
    estimates = []
    try:
        for frame in range(8):
            for i in range(1000):
                runtime.add_imu(frame * FRAME_NS + i * FLOOD_STEP_NS, GRAVITY)
            runtime.add_image(frame * FRAME_NS, _image())
            estimates += runtime.poll()
        runtime.add_imu(8 * FRAME_NS, GRAVITY)
        estimates += runtime.poll()
        stats = runtime.stats()
    finally:
        runtime.close()
    assert stats.imu == 8001 and stats.invalid_imu == 0 and stats.duplicate_imu == 0
    assert stats.errors == 0 and stats.released == 8 and stats.dropped_frames == 0
    assert len(estimates) == 8 - 3  # a window of 3 steps, then one a frame
    assert all(np.isfinite(e.pose).all() for e in estimates)


def test_images_faster_than_the_model_keep_the_queue_bounded_and_count_what_they_skip(
    engine, synth_camera
):
    # 300 images stamped at the trained 10 Hz (so the runtime picks every one), pushed as
    # fast as Python can: the worker cannot keep up.
    runtime = _runtime(engine, synth_camera, threaded=True)
    most = 0
    try:
        for frame in range(300):
            t = frame * FRAME_NS
            runtime.add_imu(t, GRAVITY)
            runtime.add_imu(t + FRAME_NS // 2, GRAVITY)
            runtime.add_image(t, _image())
            most = max(most, runtime.queued_frames)
        runtime.add_imu(300 * FRAME_NS, GRAVITY)
        deadline = time.monotonic() + 20.0
        while runtime.queued_frames and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        stats = runtime.stats()
    finally:
        runtime.close()
    assert most <= MAX_PENDING
    assert stats.released == 300 and stats.errors == 0 and stats.skipped_frames == 0
    # every released frame was processed, or dropped behind the worker and counted
    lost = stats.released - stats.processed - stats.dropped_frames
    assert lost in (0, 1), stats  # one may still be in the worker's hands
    assert stats.dropped_frames + stats.skipped_inferences > 0, stats  # the overload shows


def test_an_image_flood_keeps_memory_bounded(engine, synth_camera):
    # 400 images at the trained 10 Hz of stamps (every one picked), as fast as Python can
    runtime = _runtime(engine, synth_camera, threaded=True)
    tracemalloc.start()
    try:
        for frame in range(400):
            t = frame * FRAME_NS
            runtime.add_imu(t, GRAVITY)
            runtime.add_image(t, _image())
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        runtime.close()
    # 400 images of 24 kB are 9.8 MB; the queue holds at most MAX_PENDING of them
    assert peak < 8_000_000, peak


def test_images_without_imu_a_microsecond_apart_are_bounded_by_count():
    # Issue 34, item 7: images wait for IMU up to 1 s behind the newest image, but 100,000
    # images can fit in one second. The buffer is bounded by count too.
    sync = Synchronizer()
    released = 0
    for i in range(5000):
        sync.add_image(1_000_000_000 + i * 1000, _image(8, 8))
        released += len(sync.ready())
    assert len(sync._img_t) <= MAX_BUFFERED_IMAGES
    assert released + len(sync._img_t) == 5000  # nothing lost: released as without IMU


def test_the_count_bound_releases_the_oldest_image_flagged_without_imu():
    sync = Synchronizer()
    for i in range(MAX_BUFFERED_IMAGES + 1):
        sync.add_image(1_000 + i, _image(2, 2))
    out = sync.ready()
    assert [item.t_ns for item in out] == [1_000] and out[0].imu_missing
    assert sync.stats.imu_missing == 1


def _feed_frame(runtime: VioRuntime, frame: int) -> None:
    """Give ``runtime`` frame ``frame``: its 10 IMU samples (100 Hz), then its image."""
    t = frame * FRAME_NS
    for i in range(10):
        runtime.add_imu(t + i * 10_000_000, GRAVITY)
    runtime.add_image(t, _image())


def _worker_idle(runtime: VioRuntime, deadline: float) -> None:
    """Wait until the worker has taken every released frame (or ``deadline`` passes)."""
    while runtime.queued_frames and time.monotonic() < deadline:
        time.sleep(0.005)


def test_iterations_changed_many_times_under_load_never_raise(engine, synth_camera):
    # A thread changes iterations and samples as fast as it can while 20 frames come 20 ms
    # apart (faster than the worker takes them: a loaded machine may drop them all, counted),
    # then while frames come at the worker's pace until it estimates again: no change ever
    # raises, in the setter or in the worker, and the runtime goes on estimating.
    runtime = _runtime(engine, synth_camera, threaded=True)
    stop = threading.Event()
    changes = 0
    raised: list[Exception] = []

    def change() -> None:
        nonlocal changes
        try:
            while not stop.is_set():
                runtime.set_iterations(1 + changes % 4)
                runtime.set_samples(1 + changes % 2)
                changes += 1
        except Exception as exc:  # shown by the assertion below
            raised.append(exc)

    setter = threading.Thread(target=change)
    setter.start()
    try:
        for frame in range(20):
            _feed_frame(runtime, frame)
            time.sleep(0.02)
        after_flood = runtime.stats().estimates
        deadline = time.monotonic() + 60.0
        frame = 20
        while runtime.stats().estimates == after_flood and time.monotonic() < deadline:
            _worker_idle(runtime, deadline)
            _feed_frame(runtime, frame)
            frame += 1
        runtime.add_imu(frame * FRAME_NS, GRAVITY)
        _worker_idle(runtime, deadline)
    finally:
        stop.set()
        setter.join()
        stats = runtime.stats()
        runtime.close()
    assert not raised, raised
    assert changes > 100
    assert stats.errors == 0 and stats.last_error == '', stats.last_error
    assert stats.estimates > after_flood, stats  # it estimated again, with the setter busy
    assert stats.nonfinite_estimates == 0


@pytest.mark.parametrize('count', [1, 1000])
def test_repeated_imu_stamps_in_a_flood_are_counted_not_kept(count):
    sync = Synchronizer()
    for _ in range(count):
        for i in range(100):
            sync.add_imu(i * FLOOD_STEP_NS, GRAVITY)
    assert sync.buffered_imu == 100
    assert sync.stats.duplicate_imu == 100 * (count - 1)


@pytest.mark.slow
@pytest.mark.xdist_group('realtime')
def test_the_live_node_survives_an_imu_flood_at_10_khz_then_estimates(live_bag, live_model):
    """
    Two seconds of IMU messages at 10 kHz into ``vio_node`` over DDS, then the bag.

    The node keeps running, its memory grows by less than 300 MB, and it estimates the bag.
    """
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    import subprocess

    from faultkit import flood_imu, rss_mb
    import live_ros
    from xirvio_ros.bag.reader import bag_custom_data
    from xirvio_ros.ros.live import wait_until_settled
    from xirvio_ros.ros.recorder import Recorder

    extrinsic = bag_custom_data(live_bag)['xirvio.extrinsic']
    node = live_ros.start(live_ros.node_command(live_model, extrinsic))
    try:
        with Recorder(live_ros.OUTPUTS) as rec:
            live_ros.wait_matched(rec, '/xirvio/odom')
            before = rss_mb(node.pid)
            sent = flood_imu(live_ros.IMU_TOPIC, seconds=2.0, rate_hz=10_000)
            time.sleep(1.0)
            grown = rss_mb(node.pid) - before
            assert node.poll() is None, 'the node exited during the flood'
            done = subprocess.run(
                live_ros.play_command(live_bag, '--rate', '2', '--wait-for-subscribers', '2'),
                capture_output=True, text=True, timeout=120,
            )  # fmt: skip
            assert done.returncode == 0, done.stderr
            wait_until_settled(rec, '/xirvio/odom', threading.Event(), quiet_s=1.5)
    finally:
        status, out, _ = live_ros.stop(node)
    assert status == 0 and 'Traceback' not in out and '[FATAL]' not in out, out
    assert sent >= 10_000, sent
    assert grown < 300, grown
    assert len(rec.decoded('/xirvio/odom')) > 20, out
