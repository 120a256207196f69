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
Fault class: silent empty results (issue 34, item 5); every shortfall says why.

``xirvio replay`` of the shared 12-frame bag (10 Hz, a window of 3 steps: 9 estimates) with its
images cut, their stamps repeated, turned back, jumped back, before 1970 or 1 s apart: the
summary counts each reason, 0 estimates is exit 1 with one line giving them (``--allow-empty``
accepts it). Ground truth that is no pose is dropped and counted, never a NaN metric; intrinsics
and model metadata that are not plausible for the network are refused at load.
"""

from pathlib import Path

from faultkit import altered_model, replay_fails, rewrite_bag, run_replay, with_value
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from xirvio_ros.bag.reader import bag_topics, iter_raw, read_topics
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import stamp_ns
from xirvio_ros.modelfile.load import read_metadata


IMAGE = '/kitti/camera_color_left/image_raw'
IMU = '/kitti/oxts/imu'
INFO = '/kitti/camera_color_left/camera_info'
GT = '/kitti/ground_truth/odom'
#: The topics whose messages carry a header stamp, and their types.
STAMPED = {IMAGE: ts.IMAGE, IMU: ts.IMU, INFO: ts.CAMERA_INFO, GT: ts.ODOMETRY}


def _first_image_ns(bag: Path) -> int:
    return stamp_ns(read_topics(bag, [IMAGE])[IMAGE][0][1].header)


def _restamp(topics, stamp):
    """Return a change that sets the stamp of ``topics``' messages to ``stamp(topic, i, t)``."""

    def change(topic: str, index: int, raw: bytes) -> bytes:
        if topic not in topics:
            return raw
        msg = ts.deserialize(raw, STAMPED[topic])
        t = stamp(topic, index, stamp_ns(msg.header))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        return ts.serialize(msg, STAMPED[topic])

    return change


def _first_images(src: Path, dst: Path, keep: int) -> Path:
    """Copy the bag ``src`` to ``dst`` with only its first ``keep`` images (all else kept)."""
    have = bag_topics(src)
    seen = 0
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            t: writer.add_connection(
                t, i.msgtype, typestore=ts.TYPESTORE, offered_qos_profiles=i.qos
            )
            for t, i in have.items()
        }
        for topic, _, t_log, raw in iter_raw(src):
            if topic == IMAGE:
                seen += 1
                if seen > keep:
                    continue
            writer.write(conns[topic], t_log, raw)
    return dst


def _empty_line(xirvio, bag: Path, model: Path, tmp_path: Path, *parts: str) -> str:
    """Replay ``bag``: exit 1 with one line saying there are no estimates, and why."""
    line = replay_fails(xirvio, bag, model, tmp_path, f'{bag}: no estimates from', *parts)
    assert 'pass --allow-empty' in line, line
    return line


# Too few frames --------------------------------------------------------------------------------


@pytest.mark.parametrize('images', [1, 3])
def test_too_few_images_is_exit_1_saying_so(xirvio, synth_bag, tiny_model, tmp_path, images):
    # Issue 34: "exits 0 with 0 estimates and no reason for a bag of one or three images".
    bag = _first_images(synth_bag, tmp_path / 'bag', images)
    _empty_line(xirvio, bag, tiny_model, tmp_path,
                f'no estimates from {images} image(s): too few frames: {images} image(s), the '
                'first estimate needs 4')  # fmt: skip


def test_allow_empty_accepts_no_estimates_and_still_says_why(
    xirvio, synth_bag, tiny_model, tmp_path
):
    bag = _first_images(synth_bag, tmp_path / 'bag', 2)
    rc, out, err = xirvio('replay', bag, '--model', tiny_model, '--quiet', '--allow-empty')
    assert rc == 0 and err == '', err
    assert '0 estimates' in out and '0 of the 0 estimates the 2 images allow: too few' in out, out


# Stamps --------------------------------------------------------------------------------------


def test_repeated_image_stamps_are_counted_and_an_empty_result_says_so(
    xirvio, synth_bag, tiny_model, tmp_path
):
    # Issue 34: every image stamped as the first gave 0 estimates and "0 dropped".
    t0 = _first_image_ns(synth_bag)
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _restamp({IMAGE}, lambda _, i, t: t0))
    line = _empty_line(xirvio, bag, tiny_model, tmp_path,
                       '11 image(s) dropped (image: stamp not after the previous)')  # fmt: skip
    assert 'too few frames' not in line, line


