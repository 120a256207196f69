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

"""bag2kitti: the bags of kitti2bag and euroc2bag come back as the frames, poses and IMU."""

from pathlib import Path
import re

import cv2
import numpy as np
import pytest
import scipy.io
from xirvio_ros.app.cli import main
from xirvio_ros.bag.euroc2bag import R_BASE_BODY
from xirvio_ros.bag.reader import bag_topics, iter_raw
from xirvio_ros.bag.writer import add_topic, open_writer
from xirvio_ros.core.geometry import (
    make_pose,
    matrix_from_kitti_row,
    matrix_from_quat_xyzw,
    se3_exp,
    se3_inverse,
    se3_log,
    so3_log,
)
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts


SHARED = Path(__file__).resolve().parents[2].parent / 'shared' / 'data'
REAL = SHARED / 'kitti' / 'real'
MICRO = SHARED / 'euroc' / 'V1_01_easy_micro'
TRUTH = '/kitti/ground_truth/odom'
TYPES = m.rosbags_types()


def _run(capsys, *args):
    """Run ``xirvio ARGS --quiet``; return the status, stdout and stderr."""
    rc = main([*(str(a) for a in args), '--quiet'])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _bag2kitti(capsys, bag, out, *args):
    rc, printed, err = _run(capsys, 'bag2kitti', bag, '-o', out, *args)
    assert rc == 0, err
    return printed


def _refused(capsys, bag, out, *args):
    """Run bag2kitti expecting one error line and no output; return the line."""
    rc, _, err = _run(capsys, 'bag2kitti', bag, '-o', out, *args)
    assert rc == 1, err
    assert err.count('\n') == 1 and 'Traceback' not in err, err
    assert not Path(out).exists()
    return err.strip()


def _poses(path):
    """Return a KITTI pose file's poses ``[N, 4, 4]`` (an independent reader)."""
    rows = [[float(v) for v in line.split()] for line in Path(path).read_text().splitlines()]
    return matrix_from_kitti_row(np.array(rows))


def _imu(path):
    return scipy.io.loadmat(path)['imu_data_interp']


def _times_ns(path):
    return [round(float(v) * 1e9) for v in Path(path).read_text().split()]


def _angle(a, b):
    """Return the rotation angle [rad] between the rotations of poses ``a`` and ``b``."""
    return np.linalg.norm(so3_log(np.swapaxes(a[..., :3, :3], -1, -2) @ b[..., :3, :3]), axis=-1)


def _copy_bag(src, dst, change=lambda topic, i, raw: raw, extra=None, without=()):
    """
    Copy ``src`` to ``dst`` with ``change(topic, index, raw)`` on every message (None drops it).

    ``extra``: ``(topic, msgtype, [(t_ns, message), ...])`` written as a further topic;
    ``without``: topics left out.
    """
    counts = {}
    have = {t: i for t, i in bag_topics(src).items() if t not in without}
    with open_writer(dst) as writer:
        conns = {t: add_topic(writer, t, i.msgtype, i.qos) for t, i in have.items()}
        for topic, _, t_ns, raw in iter_raw(src, list(have)):
            index = counts[topic] = counts.get(topic, -1) + 1
            raw = change(topic, index, raw)
            if raw is not None:
                writer.write(conns[topic], t_ns, raw)
        if extra is not None:
            topic, kind, msgs = extra
            conn = add_topic(writer, topic, kind)
            for t_ns, msg in msgs:
                writer.write(conn, t_ns, ts.serialize(msg, kind))
    return dst


# The real KITTI 00 frames through kitti2bag and back -------------------------------------


@pytest.fixture(scope='module')
def kitti_round_trip(tmp_path_factory):
    if not REAL.is_dir():
        pytest.skip(f'the real KITTI 00 frames are not at {REAL}')
    base = tmp_path_factory.mktemp('kitti_round_trip')
    assert (
        main(['kitti2bag', str(REAL), '-o', str(base / 'bag'), '--frames', '0:30', '--quiet']) == 0
    )
    assert main(['bag2kitti', str(base / 'bag'), '-o', str(base / 'out'), '--quiet']) == 0
    return base / 'out'


