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
Fault class: bad input files. Every file the tools read is checked where it enters.

Each failure is one line naming the file (and the line, topic, stamp, frames or key) and what
was expected, never "internal error" and never a numpy warning; the node says the same in its
one FATAL line. A comment names the case of issue 20's table a test comes from (C06, D10, ...):
model metadata that ``json`` cannot read, image messages that lie about their size, bag stamps
outside a ROS 2 time, pose values out of range, files that are folders or pipes.
"""

import os
from pathlib import Path
import random
import re
import shutil
import sqlite3
import struct
import subprocess

import cv2
from faultkit import (
    altered_model,
    eval_command,
    replay_fails,
    rewrite_bag,
    run_replay,
    run_xirvio,
    with_value,
)
import numpy as np
import pytest
import scipy.io
import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.poses import write_poses
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts
from xirvio_ros.modelfile.load import METADATA_NAME, read_metadata


IMAGE = '/kitti/camera_color_left/image_raw'
IMU = '/kitti/oxts/imu'
CAMERA_FRAME = 'camera_color_left_optical_frame'
TYPES = m.rosbags_types()


# Bags ------------------------------------------------------------------------------------


def _fails_naming(xirvio, bag, model, tmp_path, *parts: str) -> str:
    """:func:`faultkit.replay_fails`, the line naming the bag too."""
    return replay_fails(xirvio, bag, model, tmp_path, str(bag), *parts)


def _damage(src: Path, dst: Path, edit) -> Path:
    """
    Copy the bag ``src`` to ``dst``; ``edit(data, records)`` changes its mcap in place.

    ``records`` is the offset of the first record inside the file's first chunk (each record:
    an opcode byte, a little-endian uint64 length, the content), where any random bytes that
    land make the damage these tests look for.
    """
    shutil.copytree(src, dst)
    mcap = next(dst.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    pos = 8  # after the magic
    while data[pos] != 0x06:  # a chunk
        pos += 9 + struct.unpack_from('<Q', data, pos + 1)[0]
    compression = struct.unpack_from('<I', data, pos + 9 + 28)[0]  # 3 uint64, 1 uint32 before
    edit(data, pos + 9 + 28 + 4 + compression + 8)
    mcap.write_bytes(bytes(data))
    return dst


def test_a_damaged_record_length_names_the_bag(xirvio, synth_bag, tiny_model, tmp_path):
    def edit(data: bytearray, records: int) -> None:
        struct.pack_into('<Q', data, records + 1, 2**63 - 1)  # rosbags: OverflowError

    bag = _damage(synth_bag, tmp_path / 'bag', edit)
    _fails_naming(xirvio, bag, tiny_model, tmp_path, 'storage file is damaged', IMAGE)


def test_damaged_records_are_not_skipped_silently(xirvio, synth_bag, tiny_model, tmp_path):
    def edit(data: bytearray, records: int) -> None:
        pos = records
        while data[pos] != 0x05:  # the first message
            pos += 9 + struct.unpack_from('<Q', data, pos + 1)[0]
        data[pos] = 0x7F  # an opcode rosbags does not know: it skips the message

    bag = _damage(synth_bag, tmp_path / 'bag', edit)
    _fails_naming(xirvio, bag, tiny_model, tmp_path, 'messages metadata.yaml lists')


def test_random_bytes_in_the_storage_are_one_line(xirvio, synth_bag, tiny_model, tmp_path):
    for seed in range(6):
        bag = tmp_path / f'bag{seed}'

        def edit(data: bytearray, records: int, seed=seed) -> None:
            rng = random.Random(seed)
            start = rng.randrange(records, len(data) - 5000)
            data[start : start + 4000] = rng.randbytes(4000)  # noqa: E203

        _damage(synth_bag, bag, edit)
        rc, _, err = run_replay(xirvio, bag, tiny_model, tmp_path / str(seed))
        if rc == 0:  # the bytes fell on pixels: an image of noise, a valid bag
            continue
        assert rc == 1 and len(err.strip().splitlines()) == 1, err
        assert str(bag) in err and 'internal error' not in err, err


def test_damaged_image_cdr_names_the_bag_and_topic(xirvio, synth_bag, tiny_model, tmp_path):
    def change(topic: str, index: int, raw: bytes) -> bytes:
        return raw[:60] if topic == IMAGE and index == 3 else raw

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', change)
    _fails_naming(xirvio, bag, tiny_model, tmp_path, f'{IMAGE}: the message logged at',
                  'not a valid sensor_msgs/msg/Image')  # fmt: skip


def _tf_change(translation=None, quat=None):
    """Return a change that sets the camera's ``/tf_static`` translation and/or quaternion."""

    def change(topic: str, index: int, raw: bytes) -> bytes:
        if topic != '/tf_static':
            return raw
        msg = ts.deserialize(raw, ts.TF_MESSAGE)
        for tf in msg.transforms:
            if tf.child_frame_id == CAMERA_FRAME:
                if translation is not None:
                    tf.transform.translation = TYPES.Vector3(*translation)
                if quat is not None:
                    tf.transform.rotation = TYPES.Quaternion(*quat)
        return ts.serialize(msg, ts.TF_MESSAGE)

    return change