def test_image_stamps_before_1970_are_dropped_and_counted(xirvio, synth_bag, tiny_model, tmp_path):
    def before_1970(topic: str, index: int, t: int) -> int:
        return -t if topic != IMAGE or index < 6 else t  # the first 6 images only

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _restamp({IMAGE}, before_1970))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    assert rc == 0, err
    assert '6 message(s) dropped where they entered: 6 image: stamp negative' in out, out
    assert '6 image(s) dropped (image: stamp negative)' in out, out


def test_image_stamps_jumping_back_restart_and_say_so(xirvio, synth_bag, tiny_model, tmp_path):
    def back(topic: str, index: int, t: int) -> int:  # the images from the 7th on: 5 s back
        return t - 5_000_000_000 if index >= 6 else t

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _restamp({IMAGE}, back))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    assert rc == 0, err
    assert 'restart(s) at identity: the image stamps jumped back more than 1 s' in out, out


def test_image_stamps_going_backwards_say_why(xirvio, synth_bag, tiny_model, tmp_path):
    t0 = _first_image_ns(synth_bag)

    def backwards(topic: str, index: int, t: int) -> int:  # each 0.1 s before the one before
        return t0 + (11 - index) * 100_000_000

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _restamp({IMAGE}, backwards))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    assert rc == 0, err
    assert '3 of the 9 estimates the 12 images allow: 4 image(s) dropped (image: stamp not ' in out
    assert '1 restart(s) at identity' in out, out


def test_a_camera_at_1_hz_says_its_rate_is_far_from_the_models(
    xirvio, synth_bag, tiny_model, tmp_path
):
    # Issue 34: "for a camera at 1 Hz ... the summary says 0 dropped".
    t0 = _first_image_ns(synth_bag)
    slow = _restamp(set(STAMPED), lambda _, i, t: t0 + 10 * (t - t0))  # all ten times slower
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', slow)
    _empty_line(xirvio, bag, tiny_model, tmp_path,
                "a rate far from the model's: 11 gap(s) in the image stamps (median 1.000 s, more "
                "than 3 of the model's 0.100 s frame intervals)")  # fmt: skip


def test_the_runtime_counts_the_gaps_of_a_1_hz_camera_for_the_diagnostics(
    tiny_model, synth_bag, synth_camera
):
    from bag_events import bag_events, feed
    from xirvio_ros.runtime.status import diagnostics_summary
    from xirvio_ros.runtime.worker import RuntimeConfig, VioRuntime

    runtime = VioRuntime(RuntimeConfig(tiny_model, threaded=False, camera=synth_camera))
    t0 = bag_events(synth_bag)[0][1]
    for kind, t, value in bag_events(synth_bag):
        feed(runtime, kind, t0 + 10 * (t - t0), value)
        assert runtime.poll() == []
    stats = runtime.stats()
    runtime.close()
    level, message, values = diagnostics_summary(stats, 0.1, 0.1)
    assert stats.gap_steps == 11 and values['gaps (steps over 3 frame intervals)'] == '11'
    assert level == 'WARN' and 'images come every 1.000 s' in message, message


# Ground truth ------------------------------------------------------------------------------


def _truth_change(index: int, edit):
    def change(topic: str, i: int, raw: bytes) -> bytes:
        if topic != GT or i != index:
            return raw
        msg = ts.deserialize(raw, ts.ODOMETRY)
        edit(msg.pose.pose)
        return ts.serialize(msg, ts.ODOMETRY)

    return change


def _nan_position(pose) -> None:
    pose.position.x = float('nan')


def _zero_quaternion(pose) -> None:
    pose.orientation.x = pose.orientation.y = pose.orientation.z = pose.orientation.w = 0.0


@pytest.mark.parametrize(
    ('edit', 'reason'),
    [
        (_nan_position, 'truth: pose not finite'),
        (_zero_quaternion, 'truth: quaternion norm not 1'),
    ],
    ids=['nan', 'zero_quaternion'],
)
def test_ground_truth_that_is_no_pose_is_dropped_not_a_nan_metric(
    xirvio, synth_bag, tiny_model, tmp_path, edit, reason
):
    # Issue 34: "NaN or a zero quaternion in the ground truth prints NaN metrics".
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _truth_change(6, edit))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    assert rc == 0, err
    assert f'1 message(s) dropped where they entered: 1 {reason}' in out, out
    metrics = next(x for x in out.splitlines() if 'against the ground truth' in x)
    assert 'nan' not in metrics and '(11 frames' in metrics, metrics  # 12 truths, 1 dropped


# Intrinsics that are no camera's -------------------------------------------------------------


