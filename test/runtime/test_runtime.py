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

"""The runtime on real inputs: offline equivalence and every fault case."""

from bag_events import bag_camera, bag_events, feed
import numpy as np
import pytest
import torch
from xirvio_ros.bag.reader import read_topics
from xirvio_ros.bag.replay import replay, static_transforms
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import se3_inverse
from xirvio_ros.core.names import BASE_FRAME
from xirvio_ros.learning.evaluate import step_owner, trajectory
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.windows import load_sequence
from xirvio_ros.messages import build as m
from xirvio_ros.messages.convert import image_to_numpy
from xirvio_ros.modelfile.load import load_exported
from xirvio_ros.runtime.extrinsic import static_lookup
from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime


IMAGE = '/kitti/camera_color_left/image_raw'
IMU = '/kitti/oxts/imu'
INFO = '/kitti/camera_color_left/camera_info'


_messages = bag_events


#: The synthetic bag's camera, given to every runtime here (set by ``_bag_camera``).
CAMERA: dict = {}


@pytest.fixture(scope='module', autouse=True)
def _bag_camera(synth_bag):
    CAMERA['synth'] = bag_camera(synth_bag)


def _run(model, events, **cfg):
    runtime = VioRuntime(
        RuntimeConfig(model, seed=0, threaded=False, camera=CAMERA['synth'], **cfg)
    )
    estimates = []
    for kind, t, value in events:
        feed(runtime, kind, t, value)
        estimates += runtime.poll()
    runtime.close()
    return runtime, estimates


def test_replay_equals_offline_evaluation(tiny_model, synth_bag, synth_odometry, tmp_path):
    summary = replay(synth_bag, tiny_model, tmp_path / 'out', progress=False)
    module, meta = load_exported(tiny_model)
    settings = FlowSettings.of_model(meta['config'], meta['flow_backend']['preset'])
    assert settings.view_hw is not None  # the warp from calib.txt, as replay's from CameraInfo
    seq = load_sequence(synth_odometry, '00', settings, cache_dir=tmp_path / 'c', progress=False)
    with torch.no_grad():
        vis = module.encode_flow(torch.from_numpy(np.asarray(seq.flows, np.float32)))
        imu = torch.from_numpy(seq.imu)
        windows = seq.steps - 2
        poses = []
        for w in range(windows):
            torch.manual_seed(w)  # the runtime seeds seed + inference index, seed 0
            pose, *_ = module.infer(
                vis[None, w:][:, :3], imu[None, w:][:, :3], meta['iterations_trained'], 1
            )
            poses.append(pose[0].numpy())
    owner, index = step_owner(windows, 3)
    rel = np.stack(poses)[owner, index]
    cam = trajectory(rel, np.eye(4))
    lookup = static_lookup(static_transforms(synth_bag))
    t_base_cam = lookup(BASE_FRAME, 'camera_color_left_optical_frame')
    offline_base = t_base_cam @ cam @ se3_inverse(t_base_cam)
    online = [p for e in summary.estimates for _, p in (e.extra or [(e.t_ns, e.pose)])]
    assert len(online) == offline_base.shape[0] - 1 == 11
    np.testing.assert_allclose(np.stack(online), offline_base[1:], atol=1e-4)
    out = read_topics(tmp_path / 'out', ['/xirvio/odom', '/xirvio/policy_weights', '/tf'])
    assert len(out['/xirvio/odom']) == len(summary.estimates) == 9
    stamps = [t for t, _ in out['/xirvio/odom']]
    assert stamps == sorted(stamps) and [t for t, _ in out['/xirvio/policy_weights']] == stamps
    last_odom = out['/xirvio/odom'][-1][1]
    np.testing.assert_array_equal(
        last_odom.pose.covariance.reshape(6, 6), summary.estimates[-1].pose_cov
    )
    w = out['/xirvio/policy_weights'][-1][1].vector
    np.testing.assert_allclose([w.x, w.y, w.z], summary.estimates[-1].weights)


def test_engine_infers_through_the_one_inference_path(tiny_model):
    from xirvio_ros.modelfile.infer import infer_draws
    from xirvio_ros.runtime.engine import Engine

    engine = Engine(tiny_model, 'cpu', warmup=False)
    module, _ = load_exported(tiny_model)
    gen = torch.Generator().manual_seed(0)
    vis = torch.randn(engine.steps, engine.width, generator=gen)
    imu = torch.randn(engine.steps, engine.k, 6, generator=gen)
    torch.manual_seed(3)
    got = engine.infer(vis, imu.numpy(), 4, 5)
    torch.manual_seed(3)
    want = infer_draws(module, vis[None], imu[None], 4, 5)
    assert got.poses.shape == (1, 5, engine.steps, 6) and engine.timing.infer_ms > 0
    np.testing.assert_allclose(got.poses, want.poses, atol=1e-5)  # frozen against not
    np.testing.assert_array_equal(got.selected, want.selected)
    assert got.covariance[0, -1].trace() > 0  # five draws spread


