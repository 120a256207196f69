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
The second fault round of issue 20: cases it did not list, in its classes.

Each test names its case (A17, D10, ...) of the round's table. Names that are not UTF-8, a
temporary folder that a killed run left, sequence names that are paths or that are missing,
model metadata that ``json`` cannot read, image messages that lie about their size, bag stamps
outside a ROS 2 time, pose values out of range, and the node's frame parameters: each is one
line naming the file (topic, stamp, key or option) and what was expected.
"""

import os
from pathlib import Path
import shutil
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
from test_inputs import _altered, _replay_fails, _rewrite, _with, IMAGE
import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.poses import write_poses
from xirvio_ros.messages import typestore as ts
from xirvio_ros.modelfile.load import METADATA_NAME, read_metadata


BIN = Path(sys.executable).parent
#: Bytes 0xff 0xfe in a Linux file name, as Python spells them (os.fsdecode).
NOT_UTF8 = os.fsdecode(b'\xff\xfe')


def _child(*args: object, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run ``xirvio ARGS`` in a child process (a crash there cannot take the tests down)."""
    cmd = [str(BIN / 'xirvio'), *(str(a) for a in args)]
    return subprocess.run(
        cmd, capture_output=True, text=True, errors='surrogateescape', timeout=timeout
    )


# Outputs and names (A17, A18, S03) ----------------------------------------------------------


def test_names_that_are_not_utf8_are_written_and_read(tmp_path):
    # A17, A18: cv2.imwrite and cv2.imread crashed (SIGSEGV) on such a name.
    data = tmp_path / f'odo{NOT_UTF8}'
    made = _child('synth', '--out', data, '--frames', 4, '--size', '32x64', '--quiet')
    assert made.returncode == 0, made.stderr
    assert len(list((data / 'sequences' / '00' / 'image_2').glob('*.png'))) == 4
    bag = _child('kitti2bag', data, '-o', tmp_path / 'bag', '--quiet')
    assert bag.returncode == 0, bag.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag', data.name]  # no partial left


_KILLED_WRITER = """
import os, signal, sys
from xirvio_ros.files.fsutil import atomic_dir
with atomic_dir(sys.argv[1], tool=sys.argv[2]) as work:
    (work / 'half.mcap').write_bytes(b'half a bag')
    os.kill(os.getpid(), signal.SIGKILL)
"""


def _killed_run(out: Path, tool: str) -> Path:
    """Leave what a SIGKILLed ``xirvio TOOL`` writing ``out`` leaves; return its folder."""
    before = set(out.parent.glob(f'.{out.name}.partial-*'))
    done = subprocess.run([sys.executable, '-c', _KILLED_WRITER, str(out), tool], timeout=60)
    assert done.returncode == -9
    (partial,) = set(out.parent.glob(f'.{out.name}.partial-*')) - before
    return partial


def test_the_next_run_removes_what_a_killed_run_left(xirvio, synth_odometry, tmp_path, caplog):
    # S03: the temporary folder of a SIGKILLed kitti2bag stayed, and more piled up.
    out = tmp_path / 'bag'
    partial = _killed_run(out, 'kitti2bag')
    other = _killed_run(tmp_path / 'other', 'kitti2bag')  # another output's: not this run's
    rc, _, err = xirvio('kitti2bag', synth_odometry, '-o', out, '--quiet')
    assert rc == 0, err
    assert not partial.exists() and other.exists()
    assert f'removed {partial}, left by an earlier run that was killed' in caplog.text