def _info_k(fx: float, only: int | None = None):
    """Return a change that sets fx and fy of every CameraInfo's K (or of the ``only``-th)."""

    def change(topic: str, index: int, raw: bytes) -> bytes:
        if topic != INFO or (only is not None and index != only):
            return raw
        msg = ts.deserialize(raw, ts.CAMERA_INFO)
        k = np.array(msg.k, dtype=np.float64)
        k[0] = k[4] = fx
        msg.k = k
        return ts.serialize(msg, ts.CAMERA_INFO)

    return change


def test_camera_info_focal_lengths_of_1e_300_px_are_refused():
    # Issue 34: "A CameraInfo or camera_k with focal lengths of 1e-300 px is accepted".
    from xirvio_ros.core.camera import kitti_camera
    from xirvio_ros.messages import build as m
    from xirvio_ros.messages.convert import BadMessageError, camera_info_intrinsics

    for fx in (1e-300, 0.5, 2e6):
        proj = np.hstack([kitti_camera().k, np.zeros((3, 1))])
        msg = m.camera_info(m.rosbags_types(), 5, 'cam', (376, 1241), proj)
        msg.k = np.array([fx, 0, 600, 0, fx, 180, 0, 0, 1], dtype=np.float64)
        with pytest.raises(BadMessageError, match='expected 1 to 1e[+]06 px') as bad:
            camera_info_intrinsics(msg, '/cam/camera_info')
        assert bad.value.reason == 'camera_info: focal length outside 1..1e+06 px'


@pytest.mark.parametrize('k', [[1e-300, 1e-300, 60.0, 30.0], [0.5, 100.0, 60.0, 30.0]])
def test_camera_k_and_intrinsics_of_no_camera_are_refused(xirvio, synth_bag, tiny_model, k):
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.runtime.camera_source import camera_k_parameter

    with pytest.raises(XirvioError, match='from 1 to 1e[+]06 px'):
        camera_k_parameter(k)
    xirvio.fails('replay', synth_bag, '--model', tiny_model, '--quiet', '--intrinsics',
                 ','.join(map(str, k)), match='from 1 to 1e+06 px')  # fmt: skip


def test_a_bag_whose_camera_infos_are_all_no_camera_names_the_last(
    xirvio, synth_bag, tiny_model, tmp_path
):
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _info_k(1e-300))
    line = replay_fails(xirvio, bag, tiny_model, tmp_path, f'{bag}: no usable '
                        f'sensor_msgs/CameraInfo on {INFO}: 12 refused (the last: {bag}: {INFO} '
                        'at stamp')  # fmt: skip
    assert 'focal lengths fx 1e-300, fy 1e-300 px' in line, line


def test_one_camera_info_of_no_camera_mid_bag_is_dropped_and_the_camera_kept(
    xirvio, synth_bag, tiny_model, tmp_path
):
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _info_k(1e-300, only=5))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    assert rc == 0, err
    assert ' 9 estimates' in out, out
    assert '1 message(s) dropped where they entered: 1 camera_info: focal length outside' in out


# Model metadata against the network ----------------------------------------------------------


def _consistent(meta: dict, changes: dict) -> dict:
    for key, value in changes.items():
        meta = with_value(meta, key, value)
    return meta


@pytest.mark.parametrize(
    ('changes', 'said'),
    [
        ({'variant': 's', 'config.variant': 's'},
         "config.feature_width is 32, expected 256 (variant 's')"),
        ({'config.hidden_width': 128}, "config.hidden_width is 128, expected 64 (variant 'tiny')"),
        ({'image_size': [128, 256], 'config.image_hw': [128, 256], 'camera.size': [128, 256]},
         "says image_size [128, 256] (variant 'tiny'), but the network inside has [256, 512]"),
    ],
    ids=['variant', 'hidden_width', 'image_size'],
)  # fmt: skip
def test_metadata_that_is_not_the_networks_is_refused(
    xirvio, synth_bag, tiny_model, tmp_path, changes, said
):
    # Issue 34: "a model whose metadata claims another variant or image size (consistently) is
    # accepted and gives other estimates".
    _, meta = read_metadata(tiny_model)
    bad = altered_model(tiny_model, tmp_path / 'claims.ts', _consistent(meta, changes))
    line = replay_fails(xirvio, synth_bag, bad, tmp_path, f'{bad}: xirvio.json', said)
    assert 'export the model again' in line, line


def test_the_variant_architectures_are_the_model_presets():
    from xirvio_ros.model.config import preset, VARIANTS
    from xirvio_ros.modelfile.load import VARIANT_ARCHITECTURES

    assert set(VARIANT_ARCHITECTURES) == set(VARIANTS)
    for variant, numbers in VARIANT_ARCHITECTURES.items():
        cfg = preset(variant).to_dict()
        assert {key: cfg[key] for key in numbers} == numbers, variant
