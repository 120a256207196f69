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

Each failure is one line naming the file (and the line, topic, frames or key) and what was
expected, never "internal error" and never a numpy warning; the node says the same in its one
FATAL line.
"""

import json
from pathlib import Path
import random
import re
import shutil
import struct
import subprocess

import cv2
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
import scipy.io
import torch
from xirvio_ros.bag.reader import bag_topics, iter_raw
from xirvio_ros.kitti.poses import write_poses
from xirvio_ros.messages import build as m
from xirvio_ros.messages import typestore as ts
from xirvio_ros.modelfile.load import METADATA_NAME, read_metadata


IMAGE = '/kitti/camera_color_left/image_raw'
IMU = '/kitti/oxts/imu'
CAMERA_FRAME = 'camera_color_left_optical_frame'
TYPES = m.rosbags_types()


# Bags ------------------------------------------------------------------------------------


def _rewrite(src: Path, dst: Path, change) -> Path:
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


def _replay(xirvio, bag: Path, model: Path, tmp_path: Path) -> tuple[int, str, str]:
    return xirvio('replay', bag, '--model', model, '-o', tmp_path / 'out', '--quiet',
                  '--plots', tmp_path / 'plots')  # fmt: skip


def _replay_fails(xirvio, bag, model, tmp_path, *parts: str) -> str:
    """Replay ``bag``; expect one error line (no warning) that holds each of ``parts``."""
    rc, _, err = _replay(xirvio, bag, model, tmp_path)
    assert rc == 1, err
    line = err.strip()
    assert len(line.splitlines()) == 1, err  # one line: no numpy warning either
    assert 'internal error' not in line, line
    for part in parts:
        assert part in line, line
    return line


def _fails_naming(xirvio, bag, model, tmp_path, *parts: str) -> str:
    """:func:`_replay_fails`, the line naming the bag too."""
    return _replay_fails(xirvio, bag, model, tmp_path, str(bag), *parts)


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
        rc, _, err = _replay(xirvio, bag, tiny_model, tmp_path / str(seed))
        if rc == 0:  # the bytes fell on pixels: an image of noise, a valid bag
            continue
        assert rc == 1 and len(err.strip().splitlines()) == 1, err
        assert str(bag) in err and 'internal error' not in err, err


def test_damaged_image_cdr_names_the_bag_and_topic(xirvio, synth_bag, tiny_model, tmp_path):
    def change(topic: str, index: int, raw: bytes) -> bytes:
        return raw[:60] if topic == IMAGE and index == 3 else raw

    bag = _rewrite(synth_bag, tmp_path / 'bag', change)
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
    bag = _rewrite(synth_bag, tmp_path / 'bag', _tf_change(quat=(0.0, 0.0, 0.0, 0.0)))
    _fails_naming(xirvio, bag, tiny_model, tmp_path, f'/tf_static base_link -> {CAMERA_FRAME}',
                  'has norm 0; expected a unit quaternion')  # fmt: skip


def test_tf_static_nan_translation_names_the_topic_and_frames(
    xirvio, synth_bag, tiny_model, tmp_path
):
    bag = _rewrite(synth_bag, tmp_path / 'bag', _tf_change(translation=(float('nan'), 0.0, 0.7)))
    _fails_naming(xirvio, bag, tiny_model, tmp_path, f'/tf_static base_link -> {CAMERA_FRAME}',
                  'translation (nan, 0, 0.7)')  # fmt: skip


def test_tf_static_slightly_off_unit_quaternion_is_normalised(synth_bag, tmp_path):
    from xirvio_ros.bag.replay import static_transforms

    q = np.array([-0.5, 0.5, -0.5, 0.5]) * (1 + 5e-4)
    bag = _rewrite(synth_bag, tmp_path / 'bag', _tf_change(quat=tuple(q)))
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
    bag = _rewrite(synth_bag, tmp_path / 'bag', _imu_spikes(1e300))
    rc, out, err = _replay(xirvio, bag, tiny_model, tmp_path)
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


def test_bounded_numbers_in_runtime_warnings():
    from xirvio_ros.runtime.estimator import _bounded

    assert _bounded(9.8123, 1) == '9.8'
    assert _bounded(1e300, 1) == '1e+300'
    assert _bounded(-3.3e12, 0) == '-3.3e+12'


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


# Model files ------------------------------------------------------------------------------


def _altered(src: Path, dst: Path, meta) -> Path:
    """Save the module of ``src`` to ``dst`` with ``meta`` as its metadata (any JSON value)."""
    module, _ = read_metadata(src)
    torch.jit.save(module, str(dst), _extra_files={METADATA_NAME: json.dumps(meta)})
    return dst


def _with(meta: dict, key: str, value) -> dict:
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
    bad = _altered(tiny_model, tmp_path / 'bad.ts', _with(meta, key, value))
    line = _replay_fails(xirvio, synth_bag, bad, tmp_path, str(bad))
    assert named in line and 'internal error' not in line, line


def test_metadata_that_is_a_list_is_refused(xirvio, synth_odometry, tiny_model, tmp_path):
    bad = _altered(tiny_model, tmp_path / 'bad.ts', [1, 2, 3])
    xirvio.fails('eval', '--model', bad, '--data', synth_odometry, '--seqs', '00', '--out',
                 tmp_path / 'o', match=f'{bad}: {METADATA_NAME} holds a JSON list')  # fmt: skip


def test_a_backend_that_contradicts_the_file_is_refused(tiny_model, tmp_path):
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.modelfile.load import load_exported

    _, meta = read_metadata(tiny_model)
    changed = _with(meta, 'flow_backend.name', 'raft_small')
    bad = _altered(
        tiny_model, tmp_path / 'bad.ts', _with(changed, 'config.flow_backend', 'raft_small')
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
    bad = _altered(
        tiny_model, tmp_path / 'bad.ts', _with(meta, 'imu_normalisation.std', [0.0] * 6)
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
    line = _replay_fails(xirvio, synth_bag, folder, tmp_path, f'{folder}: a folder', 'tiny.ts')
    assert 'not found' not in line
    line = xirvio.fails('export', folder, '-o', tmp_path / 'm.ts', match=f'{folder}: a folder')
    assert 'ckpt.pt' in line and 'not found' not in line
    line = xirvio.fails('eval', '--model', folder, '--data', synth_odometry, '--seqs', '00',
                        '--out', tmp_path / 'o', match=f'{folder}: a folder')  # fmt: skip
    assert 'not found' not in line


# The node ----------------------------------------------------------------------------------


rclpy = pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')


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
    import live_ros

    _, good = read_metadata(tiny_model)
    value = meta if isinstance(meta, list) else _with(good, *meta)
    bad = _altered(tiny_model, tmp_path / f'{name}.ts', value)
    cmd = live_ros.node_command(bad, '[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]')
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out
    assert 'Traceback' not in out, out
    fatal = [line for line in out.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, out
    assert str(bad) in fatal[0] and named in fatal[0], fatal[0]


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
