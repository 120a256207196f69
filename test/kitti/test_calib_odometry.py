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

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.calib import (
    OdometryCalib,
    read_cam_to_cam,
    read_odometry_calib,
    read_rigid,
    write_cam_to_cam,
    write_odometry_calib,
    write_rigid,
)
from xirvio_ros.kitti.drive_map import raw_drive_for
from xirvio_ros.kitti.odometry import read_odometry_sequence


def test_real_calibration_files(raw_drive):
    day = raw_drive.parent
    cams = read_cam_to_cam(day / 'calib_cam_to_cam.txt')
    assert cams[0].size_rect_wh == (1242, 375)
    assert np.isclose(cams[2].p_rect[0, 3], 44.85728)
    velo_imu = read_rigid(day / 'calib_imu_to_velo.txt')
    assert np.allclose(velo_imu[:3, 3], [-0.8086759, 0.3195559, -0.7997231])


def test_calib_round_trips(raw_drive, tmp_path):
    cams = read_cam_to_cam(raw_drive.parent / 'calib_cam_to_cam.txt')
    write_cam_to_cam(tmp_path / 'c.txt', cams)
    back = read_cam_to_cam(tmp_path / 'c.txt')
    for a, b in zip(cams, back, strict=True):
        assert a.size_wh == b.size_wh and np.allclose(a.p_rect, b.p_rect) and np.allclose(a.k, b.k)
    rigid = read_rigid(raw_drive.parent / 'calib_velo_to_cam.txt')
    write_rigid(tmp_path / 'r.txt', rigid)
    assert np.allclose(read_rigid(tmp_path / 'r.txt'), rigid)
    calib = OdometryCalib(np.arange(48.0).reshape(4, 3, 4), np.eye(4))
    write_odometry_calib(tmp_path / 'calib.txt', calib)
    back_odo = read_odometry_calib(tmp_path / 'calib.txt')
    assert np.allclose(back_odo.projections, calib.projections)
    assert np.allclose(back_odo.t_cam0_velo, calib.t_cam0_velo)


def test_calib_errors(tmp_path):
    path = tmp_path / 'calib.txt'
    path.write_text('P0: 1 2 3\n')
    with pytest.raises(XirvioError, match=r'calib.txt:1: P0: expected 12 numbers, got 3'):
        read_odometry_calib(path)
    path.write_text('P0: ' + '1 ' * 12 + '\nP1: ' + '1 ' * 12 + '\n')
    with pytest.raises(XirvioError, match=r"missing 'P2:'"):
        read_odometry_calib(path)
    path.write_text('R: 1 0 0 0 1 0 0 0 1\nT: 0 0 zero\n')
    with pytest.raises(XirvioError, match=r'calib.txt:2: T: expected numbers'):
        read_rigid(path)
    path.write_text('R: 2 0 0 0 1 0 0 0 1\nT: 0 0 0\n')
    with pytest.raises(XirvioError, match=r'calib.txt:1: R: the nine numbers are not a rotation'):
        read_rigid(path)


def test_synthetic_odometry_sequence(synth_odometry):
    seq = read_odometry_sequence(synth_odometry, '00')
    assert seq.frames == 12 and set(seq.images) == {0, 2}
    assert np.array_equal(seq.t_ns, np.arange(12) * 100_000_000)
    assert seq.poses is not None and seq.poses.poses_w_cam.shape == (12, 4, 4)
    assert seq.imu_mat is not None and seq.calib.t_cam0_velo is not None


def test_odometry_errors(synth_odometry, tmp_path):
    import shutil

    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    with pytest.raises(XirvioError, match='sequences/07: sequence folder not found'):
        read_odometry_sequence(root, '07')
    (root / 'sequences' / '00' / 'image_2' / '000004.png').unlink()
    with pytest.raises(XirvioError, match='11 images but 12 lines in times.txt'):
        read_odometry_sequence(root, '00')
    (root / 'sequences' / '00' / 'image_2' / '000004.png').write_bytes(b'')
    poses = root / 'poses' / '00.txt'
    poses.write_text('\n'.join(poses.read_text().splitlines()[:-1]) + '\n')
    with pytest.raises(XirvioError, match='11 poses for 12 frames'):
        read_odometry_sequence(root, '00')


def test_drive_map():
    span = raw_drive_for('8')
    assert span.drive_name == '2011_09_30_drive_0028' and (span.start, span.end) == (1100, 5170)
    with pytest.raises(XirvioError, match='no raw drive'):
        raw_drive_for('11')