def test_a_temporary_folder_in_use_or_of_another_tool_is_kept(tmp_path, caplog):
    import fcntl

    from xirvio_ros.files.fsutil import PARTIAL_MARK, remove_stale_partials

    replay = _killed_run(tmp_path / 'bag', 'replay')
    running = _killed_run(tmp_path / 'bag', 'kitti2bag')  # a second one; held as if running
    fd = os.open(running / PARTIAL_MARK, os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        assert remove_stale_partials(tmp_path / 'bag', 'kitti2bag') == []
    finally:
        os.close(fd)
    assert replay.exists() and running.exists()
    assert remove_stale_partials(tmp_path / 'bag', 'kitti2bag') == [running]
    old = tmp_path / '.bag.partial-old12345'  # an earlier version's: no mark, only named
    (old / 'bag').mkdir(parents=True)
    assert remove_stale_partials(tmp_path / 'bag', 'kitti2bag') == [] and old.exists()
    assert f'{old} looks like the temporary folder' in caplog.text


# Sequence names (B03, B04, B05, B08, F19) ---------------------------------------------------


def _eval(model: Path, data: Path, cache: Path, out: Path, *seqs: str) -> tuple[object, ...]:
    return ('eval', '--model', model, '--data', data, '--out', out, '--repeats', 1, '--quiet',
            '--cache', cache, '--seqs', *seqs)  # fmt: skip


@pytest.mark.parametrize(
    ('seq', 'said'),
    [
        ('01', 'has no sequences/01 (it has 00)'),  # B05
        ('0', 'has no sequences/0 (it has 00)'),  # B04
        ('../00', "'../00' is a path, not a sequence name"),  # B03
    ],
)
def test_every_sequence_asked_for_is_evaluated_or_refused(
    xirvio, tiny_model, synth_odometry, flow_cache, tmp_path, seq, said
):
    # B03-B05: eval --seqs 00 01 evaluated 00 and dropped 01 without a word.
    args = _eval(tiny_model, synth_odometry, flow_cache, tmp_path / 'e', '00', seq)
    xirvio.fails(*args, match=said)
    assert list(tmp_path.iterdir()) == []


def test_train_refuses_a_sequence_it_would_drop(xirvio, synth_odometry, flow_cache, tmp_path):
    # As B05 for training: --seqs 00 01 trained on 00 alone without a word.
    xirvio.fails('train', '--data', synth_odometry, '--out', tmp_path / 'run', '--cache',
                 flow_cache, '--max-steps', 1, '--quiet', '--seqs', '00', '01',
                 match='--seqs: sequence 01 is not complete under --data')  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_a_sequence_without_ground_truth_names_the_missing_file(
    xirvio, tiny_model, synth_odometry, flow_cache, tmp_path
):
    # F19: "none of the sequences 00 found under --data" although sequences/00 was there.
    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    (root / 'poses' / '00.txt').unlink()
    missing = f'{root / "poses" / "00.txt"} (its ground-truth poses) is missing'
    xirvio.fails(*_eval(tiny_model, root, flow_cache, tmp_path / 'e', '00'), match=missing)
    xirvio.fails('calibrate', tiny_model, '--data', root, '--seqs', '00', '-o', tmp_path / 'c.ts',
                 match='poses/00.txt (its ground-truth poses) is missing')  # fmt: skip


def test_scoring_never_builds_a_path_from_a_sequence_name(xirvio, tmp_path):
    # B08: --seqs ../gt/00 read gt/../gt/00.txt: any file outside --gt could be read.
    from xirvio_ros.kitti.scoring import score_files

    gt = tmp_path / 'gt'
    gt.mkdir()
    write_poses(gt / '00.txt', np.tile(np.eye(4), (3, 1, 1)))
    xirvio.fails('eval', '--gt', gt, '--results', gt, '--seqs', '../gt/00',
                 match="argument --seqs: '../gt/00' is a path, not a sequence name")  # fmt: skip
    with pytest.raises(XirvioError, match="--seqs: '../gt/00' is a path"):
        score_files(gt, gt, ['../gt/00'])


# Model files (C04, C06, C07, C12) -----------------------------------------------------------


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
    line = _replay_fails(xirvio, synth_bag, bad, tmp_path, f'{bad}: {METADATA_NAME} is not JSON')
    assert said in line and 'export the model again' in line, line


def test_a_model_that_is_a_pipe_says_so(xirvio, synth_bag, tmp_path):
    # C04: "fifo.ts: model file not found", although it exists.
    fifo = tmp_path / 'fifo.ts'
    os.mkfifo(fifo)
    line = _replay_fails(xirvio, synth_bag, fifo, tmp_path, f'{fifo}: not a regular file')
    assert 'not found' not in line


@pytest.mark.parametrize('interval', [1e-300, 0.0009])
def test_a_frame_interval_no_camera_has_is_refused(
    xirvio, synth_bag, tiny_model, tmp_path, interval
):
    # C12: 1e-300 s passed "> 0 and <= 10" and gave 0 estimates without a reason.
    _, meta = read_metadata(tiny_model)
    bad = _altered(tiny_model, tmp_path / 'bad.ts', _with(meta, 'frame_interval_s', interval))
    line = _replay_fails(xirvio, synth_bag, bad, tmp_path, f'frame_interval_s is {interval!r}')
    assert '>= 0.001 and <= 10' in line


# Image messages (D10-D13, D15) --------------------------------------------------------------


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
    bag = _rewrite(synth_bag, tmp_path / 'bag', _image_change(edit))
    line = _replay_fails(xirvio, bag, tiny_model, tmp_path, f'{bag}: {IMAGE}: the image stamped')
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

    bag = _rewrite(synth_bag, tmp_path / 'bag', _image_change(smaller, only=5))
    rc, out, err = xirvio('replay', bag, '--model', tiny_model, '--quiet', '--plots',
                          tmp_path / 'plots')  # fmt: skip
    assert rc == 0, err
    assert f'1 frame(s) skipped on an error (the last: frame stamped {stamps[0]} ns' in out, out
    assert '64x32' in out or '(32, 64)' in out, out  # the size, as the runtime words it


# Bag stamps (D17, D18) ----------------------------------------------------------------------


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
    line = _replay_fails(xirvio, sqlite_bag, tiny_model, tmp_path, 'a message logged at -5 ns')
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
    done = _child('play', sqlite_bag, '--rate', 1000, '--quiet', timeout=60)
    assert done.returncode == 1, done.stderr
    assert 'that metadata.yaml gives the bag' in done.stderr.strip().splitlines()[-1]


# KITTI and pose files (F12, E02, E03, E05) --------------------------------------------------


def test_kitti2bag_start_keeps_every_stamp_in_ros_range(xirvio, synth_odometry, tmp_path):
    # F12: "internal error error: 'i' format requires -2147483648 <= number <= 2147483647".
    line = xirvio.fails('kitti2bag', synth_odometry, '-o', tmp_path / 'bag', '--quiet', '--start',
                        '2038-01-19 03:14:07', match='the image stamped 2038-01-19')  # fmt: skip
    assert 'the range of a ROS 2 stamp' in line and 'earlier --start' in line
    assert list(tmp_path.iterdir()) == []


ROW = '1 0 0 0 0 1 0 0 0 0 1 0'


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


# Options and the node's parameters (E07, N04, N11, N12; N05, N06 in the node) ---------------


def test_a_zero_quaternion_option_is_named(xirvio, synth_bag, tiny_model, tmp_path):
    # E07: "a pose is x y z qx qy qz qw (a non-zero quaternion), got [...]": no option named.
    for option in ('--imu-extrinsic', '--extrinsic'):
        said = f'{option}: quaternion qx qy qz qw [0.0, 0.0, 0.0, 0.0] has norm 0'
        xirvio.fails('replay', synth_bag, '--model', tiny_model, option, *[0] * 7, match=said)


@pytest.mark.parametrize(
    ('values', 'said'),
    [
        ([float('nan'), 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 'extrinsic x is nan; expected a finite'),
        ([0.0, 0.0, 1e300, 0.0, 0.0, 0.0, 1.0], 'extrinsic z is 1e+300; expected a finite'),
        ([1.0, 2.0], 'or [x, y, z, qx, qy, qz, qw], got 2 numbers'),
    ],
)
def test_a_pose_parameter_names_the_bad_number(values, said):
    # N04: "extrinsic must be [0.0] (from TF) or [x, y, z, qx, qy, qz, qw]" for 7 numbers.
    from xirvio_ros.core.options import pose_parameter, validate_parameter

    with pytest.raises(XirvioError) as exc:
        pose_parameter('extrinsic', values)
    assert said in str(exc.value) and 'pass -p "extrinsic:=' in str(exc.value)
    assert said in validate_parameter('extrinsic', values)  # the run-time check says the same


@pytest.mark.parametrize(
    ('odom', 'base', 'said'),
    [
        ('base_link', 'base_link', "odom_frame and base_frame are both 'base_link'"),  # N11
        ('', 'base_link', "odom_frame must be a frame id such as odom or base_link, got ''"),
        ('odom', ' ', 'base_frame must be a frame id'),  # N12
        ('/odom', 'base_link', "odom_frame '/odom': a tf2 frame id has no leading slash"),
    ],
)
def test_frame_parameters_are_frame_ids_that_differ(odom, base, said):
    from xirvio_ros.core.options import frame_parameters

    with pytest.raises(XirvioError) as exc:
        frame_parameters(odom, base)
    assert said in str(exc.value)
    assert frame_parameters('odom', 'base_link') == ('odom', 'base_link')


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
