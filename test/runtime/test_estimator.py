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


"""The estimator tells the truth: consecutive windows, gaps, errors, frames, covariance."""

import time

from bag_events import bag_camera, bag_events, feed
import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.runtime.status import diagnostics_summary
from xirvio_ros.runtime.sync import IMU_KEEP_NS, Synchronizer
from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime


#: The timing-sensitive tests (capacity, overload) run on the xdist worker of the live node
#: tests; the rest are not timed and run anywhere.
REALTIME = pytest.mark.xdist_group('realtime')


IMAGE = '/kitti/camera_color_left/image_raw'
IMU = '/kitti/oxts/imu'
#: The IMU turned x up, y right, z forward (as EuRoC's): columns are its axes in base_link.
R_BASE_IMU_X_UP = np.array([[0.0, 0, 1], [0, -1, 0], [1, 0, 0]])


@pytest.fixture(scope='module')
def events(synth_bag):
    return bag_events(synth_bag)


#: The synthetic bag's camera, given to every runtime here (set by ``_bag_camera``).
CAMERA: dict = {}


@pytest.fixture(scope='module', autouse=True)
def _bag_camera(synth_bag):
    CAMERA['synth'] = bag_camera(synth_bag)


def _run(model, events, timings=None, sync=None, **cfg):
    runtime = VioRuntime(
        RuntimeConfig(model, seed=0, threaded=False, camera=CAMERA['synth'], **cfg)
    )
    if sync is not None:  # a synchroniser of other limits, before any input
        runtime.sync = sync
    estimates = []
    for kind, t, value in events:
        feed(runtime, kind, t, value)
        began = time.perf_counter()
        got = runtime.poll()
        if got and timings is not None:
            timings.append(time.perf_counter() - began)
        estimates += got
    runtime.close()
    return runtime, estimates


@pytest.fixture(scope='module')
def clean_steady(steady_model, events):
    return _run(steady_model, events)


@pytest.fixture(scope='module')
def clean_tiny(tiny_model, events):
    return _run(tiny_model, events)


def _path(estimates):
    """Return ``{t_ns: position}`` after every integrated step."""
    return {t: p[:3, 3] for e in estimates for t, p in (e.extra or [(e.t_ns, e.pose)])}


def _distance(path):
    stamps = sorted(path)
    pos = np.array([path[t] for t in stamps])
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    first = np.linalg.norm(path[stamps[0]])  # from the origin, the first frame
    return dict(zip(stamps, first + np.concatenate([[0.0], np.cumsum(steps)]), strict=True))


def _image_times(events):
    return [t for k, t, _ in events if k == 'image']


@REALTIME
def test_twice_the_capacity_keeps_the_replay_estimates(steady_model, events, clean_steady):
    _, reference = clean_steady  # every frame inferred, as xirvio replay does
    ref = _path(reference)
    dist = _distance(ref)
    kept = []

    def slow_publisher(est):  # inference and publishing take at least 0.2 s a frame
        kept.append(est)
        time.sleep(0.2)

    runtime = VioRuntime(
        RuntimeConfig(steady_model, seed=0, camera=CAMERA['synth']), on_estimate=slow_publisher
    )
    for kind, t, value in events:  # a 10 Hz camera: at least twice what the node can infer
        if kind == 'image':
            time.sleep(0.1)
        feed(runtime, kind, t, value)
    deadline = time.monotonic() + 60
    while runtime.stats().processed + runtime.stats().errors < 12 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    st = runtime.stats()
    runtime.close()
    assert st.errors == 0 and st.skipped_inferences >= 1 and len(kept) >= 2
    if st.dropped_frames == 0:
        assert sum(e.steps for e in kept) == 11  # every step integrated once
    for e in kept:
        assert np.linalg.norm(e.pose[:3, 3] - ref[e.t_ns]) <= 0.02 * dist[e.t_ns]