def test_tf_static_zero_quaternion_names_the_topic_and_frames(
    xirvio, synth_bag, tiny_model, tmp_path
):
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _tf_change(quat=(0.0, 0.0, 0.0, 0.0)))
    _fails_naming(xirvio, bag, tiny_model, tmp_path, f'/tf_static base_link -> {CAMERA_FRAME}',
                  'has norm 0; expected a unit quaternion')  # fmt: skip


def test_tf_static_nan_translation_names_the_topic_and_frames(
    xirvio, synth_bag, tiny_model, tmp_path
):
    bag = rewrite_bag(
        synth_bag, tmp_path / 'bag', _tf_change(translation=(float('nan'), 0.0, 0.7))
    )
    _fails_naming(xirvio, bag, tiny_model, tmp_path, f'/tf_static base_link -> {CAMERA_FRAME}',
                  'translation (nan, 0, 0.7)')  # fmt: skip


def test_tf_static_slightly_off_unit_quaternion_is_normalised(synth_bag, tmp_path):
    from xirvio_ros.bag.replay import static_transforms

    q = np.array([-0.5, 0.5, -0.5, 0.5]) * (1 + 5e-4)
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _tf_change(quat=tuple(q)))
    rot = static_transforms(bag)[('base_link', CAMERA_FRAME)][:3, :3]
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)


def _imu_spikes(value: float):
    """Return a change that sets ``ax`` of every 10th IMU message to ``value``."""

    def change(topic: str, index: int, raw: bytes) -> bytes:
        if topic != IMU or index % 10 != 5:
            return raw
        msg = ts.deserialize(raw, ts.IMU)
        msg.linear_acceleration.x = value
        return ts.serialize(msg, ts.IMU)

    return change


def test_imu_of_1e300_is_an_invalid_sample(xirvio, synth_bag, tiny_model, tmp_path):
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _imu_spikes(1e300))
    rc, out, err = run_replay(xirvio, bag, tiny_model, tmp_path)
    assert rc == 0, err
    assert 'Warning' not in err and 'warning: ' not in out, (out, err)
    assert re.search(r'\d{12}', out + err) is None, out  # no 300-digit number anywhere
    assert ' 9 estimates' in out, out


def test_physical_limits_of_an_imu_sample():
    from xirvio_ros.runtime.sync import physical_imu

    assert physical_imu(np.array([0.0, 0.0, 9.81, 0.1, 0.0, 0.0]))
    assert physical_imu(np.array([-9999.0, 0.0, 9.81, 0.0, 0.0, -999.0]))
    for bad in ([1e300, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 2e3], [0, 0, np.nan, 0, 0, 0],
                [0, 0, 0, -np.inf, 0, 0]):  # fmt: skip
        assert not physical_imu(np.array(bad, dtype=np.float64))
    unlimited = {'max_accel_mps2': np.inf, 'max_gyro_rps': np.inf}  # finite samples only
    assert physical_imu(np.array([1e300, 0, 0, 0, 0, 2e3]), **unlimited)
    assert not physical_imu(np.array([np.inf, 0, 0, 0, 0, 0]), **unlimited)
    assert not physical_imu(np.array([0, 0, np.nan, 0, 0, 0]), **unlimited)


