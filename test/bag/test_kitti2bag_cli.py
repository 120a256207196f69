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

"""``xirvio kitti2bag`` on bad input: one clear line, exit 1, and no bag left behind."""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from xirvio_ros.app.cli import main


@pytest.fixture
def raw_copy(synth_raw, tmp_path):
    """Return a writable copy of the synthetic raw day; returns its _sync drive folder."""
    day = tmp_path / 'src' / synth_raw.parent.name
    shutil.copytree(synth_raw.parent, day)
    return day / synth_raw.name


@pytest.fixture
def odo_copy(synth_odometry, tmp_path):
    root = tmp_path / 'src'
    shutil.copytree(synth_odometry, root)
    return root


def _fails(capsys, tmp_path, source, match, *extra):
    out = tmp_path / 'out' / 'bag'
    rc = main(['kitti2bag', str(source), '-o', str(out), '--quiet', *extra])
    err = capsys.readouterr().err
    assert rc == 1
    assert match in err, err
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert not out.exists()
    left = list((tmp_path / 'out').iterdir()) if (tmp_path / 'out').exists() else []
    assert left == [], left
    return err


def test_missing_source(capsys, tmp_path):
    _fails(capsys, tmp_path, tmp_path / 'nope', 'source folder not found')


def test_not_a_kitti_folder(capsys, tmp_path):
    (tmp_path / 'empty').mkdir()
    _fails(capsys, tmp_path, tmp_path / 'empty', 'not a KITTI source')


def test_missing_timestamps(capsys, tmp_path, raw_copy):
    (raw_copy / 'image_02' / 'timestamps.txt').unlink()
    _fails(capsys, tmp_path, raw_copy, 'image_02/timestamps.txt: file not found')


def test_missing_calibration(capsys, tmp_path, raw_copy):
    (raw_copy.parent / 'calib_velo_to_cam.txt').unlink()
    _fails(capsys, tmp_path, raw_copy, 'calib_velo_to_cam.txt')


def test_image_and_stamp_counts_differ(capsys, tmp_path, raw_copy):
    sorted((raw_copy / 'image_02' / 'data').glob('*.png'))[-1].unlink()
    _fails(capsys, tmp_path, raw_copy, '11 images in data/ but 12 lines in timestamps.txt')


def test_corrupt_png(capsys, tmp_path, raw_copy):
    png = sorted((raw_copy / 'image_02' / 'data').glob('*.png'))[7]
    png.write_bytes(png.read_bytes()[:60])
    err = _fails(capsys, tmp_path, raw_copy, 'not a readable image')
    assert png.name in err


def test_malformed_oxts_line(capsys, tmp_path, raw_copy):
    packet = raw_copy / 'oxts' / 'data' / '0000000003.txt'
    packet.write_text(packet.read_text().replace(' ', ' x', 1))
    _fails(capsys, tmp_path, raw_copy, '0000000003.txt:1: expected 30 numbers')


def test_malformed_calib_line(capsys, tmp_path, raw_copy):
    calib = raw_copy.parent / 'calib_cam_to_cam.txt'
    lines = calib.read_text().splitlines()
    row = next(i for i, ln in enumerate(lines) if ln.startswith('P_rect_02:'))
    lines[row] = 'P_rect_02: 1.0 2.0 oops'
    calib.write_text('\n'.join(lines) + '\n')
    _fails(capsys, tmp_path, raw_copy, f'calib_cam_to_cam.txt:{row + 1}: P_rect_02')


def test_stamps_go_backwards(capsys, tmp_path, raw_copy):
    stamps = raw_copy / 'image_02' / 'timestamps.txt'
    lines = stamps.read_text().splitlines()
    lines[3], lines[4] = lines[4], lines[3]
    stamps.write_text('\n'.join(lines) + '\n')
    _fails(capsys, tmp_path, raw_copy, 'timestamps.txt:5: stamp does not increase')


def test_imu_does_not_cover_images(capsys, tmp_path, raw_copy):
    oxts = raw_copy.parent / raw_copy.name.replace('_sync', '_extract') / 'oxts'
    stamps = (oxts / 'timestamps.txt').read_text().splitlines()
    half = len(stamps) // 2
    (oxts / 'timestamps.txt').write_text('\n'.join(stamps[:half]) + '\n')
    for packet in sorted((oxts / 'data').glob('*.txt'))[half:]:
        packet.unlink()
    _fails(capsys, tmp_path, raw_copy, 'the IMU must cover every image')


def test_odometry_without_imu(capsys, tmp_path, odo_copy):
    (odo_copy / 'imus' / '00.mat').unlink()
    _fails(capsys, tmp_path, odo_copy, 'no IMU for sequence 00')


def test_odometry_without_imu_calibration(capsys, tmp_path, odo_copy):
    (odo_copy / 'sequences' / '00' / 'calib_imu_to_velo.txt').unlink()
    _fails(capsys, tmp_path, odo_copy, 'pass --imu-calib')


@pytest.mark.parametrize(
    ('extra', 'match'),
    [
        (['--frames', '3-5'], 'expected START:STOP'),
        (['--frames', '5:6'], 'at least 2 needed'),
        (['--resize', '256by512'], 'expected HEIGHTxWIDTH'),
        (['--storage', 'sqlite3', '--compress'], 'needs --storage mcap'),
        (['--camera', '1'], 'camera 1 not found (cameras present: 0, 2)'),
    ],
)
def test_bad_options(capsys, tmp_path, synth_odometry, extra, match):
    _fails(capsys, tmp_path, synth_odometry, match, *extra)


def test_cli_prints_summary(capsys, tmp_path, synth_odometry):
    out = tmp_path / 'bag'
    assert main(['kitti2bag', str(synth_odometry), '-o', str(out), '--quiet']) == 0
    text = capsys.readouterr().out
    assert '/kitti/camera_color_left/image_raw' in text and '12 frames at 64x128' in text
    assert '/kitti/oxts/imu' in text and '100 Hz' in text


def test_ctrl_c_leaves_no_bag(big_odometry, tmp_path):
    src = tmp_path / 'big'
    big_odometry(src, 3000)
    out_dir = tmp_path / 'out'
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'xirvio_ros.app.cli',
            'kitti2bag',
            str(src),
            '-o',
            str(out_dir / 'b'),
        ],
        stderr=subprocess.PIPE,
        text=True,
        # A shell that starts jobs in the background hands them SIGINT ignored; Ctrl-C is what
        # this test is about, so give the child the default disposition back.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 60
    while not list(out_dir.glob('.b.partial-*/b/*.mcap')) and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # 130 from main(); under parallel load CPython was once seen to end the process by SIGINT
    # after main() had caught the interrupt and printed its line. Both mean 'interrupted'.
    assert proc.returncode in (130, -signal.SIGINT), err
    assert 'interrupted' in err and 'Traceback' not in err
    assert os.listdir(out_dir) == []


def test_extract_drive_without_images(capsys, tmp_path, raw_copy):
    extract = raw_copy.parent / raw_copy.name.replace('_sync', '_extract')
    _fails(capsys, tmp_path, extract, 'no camera images')
