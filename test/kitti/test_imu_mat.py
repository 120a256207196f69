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
import scipy.io
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.drive_map import ODOMETRY_TO_RAW
from xirvio_ros.kitti.imu_mat import expected_rows, read_vsvio_imu, write_vsvio_imu


SEQS_WITH_IMU = ['00', '01', '02', '04', '05', '06', '07', '08', '09', '10']


@pytest.mark.parametrize('seq', SEQS_WITH_IMU)
def test_real_mat_rows_match_frames(kitti_data, seq):
    frames = ODOMETRY_TO_RAW[seq].frames
    imu = read_vsvio_imu(kitti_data / 'imus' / f'{seq}.mat', frames)
    assert imu.shape == ((frames - 1) * 10 + 1, 6)
    assert 9.5 < imu[:, 2].mean() < 10.1  # gravity on z (up), m/s^2
    assert np.abs(imu[:, 3:]).max() < 3.0  # rad/s of a car


def test_round_trip_and_errors(tmp_path):
    imu = np.random.default_rng(0).normal(size=(expected_rows(4), 6))
    write_vsvio_imu(tmp_path / 'a.mat', imu)
    assert np.array_equal(read_vsvio_imu(tmp_path / 'a.mat', 4), imu)
    with pytest.raises(XirvioError, match=r'31 IMU rows for 5 frames; expected .* = 41'):
        read_vsvio_imu(tmp_path / 'a.mat', 5)
    scipy.io.savemat(tmp_path / 'b.mat', {'other': imu})
    with pytest.raises(
        XirvioError, match=r"variable 'imu_data_interp' not found \(variables: other\)"
    ):
        read_vsvio_imu(tmp_path / 'b.mat')
    scipy.io.savemat(tmp_path / 'c.mat', {'imu_data_interp': imu[:, :5]})
    with pytest.raises(XirvioError, match=r'expected \(N, 6\)'):
        read_vsvio_imu(tmp_path / 'c.mat')
    (tmp_path / 'd.mat').write_bytes(b'not a mat file at all')
    with pytest.raises(XirvioError, match='not a readable MATLAB file'):
        read_vsvio_imu(tmp_path / 'd.mat')


def test_dropped_rows_read_and_damaged_rows_are_refused(tmp_path):
    imu = np.zeros((expected_rows(3), 6))
    imu[4] = np.nan  # a dropped sample, as xirvio synth writes it
    write_vsvio_imu(tmp_path / 'a.mat', imu)
    assert np.isnan(read_vsvio_imu(tmp_path / 'a.mat', 3)[4]).all()
    for row, value in ((7, np.inf), (9, np.nan)):
        bad = imu.copy()
        bad[row, 2] = value  # one column only
        write_vsvio_imu(tmp_path / 'b.mat', bad)
        with pytest.raises(XirvioError, match=f'row {row + 1} of imu_data_interp'):
            read_vsvio_imu(tmp_path / 'b.mat')
    (tmp_path / 'c.mat').write_bytes(b'MATLAB 5.0 MAT-file' + bytes(120))  # a truncated header
    with pytest.raises(XirvioError, match='not a readable MATLAB file'):
        read_vsvio_imu(tmp_path / 'c.mat')