def test_bounded_numbers_in_runtime_warnings():
    from xirvio_ros.runtime.estimator import bounded_number

    assert bounded_number(9.8123, 1) == '9.8'
    assert bounded_number(1e300, 1) == '1e+300'
    assert bounded_number(-3.3e12, 0) == '-3.3e+12'


# Image messages (D10-D13, D15) ---------------------------------------------------------


def _image_change(edit, only: int | None = None):
    """Return a change that applies ``edit(msg)`` to every image message (or to ``only``)."""

    def change(topic: str, index: int, raw: bytes) -> bytes:
        if topic != IMAGE or (only is not None and index != only):
            return raw
        msg = ts.deserialize(raw, ts.IMAGE)
        edit(msg)
        return ts.serialize(msg, ts.IMAGE)

    return change


def _widen(msg) -> None:
    msg.width *= 2


def _step(msg) -> None:
    msg.step = 7


def _huge(msg) -> None:
    msg.width = msg.height = 2**31 - 1
    msg.step = 2**32 - 1


def _yuv(msg) -> None:
    msg.encoding = 'yuv422'


@pytest.mark.parametrize(
    ('edit', 'said'),
    [
        (_widen, 'image of width 256 and height 64 with step 384 needs'),  # D10
        (_yuv, "image encoding 'yuv422' is not supported"),  # D13
    ],
    ids=['widen', 'yuv'],
)
def test_a_bad_image_message_names_the_bag_topic_and_stamp(
    xirvio, synth_bag, tiny_model, tmp_path, edit, said
):
    # D10, D13: "image 256x64 rgb8 with step 384 needs 24960 bytes": no bag, topic or stamp.
    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _image_change(edit))
    line = replay_fails(xirvio, bag, tiny_model, tmp_path, f'{bag}: {IMAGE}: the image stamped')
    assert said in line, line


@pytest.mark.parametrize(
    ('edit', 'said'),
    [
        (_step, 'rgb8 image of width 128 and height 64 with step 7 needs'),  # D11
        (_huge, 'of width 2147483647 and height 2147483647 with step 4294967295 needs'),  # D12
    ],
    ids=['step', 'huge'],
)
def test_image_sizes_the_data_cannot_hold_say_width_and_height(edit, said):
    # D11, D12 (the bag, topic and stamp are added where the message is read, as above).
    from xirvio_ros.messages import build as m
    from xirvio_ros.messages.convert import image_to_numpy

    msg = m.image(m.rosbags_types(), 0, 'camera', np.zeros((64, 128, 3), dtype=np.uint8))
    edit(msg)
    with pytest.raises(XirvioError, match='step must be >= width') as exc:
        image_to_numpy(msg)  # refused before any allocation of height * step bytes
    assert said in str(exc.value)


def test_a_frame_of_another_size_is_skipped_with_its_stamp(
    xirvio, synth_bag, tiny_model, tmp_path
):
    # D15: the summary said "1 errors" with no word on which frame or why.
    stamps = []

    def smaller(msg) -> None:
        stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
        channels = msg.step // msg.width
        msg.height, msg.width, msg.step = 32, 64, 64 * channels
        msg.data = np.zeros(32 * 64 * channels, dtype=np.uint8)

    bag = rewrite_bag(synth_bag, tmp_path / 'bag', _image_change(smaller, only=5))
    rc, out, err = xirvio('replay', bag, '--model', tiny_model, '--quiet', '--plots',
                          tmp_path / 'plots')  # fmt: skip
    assert rc == 0, err
    assert f'1 frame(s) skipped on an error (the last: frame stamped {stamps[0]} ns' in out, out
    assert '64x32' in out or '(32, 64)' in out, out  # the size, as the runtime words it


# Bag stamps (D17, D18) -----------------------------------------------------------------


@pytest.fixture
def sqlite_bag(synth_odometry, tmp_path) -> Path:
    """Return the synthetic sequence as a sqlite3 bag (its stamps can be changed with SQL)."""
    from xirvio_ros.bag.kitti2bag import BagOptions, convert
    from xirvio_ros.kitti.sources import open_source

    out = tmp_path / 'sq'
    convert(open_source(synth_odometry), out, BagOptions(storage='sqlite3'), progress=False)
    return out