def test_forward_jump_starts_a_new_window(steady_model, events, clean_steady):
    t = _image_times(events)
    gap = [e for e in events if not (e[0] == 'image' and t[3] < e[1] < t[8])]  # 0.5 s gap
    runtime, got = _run(steady_model, gap)
    _, clean = clean_steady
    st = runtime.stats()
    assert st.window_restarts == 1 and st.bridged_steps == 1
    after = [e for e in got if e.t_ns > t[3]]
    assert after[0].bridged and after[0].degraded and after[0].steps == 4  # bridge + 3 steps
    # Bridged with the last velocity: the same distance, not one 0.5 s model step.
    end, ref = got[-1].pose[:3, 3], clean[-1].pose[:3, 3]
    assert np.linalg.norm(end - ref) < 0.05 * np.linalg.norm(ref)


def test_processing_error_keeps_the_pose(steady_model, events, clean_steady):
    t = _image_times(events)
    broken = [
        (k, ts, np.zeros((0, 0), np.uint8) if k == 'image' and ts == t[6] else v)
        for k, ts, v in events
    ]
    runtime, got = _run(steady_model, broken)
    _, clean = clean_steady
    st = runtime.stats()
    assert st.errors == 1 and st.resets == 0 and 'intrinsics are for' in st.last_error
    x = [e.pose[0, 3] for e in got]
    assert x == sorted(x)  # no jump back to the origin
    assert any(e.degraded and e.bridged for e in got)
    end, ref = got[-1].pose[:3, 3], clean[-1].pose[:3, 3]
    assert np.linalg.norm(end - ref) < 0.05 * np.linalg.norm(ref)


@pytest.mark.filterwarnings('ignore:overflow encountered in cast:RuntimeWarning')
def test_non_finite_estimate_is_never_published(tiny_model, events):
    t = _image_times(events)
    huge = np.array([1e39, 0, 9.8, 0, 0, 0])  # finite in float64, inf in the model's float32
    # No physical sample: the synchroniser drops it (issue 20). One without an acceleration
    # limit (finite samples only) lets it through to the guard.
    unlimited = Synchronizer(max_accel_mps2=np.inf)
    bad = [(k, ts, huge if k == 'imu' and t[5] < ts < t[7] else v) for k, ts, v in events]
    runtime, got = _run(tiny_model, bad, sync=unlimited)
    assert runtime.sync.stats.invalid_imu == 0  # every sample reached the estimator
    st = runtime.stats()
    assert st.nonfinite_estimates >= 1 and st.errors == 0
    assert got and all(np.isfinite(e.pose).all() and np.isfinite(e.pose_cov).all() for e in got)
    assert any(e.degraded for e in got)


def test_imu_buffer_is_bounded_when_images_stop_after_a_release():
    sync = Synchronizer()
    period = 5_000_000  # 200 Hz
    for i in range(41):
        sync.add_imu(i * period, np.zeros(6))
    sync.add_image(100_000_000, np.zeros((4, 4), np.uint8))
    sync.add_image(200_000_000, np.zeros((4, 4), np.uint8))
    assert len(sync.ready()) == 2
    for i in range(41, 20_000):  # 100 s more IMU, no image
        sync.add_imu(i * period, np.zeros(6))
    assert sync.buffered_imu <= IMU_KEEP_NS // period + 2


def test_mc_selected_is_the_iteration_most_draws_chose(tiny_model, events, clean_tiny):
    _, one = clean_tiny
    _, got = _run(tiny_model, events, mc_samples=4)
    for e in got:
        assert e.selected_per_draw.shape == (4,) and e.rel_cam_draws.shape == (4, 6)
        counts = np.bincount(e.selected_per_draw)
        assert e.selected == int(np.flatnonzero(counts == counts.max())[0])
        np.testing.assert_allclose(e.rel_cam, e.rel_cam_draws.mean(axis=0), atol=1e-12)
    # The spread of the draws adds to the floor, the only covariance of a single draw.
    assert np.trace(got[-1].pose_cov) > np.trace(one[-1].pose_cov)
    assert one[-1].selected_per_draw.shape == (1,)