def test_kitti_round_trip_gives_the_same_images(kitti_round_trip):
    folder = kitti_round_trip / 'sequences' / '00' / 'image_0'
    written = sorted(folder.iterdir())
    assert [p.name for p in written] == [f'{i:06d}.png' for i in range(30)]
    for path in written:
        original = cv2.imread(str(REAL / 'sequences' / '00' / 'image_0' / path.name), -1)
        assert np.array_equal(cv2.imread(str(path), -1), original), path.name


def test_kitti_round_trip_gives_the_same_poses_times_and_camera(kitti_round_trip):
    truth = _poses(REAL / 'poses' / '00.txt')[:30]
    expected = se3_inverse(truth[0]) @ truth  # the file's first pose is the identity to 1e-7
    got = _poses(kitti_round_trip / 'poses' / '00.txt')
    assert got.shape == (30, 4, 4)
    # The file's rotations have 7 digits, the bag's quaternions make them orthonormal, moving the
    # camera (1.3 m from base_link) by up to 1.2e-6 m: 1e-6 relative, 1e-6 m near the origin.
    np.testing.assert_allclose(got[:, :3, 3], expected[:, :3, 3], rtol=1e-6, atol=1e-6)
    assert _angle(got, expected).max() < 1e-6
    steps = se3_log(se3_inverse(got[:-1]) @ got[1:])
    steps_truth = se3_log(se3_inverse(truth[:-1]) @ truth[1:])
    np.testing.assert_allclose(steps, steps_truth, rtol=0, atol=1e-6)
    seq = kitti_round_trip / 'sequences' / '00'
    assert _times_ns(seq / 'times.txt') == _times_ns(REAL / 'sequences' / '00' / 'times.txt')[:30]
    p0 = re.search(r'^P0: (.*)$', (seq / 'calib.txt').read_text(), re.M).group(1).split()
    p0_real = re.search(r'^P0: (.*)$', (REAL / 'sequences/00/calib.txt').read_text(), re.M)
    k = np.array([float(v) for v in p0]).reshape(3, 4)[:, :3]
    k_real = np.array([float(v) for v in p0_real.group(1).split()]).reshape(3, 4)[:, :3]
    np.testing.assert_allclose(k, k_real, rtol=1e-12)


def test_kitti_round_trip_gives_the_same_imu(kitti_round_trip):
    got = _imu(kitti_round_trip / 'imus' / '00.mat')
    assert got.shape == (291, 6)  # (30 - 1) * 10 + 1
    np.testing.assert_allclose(got, _imu(REAL / 'imus' / '00.mat')[:291], rtol=0, atol=1e-12)


# The real EuRoC excerpt through euroc2bag and back ----------------------------------------


def _csv(path):
    lines = Path(path).read_text().splitlines()
    return [line.split(',') for line in lines if line.strip() and not line.startswith('#')]


def _t_bs(path):
    found = re.search(r'data:\s*\[([^\]]*)\]', Path(path).read_text())
    return np.array([float(v) for v in found.group(1).split(',')]).reshape(4, 4)


@pytest.fixture(scope='module')
def euroc_round_trip(tmp_path_factory):
    if not MICRO.is_dir():
        pytest.skip(f'the real EuRoC excerpt is not at {MICRO}')
    base = tmp_path_factory.mktemp('euroc_round_trip')
    gt = MICRO / 'groundtruth_tum.txt'
    assert (
        main(['euroc2bag', str(MICRO), '-o', str(base / 'bag'), '--gt', str(gt), '--quiet']) == 0
    )
    # The excerpt's ground truth is at 2 Hz: 0.5 s between its poses.
    args = ['bag2kitti', str(base / 'bag'), '-o', str(base / 'out'), '--max-gap-s', '0.5']
    assert main([*args, '--quiet']) == 0
    return base / 'out'