def _set_stamps(bag: Path, sql: str) -> None:
    with sqlite3.connect(next(bag.glob('*.db3'))) as db:
        db.execute(sql)


def test_negative_log_times_name_the_bag_topic_and_stamp(xirvio, sqlite_bag, tiny_model, tmp_path):
    # D17: "internal error OverflowError: can't convert negative int to unsigned" on writing.
    _set_stamps(sqlite_bag, 'UPDATE messages SET timestamp = -5 WHERE id <= 3')
    line = replay_fails(xirvio, sqlite_bag, tiny_model, tmp_path, 'a message logged at -5 ns')
    assert str(sqlite_bag) in line and 'outside 0 .. 2^63 - 1 ns' in line, line


def test_a_log_time_years_beyond_the_bag_is_refused_before_any_wait(sqlite_bag, tmp_path):
    # D18: xirvio play slept the 41 years between two stamps (at --rate 1000: 15 days).
    from xirvio_ros.bag.reader import iter_raw

    years = 10 * 365 * 86400 * 10**9
    _set_stamps(sqlite_bag, f'UPDATE messages SET timestamp = timestamp + {years} WHERE id = 40')
    with pytest.raises(XirvioError, match='that metadata.yaml gives the bag') as exc:
        for _ in iter_raw(sqlite_bag):
            pass
    assert str(sqlite_bag) in str(exc.value)
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    done = run_xirvio('play', sqlite_bag, '--rate', 1000, '--quiet', timeout=60)
    assert done.returncode == 1, done.stderr
    assert 'that metadata.yaml gives the bag' in done.stderr.strip().splitlines()[-1]


# Pose files --------------------------------------------------------------------------------


ROW = '1 0 0 0 0 1 0 0 0 0 1 0'


@pytest.fixture
def pose_dirs(tmp_path) -> tuple[Path, Path]:
    gt, res = tmp_path / 'gt', tmp_path / 'res'
    gt.mkdir()
    res.mkdir()
    poses = np.tile(np.eye(4), (20, 1, 1))
    poses[:, 2, 3] = np.arange(20.0)
    write_poses(gt / '00.txt', poses)
    return gt, res


@pytest.mark.parametrize('index', ['1e20', 'nan', 'inf', '-inf', '2.5', '-1'])
def test_result_frame_index_must_be_a_whole_number_in_range(xirvio, pose_dirs, index):
    gt, res = pose_dirs
    (res / '00.txt').write_text(f'0 {ROW}\n{index} {ROW}\n')
    match = f"{res / '00.txt'}:2: frame index '{index}': expected a whole number"
    xirvio.fails('eval', '--gt', gt, '--results', res, '--seqs', '00', match=match)


def test_sequences_of_one_pose_each_are_refused(xirvio, pose_dirs):
    gt, res = pose_dirs
    for seq in ('00', '01'):
        write_poses(gt / f'{seq}.txt', np.eye(4)[None])
        write_poses(res / f'{seq}.txt', np.eye(4)[None])
    xirvio.fails('eval', '--gt', gt, '--results', res, '--seqs', '00', '01',
                 match=f"{gt / '00.txt'}: 1 pose(s); scoring needs at least 2")  # fmt: skip
    xirvio.fails('eval', '--gt', gt, '--results', res, '--seqs', '00',
                 match='scoring needs at least 2')  # fmt: skip


def test_pooled_metrics_without_consecutive_results_are_nan_not_a_crash():
    from xirvio_ros.core.metrics import pooled

    gt = np.tile(np.eye(4), (3, 1, 1))
    gaps = np.array([True, False, True])
    result = pooled([(gt, gt, gaps), (gt, gt, gaps)])
    assert np.isnan(result.t_rmse) and np.isnan(result.r_rmse)


@pytest.fixture
def gt_dir(tmp_path) -> Path:
    gt = tmp_path / 'gt'
    gt.mkdir()
    poses = np.tile(np.eye(4), (10, 1, 1))
    poses[:, 2, 3] = np.arange(10.0)
    write_poses(gt / '00.txt', poses)
    return gt