def test_degraded_steps_inflate_the_covariance(steady_model, events, clean_steady):
    t0 = events[0][1]
    gap = [e for e in events if not (e[0] == 'imu' and t0 + 400_000_000 < e[1] < t0 + 650_000_000)]
    runtime, got = _run(steady_model, gap)
    _, clean = clean_steady
    assert runtime.stats().degraded_steps >= 2 and any(e.degraded for e in got)
    assert np.trace(got[-1].pose_cov) > 5 * np.trace(clean[-1].pose_cov)


def test_late_extrinsic_re_expresses_the_path(steady_model, events):
    from xirvio_ros.core.geometry import make_pose

    t_base_cam = make_pose(np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]]), [1.2, -0.3, 0.8])
    _, known = _run(steady_model, events, t_base_cam=tuple(map(tuple, t_base_cam)))
    runtime = VioRuntime(
        RuntimeConfig(steady_model, seed=0, threaded=False, camera=CAMERA['synth'])
    )
    got, images = [], 0
    for kind, t, value in events:
        if kind == 'image':
            images += 1
            if images == 7:
                runtime.set_extrinsic(t_base_cam)
        feed(runtime, kind, t, value)
        got += runtime.poll()
    runtime.close()
    assert [e.extrinsic_changed for e in got].count(True) == 1
    np.testing.assert_allclose(got[-1].pose, known[-1].pose, atol=1e-9)


def test_imu_rotated_into_the_model_convention(tiny_model, events, clean_tiny):
    turned = [
        (k, t, np.concatenate([R_BASE_IMU_X_UP.T @ v[:3], R_BASE_IMU_X_UP.T @ v[3:]]))
        if k == 'imu'
        else (k, t, v)
        for k, t, v in events
    ]
    clean_runtime, clean = clean_tiny
    rows = tuple(map(tuple, R_BASE_IMU_X_UP))
    _, fixed = _run(tiny_model, turned, r_base_imu=rows)
    np.testing.assert_allclose([e.pose for e in fixed], [e.pose for e in clean], atol=1e-5)
    runtime, raw = _run(tiny_model, turned)  # the x-up IMU as it is: wrong, and said so
    assert not np.allclose([e.pose for e in raw], [e.pose for e in clean], atol=1e-5)
    assert any('sigma off' in w for w in runtime.stats().warnings)
    assert not any('sigma off' in w for w in clean_runtime.stats().warnings)


def test_imu_rotation_must_be_a_rotation(tiny_model):
    runtime = VioRuntime(RuntimeConfig(tiny_model, threaded=False))
    with pytest.raises(XirvioError, match='rotation matrix'):
        runtime.set_imu_rotation(np.diag([1.0, 1.0, -1.0]))


def _with_frames_between(events, per_frame):
    """Return ``events`` with ``per_frame - 1`` other images between each two (a faster camera)."""
    stamps = [t for k, t, _ in events if k == 'image']
    step = (stamps[1] - stamps[0]) // per_frame
    noise = np.random.default_rng(0)
    extra = [
        ('image', t + j * step, noise.integers(0, 255, v.shape, dtype=np.uint8))
        for k, t, v in events
        if k == 'image' and t != stamps[-1]
        for j in range(1, per_frame)
    ]
    return sorted(events + extra, key=lambda e: (e[1], e[0] == 'image'))


def test_a_30_hz_camera_uses_the_frames_at_the_trained_interval(tiny_model, events, clean_tiny):
    # Every third frame is the 10 Hz drive's; the two between are noise that would wreck the
    # flow: picked at the trained interval, the estimates are the 10 Hz run's, exactly.
    runtime, got = _run(tiny_model, _with_frames_between(events, 3))
    clean_runtime, clean = clean_tiny
    np.testing.assert_allclose([e.pose for e in got], [e.pose for e in clean], atol=1e-9)
    st = runtime.stats()
    assert st.camera_interval_s == pytest.approx(0.1 / 3, rel=0.01)
    assert st.frame_interval_s == pytest.approx(0.1) and st.trained_frame_interval_s == 0.1
    assert st.skipped_frames == 2 * (clean_runtime.stats().released - 1)
    assert st.processed == clean_runtime.stats().processed
    assert not any('slower' in w for w in st.warnings) and st.degraded_steps == 0
    _, every = _run(tiny_model, _with_frames_between(events, 3), frame_selection=False)
    assert not np.allclose(every[-1].pose, clean[-1].pose, atol=1e-3)  # the noise, used