def test_euroc_round_trip_keeps_every_second_frame_undistorted(euroc_round_trip):
    rows = _csv(MICRO / 'mav0' / 'cam0' / 'data.csv')[::2]  # 20 Hz camera, 0.1 s frames
    seq = euroc_round_trip / 'sequences' / '00'
    stamps = [int(r[0]) for r in rows]
    assert _times_ns(seq / 'times.txt') == [t - stamps[0] for t in stamps]
    written = sorted((seq / 'image_0').iterdir())
    assert len(written) == len(rows) == 48
    k = np.array([[458.654, 0.0, 367.215], [0.0, 457.296, 248.375], [0.0, 0.0, 1.0]])
    d = np.array([-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05])
    for i in (0, 47):
        raw = cv2.imread(str(MICRO / 'mav0' / 'cam0' / 'data' / rows[i][1]), -1)
        expected = cv2.undistort(raw, k, d, None, k).astype(np.float64)
        got = cv2.imread(str(written[i]), -1).astype(np.float64)
        assert got.shape == raw.shape and np.abs(got - expected).mean() < 0.5
        assert np.abs(got - raw).mean() > 2.0  # undistorted, not copied
    p0 = re.search(r'^P0: (.*)$', (seq / 'calib.txt').read_text(), re.M).group(1).split()
    np.testing.assert_allclose(np.array([float(v) for v in p0]).reshape(3, 4)[:, :3], k)


def test_euroc_round_trip_gives_the_ground_truth_camera_poses(euroc_round_trip):
    t_body_cam = _t_bs(MICRO / 'mav0' / 'cam0' / 'sensor.yaml')
    truth = np.loadtxt(MICRO / 'groundtruth_tum.txt')
    t_world_cam = make_pose(matrix_from_quat_xyzw(truth[:, 4:]), truth[:, 1:4]) @ t_body_cam
    frames = np.array([int(r[0]) for r in _csv(MICRO / 'mav0' / 'cam0' / 'data.csv')[::2]])
    got = _poses(euroc_round_trip / 'poses' / '00.txt')
    # Frames 0, 5, 10, ... are within 10 us of the ground truth's stamps (TUM's 5 decimals).
    near = [int(np.argmin(np.abs(frames - round(t * 1e9)))) for t in truth[:, 0]]
    assert near == list(range(0, 48, 5))[: len(truth)] + [47] * (len(truth) - 10)
    expected = se3_inverse(t_world_cam[0]) @ t_world_cam
    np.testing.assert_allclose(got[near][:, :3, 3], expected[:, :3, 3], rtol=0, atol=1e-6)
    assert _angle(got[near], expected).max() < 1e-6
    assert np.abs(got[:, :3, 3]).max() < 0.01  # it stands still (2 mm), between them too