def test_duplicates_are_dropped_and_change_nothing(tiny_model, synth_bag):
    events = _messages(synth_bag)
    _, clean = _run(tiny_model, events)
    runtime, doubled = _run(tiny_model, [e for e in events for _ in range(2)])
    st = runtime.stats()
    imu = sum(kind == 'imu' for kind, _, _ in events)
    assert st.duplicate_images == 12 and st.duplicate_imu == imu
    np.testing.assert_allclose([e.pose for e in doubled], [e.pose for e in clean], atol=1e-6)


def test_images_before_their_imu_wait_for_it(tiny_model, synth_bag):
    events = _messages(synth_bag)
    _, clean = _run(tiny_model, events)
    # Every image arrives 0.05 s of IMU early: the synchroniser holds it until the IMU covers it.
    early = sorted(events, key=lambda e: e[1] - (50_000_000 if e[0] == 'image' else 0))
    runtime, got = _run(tiny_model, early)
    np.testing.assert_allclose([e.pose for e in got], [e.pose for e in clean], atol=1e-6)
    assert runtime.stats().late_images == 0


def test_shuffled_arrival_never_fails(tiny_model, synth_bag):
    events = _messages(synth_bag)
    rng = np.random.default_rng(0)
    blocks = [events[i:][:8] for i in range(0, len(events), 8)]
    shuffled = [
        e
        for b in blocks
        for e in rng.permutation(len(b)).tolist() and [b[j] for j in rng.permutation(len(b))]
    ]
    runtime, got = _run(tiny_model, shuffled)
    st = runtime.stats()
    assert st.errors == 0 and len(got) >= 5
    assert all(np.isfinite(e.pose).all() for e in got)


def test_imu_gap_marks_degraded_steps(tiny_model, synth_bag):
    events = _messages(synth_bag)
    t0 = events[0][1]
    gap = [e for e in events if not (e[0] == 'imu' and t0 + 400_000_000 < e[1] < t0 + 650_000_000)]
    runtime, got = _run(tiny_model, gap)
    assert runtime.stats().degraded_steps >= 2 and any(e.degraded for e in got)
    assert len(got) == 9


def test_nan_imu_is_counted_and_survived(tiny_model, synth_bag):
    events = _messages(synth_bag)
    bad = [
        (k, t, np.full(6, np.nan)) if k == 'imu' and i % 7 == 3 else (k, t, v)
        for i, (k, t, v) in enumerate(events)
    ]
    runtime, got = _run(tiny_model, bad)
    assert runtime.stats().invalid_imu > 10 and len(got) == 9
    assert all(np.isfinite(e.pose).all() for e in got)


def test_bag_loop_resets(tiny_model, synth_bag):
    events = _messages(synth_bag)
    runtime, got = _run(tiny_model, events + events)
    assert runtime.stats().resets == 1
    assert len(got) == 18
    # After the reset the odometry starts again at identity: the second pass repeats the first
    # up to the noise draws, which continue (seed + inference index).
    first, second = got[:9], got[9:]
    assert np.linalg.norm(second[0].pose[:3, 3]) < 3 * np.linalg.norm(first[-1].pose[:3, 3]) + 1
    assert second[0].t_ns == first[0].t_ns


def test_wrong_encoding_is_a_clear_error():
    msg = m.image(m.rosbags_types(), 5, 'cam', np.zeros((4, 6), np.uint8))
    msg.encoding = '32FC1'
    with pytest.raises(XirvioError, match="encoding '32FC1' is not supported"):
        image_to_numpy(msg)


def test_corrupt_or_missing_model(tmp_path):
    with pytest.raises(XirvioError, match='model file not found'):
        VioRuntime(RuntimeConfig(tmp_path / 'none.ts', threaded=False))
    bad = tmp_path / 'bad.ts'
    bad.write_bytes(b'\x00' * 100)
    with pytest.raises(XirvioError, match='not a TorchScript model'):
        VioRuntime(RuntimeConfig(bad, threaded=False))


def test_threaded_worker_delivers_estimates(tiny_model, synth_bag):
    import threading

    got, done = [], threading.Event()

    def collect(e):
        got.append(e)
        if len(got) >= 3:
            done.set()

    import time

    runtime = VioRuntime(
        RuntimeConfig(tiny_model, seed=0, camera=CAMERA['synth']), on_estimate=collect
    )
    for kind, t, value in _messages(synth_bag):
        feed(runtime, kind, t, value)
        if kind == 'image':
            time.sleep(0.1)  # a 10 Hz camera
    assert done.wait(30)
    st = runtime.stats()
    runtime.close()
    assert st.estimates + st.dropped_frames >= 3 and st.errors == 0


def test_imu_without_images_keeps_bounded_memory():
    from xirvio_ros.runtime.sync import Synchronizer

    sync = Synchronizer()
    for i in range(20_000):  # 100 s at 200 Hz
        sync.add_imu(i * 5_000_000, np.zeros(6))
    assert sync.buffered_imu <= 1002
    sync.add_image(20_000 * 5_000_000 - 10_000_000, np.zeros((4, 4), np.uint8))
    (item,) = sync.ready()
    assert item.imu_t_ns.size >= 1