def test_a_camera_slower_than_trained_degrades_every_step_and_says_both_rates(
    tiny_model, events, clean_tiny
):
    t0 = events[0][1]
    slow = [(k, t0 + (t - t0) * 2, v) for k, t, v in events]  # a 5 Hz camera
    runtime, got = _run(tiny_model, slow)
    st = runtime.stats()
    assert st.trained_frame_interval_s == pytest.approx(0.1)
    assert st.frame_interval_s == pytest.approx(0.2, rel=0.01) and st.skipped_frames == 0
    (warning,) = [w for w in st.warnings if 'slower' in w]
    assert '0.200 s (5.0 Hz)' in warning and '0.100 s (10.0 Hz)' in warning
    assert got and all(e.degraded for e in got[-3:])
    level, message, values = diagnostics_summary(st, 0.0, 0.0)
    assert level == 'WARN' and 'slower' in message
    assert values['trained frame interval [s]'] == '0.100'
    assert not any('slower' in w for w in clean_tiny[0].stats().warnings)


def test_flush_releases_the_last_image_without_imu():
    sync = Synchronizer()
    for i in range(21):
        sync.add_imu(i * 5_000_000, np.zeros(6))
    sync.add_image(50_000_000, np.zeros((4, 4), np.uint8))
    sync.add_image(150_000_000, np.zeros((4, 4), np.uint8))  # after the last IMU sample
    assert [f.t_ns for f in sync.ready()] == [50_000_000]
    (last,) = sync.ready(flush=True)
    assert last.t_ns == 150_000_000 and last.imu_missing


@REALTIME
def test_sustained_overload_drops_in_blocks_and_keeps_making_windows(steady_model, events):
    span = 12 * 100_000_000  # the fixture twice in a row: 24 frames at 10 Hz
    long = events + [(k, t + span, v) for k, t, v in events]
    _, reference = _run(steady_model, long)
    ref = _path(reference)
    kept = []

    def slow_publisher(est):  # far slower than a camera at 50 Hz
        kept.append(est)
        time.sleep(0.25)

    runtime = VioRuntime(
        RuntimeConfig(steady_model, seed=0, camera=CAMERA['synth']), on_estimate=slow_publisher
    )
    for kind, t, value in long:
        if kind == 'image':
            time.sleep(0.02)
        feed(runtime, kind, t, value)
    deadline = time.monotonic() + 60
    while runtime.queued_frames and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    st = runtime.stats()
    runtime.close()
    assert st.errors == 0 and st.dropped_frames >= 1 and st.bridged_steps >= 1
    assert len(kept) >= 2 and any(e.bridged for e in kept)
    assert all(np.isfinite(e.pose).all() for e in kept)
    last = kept[-1]  # bridged with the last velocity: close to the replay of every frame
    # Which frames the overload drops depends on thread timing; one drop pattern seen on a
    # loaded 2-core machine put the bridged end 10.6 % of the distance off, hence 20 %.
    off = np.linalg.norm(last.pose[:3, 3] - ref[last.t_ns])
    assert off < 0.2 * np.linalg.norm(ref[last.t_ns])


def test_a_10hz_imu_is_a_known_rate_and_only_a_real_gap_degrades(tiny_model, events):
    """KITTI raw synced drives have 10 Hz OXTS: their steps are not degraded, a gap is."""
    imu = [e for e in events if e[0] == 'imu']
    keep = {t for _, t, _ in imu[::10]}  # every tenth sample: 10 Hz
    slow = [e for e in events if e[0] != 'imu' or e[1] in keep]
    runtime, got = _run(tiny_model, slow)
    assert got and runtime.stats().degraded_steps == 0
    assert runtime.estimator.imu_gap_limit_ns == 150_000_000
    stamps = sorted(keep)
    gap = set(stamps[4:7])  # 0.4 s without IMU
    runtime, got = _run(tiny_model, [e for e in slow if e[0] != 'imu' or e[1] not in gap])
    assert got and runtime.stats().degraded_steps > 0