def test_euroc_round_trip_gives_the_imu_in_base_link(euroc_round_trip):
    rows = np.array([[float(v) for v in r] for r in _csv(MICRO / 'mav0' / 'imu0' / 'data.csv')])
    frames = np.array([int(r[0]) for r in _csv(MICRO / 'mav0' / 'cam0' / 'data.csv')[::2]])
    row_t = np.concatenate(
        [a + (b - a) * np.arange(10) // 10 for a, b in zip(frames[:-1], frames[1:], strict=True)]
        + [frames[-1:]]
    )
    t = rows[:, 0].astype(np.int64)
    at = [
        np.interp((row_t - t[0]).astype(float), (t - t[0]).astype(float), rows[:, c])
        for c in range(1, 7)
    ]
    gyro, accel = np.stack(at[:3], -1), np.stack(at[3:], -1)  # the csv: gyro, then accel
    expected = np.concatenate([accel @ R_BASE_BODY.T, gyro @ R_BASE_BODY.T], axis=-1)
    got = _imu(euroc_round_trip / 'imus' / '00.mat')
    assert got.shape == (471, 6)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    assert 9.6 < np.linalg.norm(got[:, :3], axis=1).mean() < 10.0  # gravity, at rest


# Reference poses and refusals, on the synthetic bag ----------------------------------------


def test_no_pose_topic_is_refused(capsys, synth_bag, tmp_path):
    bag = _copy_bag(synth_bag, tmp_path / 'bag', without=(TRUTH,))
    line = _refused(capsys, bag, tmp_path / 'out')
    assert f'{bag}: 0 nav_msgs/Odometry or ' in line
    assert 'a reference pose topic is needed: choose one with --gt-topic' in line
    empty = _copy_bag(synth_bag, tmp_path / 'empty', lambda t, i, raw: None if t == TRUTH else raw)
    line = _refused(capsys, empty, tmp_path / 'out')
    assert line.endswith(f'{empty}: no reference pose on {TRUTH}'), line


def test_a_gap_over_the_limit_drops_the_frames_and_counts_them(capsys, synth_bag, tmp_path):
    bag = _copy_bag(synth_bag, tmp_path / 'bag',
                    lambda t, i, raw: None if t == TRUTH and 4 <= i <= 7 else raw)  # fmt: skip
    printed = _bag2kitti(capsys, bag, tmp_path / 'out')
    assert '12 at the frame interval of 0.100 s, 8 kept' in printed, printed
    assert 'dropped 4: between reference poses more than 0.2 s apart' in printed, printed
    assert 'sequence 00: 4 frames' in printed and 'sequence 01: 4 frames' in printed, printed
    whole = tmp_path / 'whole'
    _bag2kitti(capsys, synth_bag, whole)
    full = _poses(whole / 'poses' / '00.txt')
    after = _poses(tmp_path / 'out' / 'poses' / '01.txt')
    np.testing.assert_allclose(after, se3_inverse(full[8]) @ full[8:], atol=1e-8)
    np.testing.assert_allclose(_poses(tmp_path / 'out' / 'poses' / '00.txt'), full[:4], atol=1e-12)
    imu = _imu(whole / 'imus' / '00.mat')
    np.testing.assert_allclose(_imu(tmp_path / 'out' / 'imus' / '01.mat'), imu[80:], atol=1e-12)
    # A longer limit interpolates across the gap: all 12 frames, one sequence.
    printed = _bag2kitti(capsys, bag, tmp_path / 'long', '--max-gap-s', '0.6')
    assert '12 kept' in printed and 'dropped' not in printed, printed


def _t_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _changing(topic, msgtype, edits, stamps):
    """Return a ``_copy_bag`` change applying ``edits[index](msg)`` to ``topic``'s messages."""

    def change(t, index, raw):
        if t != topic or index not in edits:
            return raw
        msg = ts.deserialize(raw, msgtype)
        stamps[index] = _t_ns(msg)
        edits[index](msg)
        return ts.serialize(msg, msgtype)

    return change


IMAGES = '/kitti/camera_color_left/image_raw'
IMU = '/kitti/oxts/imu'


@pytest.fixture(scope='module')
def whole(synth_bag, tmp_path_factory):
    """Return the synthetic bag converted as it is (one sequence of 12 frames)."""
    out = tmp_path_factory.mktemp('whole') / 'out'
    assert main(['bag2kitti', str(synth_bag), '-o', str(out), '--quiet']) == 0
    return out


def _same_frames(out, name, whole, frames):
    """Assert sequence ``name`` of ``out`` is ``whole``'s ``frames`` (poses from the first)."""
    folder = out / 'sequences' / name / 'image_2'
    assert len(list(folder.iterdir())) == len(frames)
    for k, i in enumerate(frames):
        got = cv2.imread(str(folder / f'{k:06d}.png'), -1)
        expected = cv2.imread(str(whole / 'sequences' / '00' / 'image_2' / f'{i:06d}.png'), -1)
        assert np.array_equal(got, expected), (name, k, i)
    full = _poses(whole / 'poses' / '00.txt')[frames]
    np.testing.assert_allclose(
        _poses(out / 'poses' / f'{name}.txt'), se3_inverse(full[0]) @ full, atol=1e-8
    )
    first, last = frames[0] * 10, frames[-1] * 10 + 1
    rows = _imu(whole / 'imus' / '00.mat')[first:last]
    np.testing.assert_allclose(_imu(out / 'imus' / f'{name}.mat'), rows, atol=1e-12)


def test_bad_images_drop_their_frames_and_split_the_sequence(capsys, synth_bag, whole, tmp_path):
    def short_data(msg):
        msg.data = msg.data[:-10]

    def fewer_rows(msg):  # a valid image, but not of the camera's size
        msg.height = 32
        msg.data = msg.data[: 32 * msg.step]

    stamps = {}
    change = _changing(IMAGES, ts.IMAGE, {3: short_data, 8: fewer_rows}, stamps)
    bag = _copy_bag(synth_bag, tmp_path / 'bag', change)
    printed = _bag2kitti(capsys, bag, tmp_path / 'out')
    assert '12 at the frame interval of 0.100 s, 10 kept' in printed, printed
    assert (
        'dropped 1 message: image: data 24566 bytes, expected step*height 24576; the first: '
        f'{IMAGES} at stamp {stamps[3]} ns: rgb8 image of width 128' in printed
    ), printed
    assert (
        'dropped 1 message: image: 128x32 px, the camera 128x64; the first: '
        f'{IMAGES} at stamp {stamps[8]} ns: 128x32 pixels' in printed
    ), printed
    assert 'dropped 2: its image was dropped' in printed, printed
    assert [ln.split(':')[0].strip() for ln in printed.splitlines() if 'sequence 0' in ln] == [
        'sequence 00',
        'sequence 01',
        'sequence 02',
    ], printed
    _same_frames(tmp_path / 'out', '00', whole, [0, 1, 2])
    _same_frames(tmp_path / 'out', '01', whole, [4, 5, 6, 7])
    _same_frames(tmp_path / 'out', '02', whole, [9, 10, 11])


def test_an_image_stamp_not_after_the_previous_splits_there(capsys, synth_bag, whole, tmp_path):
    stamps, before = {}, {}

    def repeat(msg):
        msg.header.stamp = before['stamp']

    def keep(topic, index, raw):
        if topic == IMAGES and index == 5:
            before['stamp'] = ts.deserialize(raw, ts.IMAGE).header.stamp
        return _changing(IMAGES, ts.IMAGE, {6: repeat}, stamps)(topic, index, raw)

    bag = _copy_bag(synth_bag, tmp_path / 'bag', keep)
    printed = _bag2kitti(capsys, bag, tmp_path / 'out')
    assert '12 on' in printed and '11 at the frame interval of 0.100 s, 11 kept' in printed
    five = before['stamp'].sec * 1_000_000_000 + before['stamp'].nanosec  # image 5's stamp
    assert (
        'dropped 1 message: image: stamp not after the previous; the first: '
        f'{IMAGES} at stamp {five} ns: the previous image is at {five} ns' in printed
    ), printed
    assert 'dropped 1:' not in printed, printed  # no frame lost its image: a split, no drop
    _same_frames(tmp_path / 'out', '00', whole, [0, 1, 2, 3, 4, 5])
    _same_frames(tmp_path / 'out', '01', whole, [7, 8, 9, 10, 11])


def test_bad_imu_samples_are_dropped_and_the_gap_interpolated(capsys, synth_bag, whole, tmp_path):
    def nan(msg):
        msg.linear_acceleration.x = float('nan')

    def huge(msg):
        msg.angular_velocity.z = 5e3

    stamps = {}
    change = _changing(IMU, ts.IMU, {50: nan, 51: nan, 70: huge}, stamps)
    bag = _copy_bag(synth_bag, tmp_path / 'bag', change)
    printed = _bag2kitti(capsys, bag, tmp_path / 'out')
    assert '12 kept' in printed and 'sequence 01' not in printed, printed
    assert (
        f'dropped 2 messages: imu: sample not finite; the first: {IMU} at stamp {stamps[50]} '
        'ns: sample [nan, ' in printed
    ), printed
    assert (
        'dropped 1 message: imu: sample beyond 10000 m/s^2 or 1000 rad/s; the first: '
        f'{IMU} at stamp {stamps[70]} ns: sample [' in printed
    ), printed
    assert f'{IMU}, 108 samples' in printed, printed
    got, full = _imu(tmp_path / 'out' / 'imus' / '00.mat'), _imu(whole / 'imus' / '00.mat')
    assert got.shape == full.shape == (111, 6) and np.isfinite(got).all()
    assert np.abs(got[:, 3:]).max() < 100.0  # the 5000 rad/s sample is not in
    differ = np.flatnonzero(np.abs(got - full).max(axis=1) > 1e-9)
    t0 = _t_ns(ts.deserialize(next(iter_raw(synth_bag, [IMAGES]))[3], ts.IMAGE))
    near = {round((stamps[i] - t0) / 1e7) for i in (50, 51, 70)}
    assert set(differ.tolist()) <= near, (differ, near)  # only where samples are missing


def test_a_bad_quaternion_drops_the_frame_that_needs_it(capsys, synth_bag, whole, tmp_path):
    def half_norm(msg):
        msg.pose.pose.orientation = TYPES.Quaternion(0.0, 0.0, 0.5, 0.5)

    stamps = {}
    bag = _copy_bag(synth_bag, tmp_path / 'bag',
                    _changing(TRUTH, ts.ODOMETRY, {5: half_norm}, stamps))  # fmt: skip
    printed = _bag2kitti(capsys, bag, tmp_path / 'out')
    assert (
        'dropped 1 message: reference pose: quaternion norm not 1; the first: '
        f'{TRUTH} at stamp {stamps[5]} ns: the pose: rotation quaternion (x, y, z, w) (0, 0, '
        '0.5, 0.5) has norm 0.707107; expected a unit quaternion' in printed
    ), printed
    assert 'dropped 1: between the reference poses around a dropped one' in printed, printed
    assert "reference: /kitti/ground_truth/odom (11 poses of 'base_link'" in printed, printed
    _same_frames(tmp_path / 'out', '00', whole, [0, 1, 2, 3, 4])
    _same_frames(tmp_path / 'out', '01', whole, [6, 7, 8, 9, 10, 11])


def test_a_bad_camera_info_and_a_negative_stamp_are_dropped(capsys, synth_bag, whole, tmp_path):
    def no_k(msg):
        msg.k = np.full(9, np.nan)

    def negative(msg):
        msg.header.stamp = TYPES.Time(-5, 0)

    stamps = {}
    info = _changing('/kitti/camera_color_left/camera_info', ts.CAMERA_INFO, {0: no_k}, stamps)
    images = _changing(IMAGES, ts.IMAGE, {6: negative}, stamps)
    bag = _copy_bag(synth_bag, tmp_path / 'bag', lambda t, i, raw: info(t, i, images(t, i, raw)))
    printed = _bag2kitti(capsys, bag, tmp_path / 'out')
    assert (
        'dropped 1 message: camera_info: K not 9 finite numbers; the first: '
        f'/kitti/camera_color_left/camera_info at stamp {stamps[0]} ns: ' in printed
    ), printed
    assert (
        f'dropped 1 message: image: stamp negative; the first: {IMAGES}: stamp -5 s 0 ns is '
        'before 1970 (negative)' in printed
    ), printed
    assert '11 at the frame interval of 0.100 s, 11 kept' in printed, printed
    _same_frames(tmp_path / 'out', '00', whole, [0, 1, 2, 3, 4, 5])  # held until a camera came
    _same_frames(tmp_path / 'out', '01', whole, [7, 8, 9, 10, 11])


def test_a_topic_mostly_bad_is_refused(capsys, synth_bag, tmp_path):
    def nan(msg):
        msg.angular_velocity.y = float('inf')

    stamps = {}
    change = _changing(IMU, ts.IMU, dict.fromkeys(range(40, 111), nan), stamps)
    bag = _copy_bag(synth_bag, tmp_path / 'bag', change)
    line = _refused(capsys, bag, tmp_path / 'out')
    assert (
        f'{bag}: 71 of the 111 messages checked on {IMU} are bad (more than 50%): 71 imu: '
        f'sample not finite, the first at stamp {stamps[40]} ns: sample [' in line
    ), line


def test_every_frame_dropped_is_refused(capsys, synth_bag, tmp_path):
    def short_data(msg):
        msg.data = msg.data[:100]

    change = _changing(IMAGES, ts.IMAGE, dict.fromkeys(range(0, 12, 2), short_data), {})
    bag = _copy_bag(synth_bag, tmp_path / 'bag', change)
    line = _refused(capsys, bag, tmp_path / 'out')
    assert line.endswith(
        f'{bag}: no two frames in a row to write (6 its image was dropped; 6 alone between '
        'dropped frames (a sequence needs two))'
    ), line


def test_a_tf_child_frame_gives_the_pose_topic_s_poses(capsys, synth_bag, tmp_path):
    odom = []

    def change(topic, index, raw):
        if topic == TRUTH:
            msg = ts.deserialize(raw, ts.ODOMETRY)
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            pose = make_pose(matrix_from_quat_xyzw([q.x, q.y, q.z, q.w]), [p.x, p.y, p.z])
            t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            tf = m.transform(TYPES, t_ns, 'odom', 'base_link', pose)
            odom.append((t_ns, m.tf_message(TYPES, [tf])))
            return None
        return raw

    plain = _copy_bag(synth_bag, tmp_path / 'plain', change)
    bag = _copy_bag(plain, tmp_path / 'bag', extra=('/tf', ts.TF_MESSAGE, odom))
    printed = _bag2kitti(capsys, bag, tmp_path / 'out', '--gt-frame', 'base_link')
    assert "reference: /tf (12 poses of 'base_link' in 'odom')" in printed, printed
    _bag2kitti(capsys, synth_bag, tmp_path / 'topic')
    from_tf = _poses(tmp_path / 'out' / 'poses' / '00.txt')
    np.testing.assert_allclose(from_tf, _poses(tmp_path / 'topic' / 'poses' / '00.txt'), atol=1e-8)


def test_frame_interval_comes_from_the_option_and_the_model(
    capsys, synth_bag, tiny_model, tmp_path
):
    printed = _bag2kitti(capsys, synth_bag, tmp_path / 'slow', '--interval-s', '0.2')
    assert (
        '12 on /kitti/camera_color_left/image_raw, 6 at the frame interval of 0.200 s' in printed
    )
    times = _times_ns(tmp_path / 'slow' / 'sequences' / '00' / 'times.txt')
    assert np.allclose(np.diff(times), 200_000_000, atol=2)
    printed = _bag2kitti(capsys, synth_bag, tmp_path / 'model', '--model', tiny_model)
    assert '12 at the frame interval of 0.100 s, 12 kept' in printed, printed


def test_reference_between_poses_is_the_constant_twist():
    from xirvio_ros.bag.references import OUTSIDE, reference_poses_at

    a, twist = se3_exp([1.0, 2.0, 0.5, 0.1, -0.2, 0.3]), np.array([2.0, 0.1, 0.0, 0.0, 0.0, 0.4])
    b = a @ se3_exp(twist * 0.1)
    ref_t, ref = np.array([0, 100_000_000]), np.stack([a, b])
    at = np.array([0, 25_000_000, 100_000_000, 100_050_000, 100_200_000, -200_000])
    poses, why = reference_poses_at(ref_t, ref, at, 200_000_000)
    np.testing.assert_allclose(poses[1], a @ se3_exp(twist * 0.025), atol=1e-12)
    assert np.array_equal(poses[0], a) and np.array_equal(poses[2], b)
    assert np.array_equal(poses[3], b)  # 50 us after the last pose: taken as it
    assert why == ['', '', '', '', OUTSIDE, OUTSIDE] and np.isnan(poses[4:]).all()
    _, why = reference_poses_at(ref_t, ref, at[:2], 50_000_000)
    assert why == ['', 'between reference poses more than 0.05 s apart']


def test_train_reads_what_bag2kitti_writes(capsys, synth_bag, tmp_path):
    _bag2kitti(capsys, synth_bag, tmp_path / 'data')
    rc, _, err = _run(capsys, 'train', '--data', tmp_path / 'data', '--out', tmp_path / 'run',
                      '--batch', 2, '--max-steps', 2, '--cache', tmp_path / 'cache')  # fmt: skip
    assert rc == 0, err
    assert (tmp_path / 'run' / 'ckpt.pt').is_file()
    log = (tmp_path / 'run' / 'log.csv').read_text().splitlines()
    assert len(log) >= 2, log


def test_compressed_images_give_the_raw_images(capsys, synth_odometry, synth_bag, tmp_path):
    rc, _, err = _run(capsys, 'kitti2bag', synth_odometry, '-o', tmp_path / 'png',
                      '--compressed', 'png')  # fmt: skip
    assert rc == 0, err
    _bag2kitti(capsys, tmp_path / 'png', tmp_path / 'from_png')
    _bag2kitti(capsys, synth_bag, tmp_path / 'from_raw')
    names = sorted(p.name for p in (tmp_path / 'from_raw' / 'sequences/00/image_2').iterdir())
    assert len(names) == 12
    for name in names:
        a = cv2.imread(str(tmp_path / 'from_png' / 'sequences/00/image_2' / name), -1)
        b = cv2.imread(str(tmp_path / 'from_raw' / 'sequences/00/image_2' / name), -1)
        assert a.shape == (64, 128, 3) and np.array_equal(a, b), name
