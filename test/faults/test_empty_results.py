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
Fault class: silent empty results (issue 34, item 5). No run gives less than its input allows
without saying why.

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


def test_image_stamps_before_1970_are_dropped_and_counted(
    xirvio, synth_bag, tiny_model, tmp_path
):
    def before_1970(topic: str, index: int, t: int) -> int:
        return -t if topic != IMAGE or index < 6 else t  # the first 6 images only

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _restamp({IMAGE}, before_1970))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    print(out, err)
    assert rc == 0, err
    assert '6 message(s) dropped where they entered: 6 image: stamp negative' in out, out
    assert '6 image(s) dropped (image: stamp negative)' in out, out


def test_image_stamps_jumping_back_restart_and_say_so(xirvio, synth_bag, tiny_model, tmp_path):
    def back(topic: str, index: int, t: int) -> int:  # the images from the 7th on: 5 s back
        return t - 5_000_000_000 if index >= 6 else t

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _restamp({IMAGE}, back))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    print(out, err)
    assert rc == 0, err
    assert 'restart(s) at identity: the image stamps jumped back more than 1 s' in out, out


def test_image_stamps_going_backwards_say_why(xirvio, synth_bag, tiny_model, tmp_path):
    t0 = _first_image_ns(synth_bag)

    def backwards(topic: str, index: int, t: int) -> int:  # each 0.1 s before the one before
        return t0 + (11 - index) * 100_000_000

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _restamp({IMAGE}, backwards))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    print(out, err)
    assert False


def test_a_camera_at_1_hz_says_its_rate_is_far_from_the_models(
    xirvio, synth_bag, tiny_model, tmp_path
):
    # Issue 34: "for a camera at 1 Hz ... the summary says 0 dropped".
    t0 = _first_image_ns(synth_bag)
    slow = _restamp(set(STAMPED), lambda _, i, t: t0 + 10 * (t - t0))  # all ten times slower
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', slow)
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    print(out, err)
    assert False