@pytest.mark.filterwarnings('error::RuntimeWarning')  # numpy's overflow notes fail the test
@pytest.mark.parametrize(
    ('row', 'said'),
    [
        ('1 0 0 1e308 0 1 0 0 0 0 1 0', 'translation 1e+308 0 0 is beyond 1e+06 m'),  # E02
        ('1e200 0 0 0 0 1 0 0 0 0 1 0', 'the 3x3 part is not a rotation'),  # E03
    ],
    ids=['translation', 'rotation'],
)
def test_pose_values_out_of_range_are_refused_with_file_and_line(
    xirvio, gt_dir, tmp_path, row, said
):
    # E02: exit 0, "RuntimeWarning: overflow encountered in square" and t_rmse inf;
    # E03: the right line, after "RuntimeWarning: overflow encountered in matmul".
    res = tmp_path / 'res'
    res.mkdir()
    (res / '00.txt').write_text('\n'.join([ROW] * 5 + [row] + [ROW] * 4) + '\n')
    xirvio.fails('eval', '--gt', gt_dir, '--results', res, '--seqs', '00',
                 match=f"{res / '00.txt'}:6: {said}")  # fmt: skip


def test_a_pose_file_that_is_a_folder_says_so(xirvio, gt_dir, tmp_path):
    # E05: "res5/00.txt: pose file not found" (it is a folder).
    res = tmp_path / 'res'
    (res / '00.txt').mkdir(parents=True)
    line = xirvio.fails('eval', '--gt', gt_dir, '--results', res, '--seqs', '00',
                        match=f"{res / '00.txt'}: a folder, not a pose file")  # fmt: skip
    assert 'not found' not in line


# Model files ------------------------------------------------------------------------------


#: Metadata changes and the key each error must name.
BAD_METADATA = [
    ('frame_interval_s', float('nan'), 'frame_interval_s is NaN'),
    ('frame_interval_s', -0.1, 'frame_interval_s is -0.1'),
    ('frame_interval_s', 0, 'frame_interval_s is 0'),
    ('frame_interval_s', '0.1', "frame_interval_s is '0.1'"),
    ('flow_backend.flow_size', [0, 0], 'flow_backend.flow_size is [0, 0]'),
    ('image_size', [64], 'image_size is [64]'),
    ('config', None, 'config is missing'),
    ('iterations_trained', 0, 'iterations_trained is 0'),
    ('iterations_trained', 4.5, 'iterations_trained is 4.5'),
    ('imu_normalisation.std', [0.0] * 6, 'imu_normalisation.std is [0.0, 0.0'),
    ('imu_normalisation', None, 'imu_normalisation is missing'),
    ('feature_width', -32, 'feature_width is -32'),
    ('flow_backend.preset', 'warp', "flow_backend.preset is 'warp'"),
    ('config.flow_input_hw', [32, 64], 'config.flow_input_hw is [32, 64]'),
    ('config.iterations', 7, 'config.iterations is 7'),
    ('window_frames', 4.0, 'window_frames = 4.0'),
    ('camera', 'kitti', "camera is 'kitti'"),
    ('camera.k', [0.0, 489.4, 250.2, 125.9], 'key camera: focal lengths must be > 0'),
    ('camera.size', [128, 256], 'camera.size is [128, 256]'),
    ('camera.view_size', [8, 8], 'camera.view_size is [8, 8]'),
    ('config.view_hw', [64, 128], 'config.view_hw is [64, 128]'),
]


@pytest.mark.parametrize(('key', 'value', 'named'), BAD_METADATA)
def test_bad_metadata_names_the_file_and_key(
    xirvio, synth_bag, tiny_model, tmp_path, key, value, named
):
    _, meta = read_metadata(tiny_model)
    bad = altered_model(tiny_model, tmp_path / 'bad.ts', with_value(meta, key, value))
    line = replay_fails(xirvio, synth_bag, bad, tmp_path, str(bad))
    assert named in line and 'internal error' not in line, line


def test_metadata_that_is_a_list_is_refused(xirvio, synth_odometry, tiny_model, tmp_path):
    bad = altered_model(tiny_model, tmp_path / 'bad.ts', [1, 2, 3])
    xirvio.fails('eval', '--model', bad, '--data', synth_odometry, '--seqs', '00', '--out',
                 tmp_path / 'o', match=f'{bad}: {METADATA_NAME} holds a JSON list')  # fmt: skip


