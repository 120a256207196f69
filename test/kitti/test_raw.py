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

import shutil

import cv2
import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.oxts import FIELD_NAMES, OXTS_FIELDS, read_oxts, write_oxts
from xirvio_ros.kitti.raw import read_raw_drive
from xirvio_ros.kitti.timestamps import parse_utc_stamp


def test_real_raw_drive(raw_drive):
    drive = read_raw_drive(raw_drive)
    assert (drive.date, drive.drive, drive.kind) == ('2011_09_26', '0001', 'sync')
    cam = drive.cameras[0]
    assert len(cam.paths) == 108 and cam.t_ns.size == 108
    lines = (raw_drive / 'image_00' / 'timestamps.txt').read_text().split('\n')
    assert cam.t_ns[0] == parse_utc_stamp(lines[0]) == 1317042145967790592
    assert cam.t_ns[107] == parse_utc_stamp(lines[107])
    assert np.all(np.diff(cam.t_ns) > 90_000_000) and np.all(np.diff(cam.t_ns) < 110_000_000)
    img = cv2.imread(str(cam.paths[0]), cv2.IMREAD_UNCHANGED)
    assert img.shape == (375, 1242)


def test_real_oxts_all_fields(raw_drive):
    oxts = read_raw_drive(raw_drive).oxts
    assert oxts.values.shape == (108, 30) and len(OXTS_FIELDS) == 30
    assert all(unit for _, unit, _ in OXTS_FIELDS)
    first = [
        float(v) for v in (raw_drive / 'oxts' / 'data' / '0000000000.txt').read_text().split()
    ]
    assert np.array_equal(oxts.values[0], first)
    assert oxts.field('lat')[0] == 49.015003823272 and oxts.field('az')[0] == 10.209865300506
    assert oxts.field('orimode')[0] == 6
    assert oxts.imu_samples().shape == (108, 6)
    assert oxts.t_ns[0] == parse_utc_stamp('2011-09-26 13:02:25.964389445')


def test_real_camera_imu_extrinsic(raw_drive):
    drive = read_raw_drive(raw_drive)
    t_cam_imu = drive.t_cam_imu(0)
    # The IMU's x (forward) is about the camera's z, its z (up) about the camera's -y.
    assert np.dot(t_cam_imu[:3, 0], [0, 0, 1]) > 0.99
    assert np.dot(t_cam_imu[:3, 2], [0, -1, 0]) > 0.99
    # About 1.1 m behind and 0.7 m below the camera, as on the KITTI car.
    assert -1.2 < t_cam_imu[2, 3] < -1.0 and 0.6 < t_cam_imu[1, 3] < 0.8
    # Camera 2 sits 6 cm to the side of camera 0 in the rectified frames.
    delta = drive.t_cam_imu(2)[:3, 3] - t_cam_imu[:3, 3]
    assert abs(delta[0] - 44.85728 / 721.5377) < 1e-6


def test_oxts_write_read_round_trip(raw_drive, tmp_path):
    oxts = read_oxts(raw_drive / 'oxts')
    write_oxts(tmp_path / 'oxts', oxts)
    back = read_oxts(tmp_path / 'oxts')
    assert np.array_equal(back.t_ns, oxts.t_ns) and np.array_equal(back.values, oxts.values)


def _copy_oxts(raw_drive, tmp_path):
    dst = tmp_path / 'oxts'
    shutil.copytree(raw_drive / 'oxts', dst)
    return dst


def test_malformed_oxts_packet_is_named(raw_drive, tmp_path):
    oxts = _copy_oxts(raw_drive, tmp_path)
    packet = oxts / 'data' / '0000000005.txt'
    packet.write_text(' '.join(packet.read_text().split()[:29]) + '\n')
    with pytest.raises(XirvioError, match=r'0000000005.txt:1: expected 30 numbers, got 29'):
        read_oxts(oxts)


def test_oxts_count_mismatch_and_bad_dataformat(raw_drive, tmp_path):
    oxts = _copy_oxts(raw_drive, tmp_path)
    (oxts / 'data' / '0000000107.txt').unlink()
    with pytest.raises(XirvioError, match='107 packets in data/ but 108 lines'):
        read_oxts(oxts)
    fmt = oxts / 'dataformat.txt'
    fmt.write_text(fmt.read_text().replace('yaw:', 'heading:'))
    with pytest.raises(
        XirvioError, match=r"dataformat.txt:6: expected field 'yaw', got 'heading'"
    ):
        read_oxts(oxts)


def test_field_names_are_unique_and_known():
    assert len(set(FIELD_NAMES)) == 30
    with pytest.raises(XirvioError, match='unknown OXTS field'):
        read_oxts.__globals__['OxtsData'](np.zeros(1, np.int64), np.zeros((1, 30))).field('speed')


def test_drive_errors(synth_raw, tmp_path):
    day = tmp_path / '2011_09_26'
    shutil.copytree(synth_raw.parent, day)
    drive = day / synth_raw.name
    assert read_raw_drive(drive).oxts_100hz is not None
    image = drive / 'image_02' / 'data' / '0000000003.png'
    kept = image.read_bytes()
    image.unlink()
    with pytest.raises(XirvioError, match='11 images in data/ but 12 lines in timestamps.txt'):
        read_raw_drive(drive)
    image.write_bytes(kept)
    with pytest.raises(XirvioError, match='expected a folder named like'):
        read_raw_drive(drive.parent)
    calib = day / 'calib_cam_to_cam.txt'
    calib.write_text(calib.read_text().replace('K_02:', 'K_02 1 2 3'))
    with pytest.raises(XirvioError, match=r"calib_cam_to_cam.txt:\d+: expected 'key: numbers'"):
        read_raw_drive(drive)