def test_a_backend_that_contradicts_the_file_is_refused(tiny_model, tmp_path):
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.modelfile.load import load_exported

    _, meta = read_metadata(tiny_model)
    changed = with_value(meta, 'flow_backend.name', 'raft_small')
    bad = altered_model(
        tiny_model, tmp_path / 'bad.ts', with_value(changed, 'config.flow_backend', 'raft_small')
    )
    with pytest.raises(
        XirvioError, match="says flow backend 'raft_small', but the file holds no RAFT"
    ):
        load_exported(bad)


def test_zero_imu_std_gives_no_numpy_warning(tiny_model, tmp_path):
    import warnings

    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.runtime.engine import Engine

    _, meta = read_metadata(tiny_model)
    bad = altered_model(
        tiny_model, tmp_path / 'bad.ts', with_value(meta, 'imu_normalisation.std', [0.0] * 6)
    )
    with warnings.catch_warnings():
        warnings.simplefilter('error', RuntimeWarning)  # numpy's divide and overflow notes
        with pytest.raises(XirvioError, match='imu_normalisation.std'):
            Engine(bad, 'cpu', warmup=False)


def test_a_folder_as_model_or_checkpoint_says_it_is_a_folder(
    xirvio, synth_bag, synth_odometry, tiny_model, tmp_path
):
    folder = tmp_path / 'models'
    folder.mkdir()
    shutil.copy(tiny_model, folder / 'tiny.ts')
    line = replay_fails(xirvio, synth_bag, folder, tmp_path, f'{folder}: a folder', 'tiny.ts')
    assert 'not found' not in line
    line = xirvio.fails('export', folder, '-o', tmp_path / 'm.ts', match=f'{folder}: a folder')
    assert 'ckpt.pt' in line and 'not found' not in line
    line = xirvio.fails('eval', '--model', folder, '--data', synth_odometry, '--seqs', '00',
                        '--out', tmp_path / 'o', match=f'{folder}: a folder')  # fmt: skip
    assert 'not found' not in line


def _with_text(src: Path, dst: Path, text: str) -> Path:
    """Save the module of ``src`` to ``dst`` with ``text`` as its ``xirvio.json``."""
    module, _ = read_metadata(src)
    torch.jit.save(module, str(dst), _extra_files={METADATA_NAME: text})
    return dst


#: Metadata texts that ``json.loads`` cannot read, and what the error says.
UNREADABLE_JSON = {
    'deep': ('[' * 200_000 + ']' * 200_000, 'nested too deeply'),  # C06: RecursionError
    'bigint': ('{"iterations_trained": ' + '9' * 5000 + '}', 'Exceeds the limit'),  # C07
}


@pytest.mark.parametrize('case', sorted(UNREADABLE_JSON))
def test_metadata_json_cannot_read_is_one_line(xirvio, synth_bag, tiny_model, tmp_path, case):
    # C06, C07: "internal error RecursionError" / "ValueError: Exceeds the limit (4300 digits)".
    text, said = UNREADABLE_JSON[case]
    bad = _with_text(tiny_model, tmp_path / f'{case}.ts', text)
    line = replay_fails(xirvio, synth_bag, bad, tmp_path, f'{bad}: {METADATA_NAME} is not JSON')
    assert said in line and 'export the model again' in line, line


def test_a_model_that_is_a_pipe_says_so(xirvio, synth_bag, tmp_path):
    # C04: "fifo.ts: model file not found", although it exists.
    fifo = tmp_path / 'fifo.ts'
    os.mkfifo(fifo)
    line = replay_fails(xirvio, synth_bag, fifo, tmp_path, f'{fifo}: not a regular file')
    assert 'not found' not in line


@pytest.mark.parametrize('interval', [1e-300, 0.0009])
def test_a_frame_interval_no_camera_has_is_refused(
    xirvio, synth_bag, tiny_model, tmp_path, interval
):
    # C12: 1e-300 s passed "> 0 and <= 10" and gave 0 estimates without a reason.
    _, meta = read_metadata(tiny_model)
    bad = altered_model(
        tiny_model, tmp_path / 'bad.ts', with_value(meta, 'frame_interval_s', interval)
    )
    line = replay_fails(xirvio, synth_bag, bad, tmp_path, f'frame_interval_s is {interval!r}')
    assert '>= 0.001 and <= 10' in line


# The node (N05: metadata; N11, N12: the frame parameters) ---------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    ('name', 'meta', 'named'),
    [
        ('list', [1, 2], 'holds a JSON list'),
        ('nan_interval', ('frame_interval_s', float('nan')), 'frame_interval_s is NaN'),
        ('zero_flow', ('flow_backend.flow_size', [0, 0]), 'flow_backend.flow_size is [0, 0]'),
    ],
)
def test_node_with_bad_metadata_is_one_fatal_line(tiny_model, tmp_path, name, meta, named):
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    import live_ros

    _, good = read_metadata(tiny_model)
    value = meta if isinstance(meta, list) else with_value(good, *meta)
    bad = altered_model(tiny_model, tmp_path / f'{name}.ts', value)
    cmd = live_ros.node_command(bad, '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]')
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out
    assert 'Traceback' not in out, out
    fatal = [line for line in out.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, out
    assert str(bad) in fatal[0] and named in fatal[0], fatal[0]


@pytest.mark.slow
@pytest.mark.parametrize(
    ('case', 'params', 'said'),
    [
        ('deep', (), 'is not JSON metadata (its values are nested too deeply)'),  # N05
        ('good', ('odom_frame:=base_link',), "odom_frame and base_frame are both 'base_link'"),
    ],
    ids=['deep_metadata', 'same_frames'],
)
def test_node_refuses_with_one_fatal_line(tiny_model, tmp_path, case, params, said):
    # N05, N06: a traceback ending in RecursionError / ValueError and no FATAL line;
    # N11, N12: the node started with odom_frame equal to base_frame, or empty.
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    import live_ros

    model = tiny_model
    if case == 'deep':
        model = _with_text(tiny_model, tmp_path / 'deep.ts', UNREADABLE_JSON['deep'][0])
    cmd = live_ros.node_command(model, '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]', *params)
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out
    assert 'Traceback' not in out, out
    fatal = [line for line in out.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1 and said in fatal[0], out


# KITTI data --------------------------------------------------------------------------------


def test_mat_imu_variable_of_text_names_the_file(xirvio, synth_odometry, tmp_path):
    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    mat = root / 'imus' / '00.mat'
    scipy.io.savemat(mat, {'imu_data_interp': 'not numbers'})
    xirvio.fails('kitti2bag', root, '-o', tmp_path / 'bag', '--quiet',
                 match=f'{mat}: imu_data_interp holds text, expected real numbers')  # fmt: skip


def _train(xirvio, root: Path, tmp_path: Path, match: str) -> str:
    args = ('--max-steps', '1', '--batch', '2', '--cache', tmp_path / 'cache', '--quiet')
    return xirvio.fails('train', '--data', root, '--out', tmp_path / 'run', *args, match=match)


def test_16_bit_png_in_training_data_names_the_file(xirvio, synth_odometry, tmp_path):
    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    png = root / 'sequences' / '00' / 'image_2' / '000004.png'
    img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(png), img.astype(np.uint16) * 257)
    _train(xirvio, root, tmp_path, match=f'{png}: 16-bit uint16 pixels')


def test_training_png_of_another_size_names_the_file(xirvio, synth_odometry, tmp_path):
    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    png = root / 'sequences' / '00' / 'image_2' / '000005.png'
    img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(png), cv2.resize(img, (64, 32)))
    line = _train(xirvio, root, tmp_path, match=f'{png}: 64x32 pixels')
    assert '000000.png' in line and '128x64' in line


def test_a_sequence_without_ground_truth_names_the_missing_file(
    xirvio, tiny_model, synth_odometry, flow_cache, tmp_path
):
    # F19: "none of the sequences 00 found under --data" although sequences/00 was there.
    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    (root / 'poses' / '00.txt').unlink()
    missing = f'{root / "poses" / "00.txt"} (its ground-truth poses) is missing'
    xirvio.fails(*eval_command(tiny_model, root, flow_cache, tmp_path / 'e', '00'), match=missing)
    xirvio.fails('calibrate', tiny_model, '--data', root, '--seqs', '00', '-o', tmp_path / 'c.ts',
                 match='poses/00.txt (its ground-truth poses) is missing')  # fmt: skip
