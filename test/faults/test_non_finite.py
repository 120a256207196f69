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

"""Fault class: silent NaN. Non-finite values are errors where they enter."""

from dataclasses import replace
import shutil
import struct
import zipfile

import numpy as np
import pytest
import torch
from xirvio_ros.kitti.imu_mat import read_vsvio_imu, write_vsvio_imu


@pytest.mark.parametrize('value', ['nan', 'inf', '-inf'])
def test_oxts_non_finite_is_refused_with_file_and_line(xirvio, raw_drive_copy, tmp_path, value):
    packet = raw_drive_copy / 'oxts' / 'data' / '0000000001.txt'
    fields = packet.read_text().split()
    fields[12] = value  # ay
    packet.write_text(' '.join(fields) + '\n')
    xirvio.fails('kitti2bag', raw_drive_copy, '-o', tmp_path / 'bag', '--quiet',
                 match=f'{packet}:1: field 13 (ay) is')  # fmt: skip
    assert not (tmp_path / 'bag').exists()


def test_calibration_nan_rotation_is_refused(xirvio, raw_drive_copy, tmp_path):
    calib = raw_drive_copy.parent / 'calib_imu_to_velo.txt'
    lines = calib.read_text().splitlines()
    row = next(i for i, ln in enumerate(lines) if ln.startswith('R:'))
    lines[row] = 'R: nan ' + ' '.join(lines[row].split()[2:])
    calib.write_text('\n'.join(lines) + '\n')
    xirvio.fails('kitti2bag', raw_drive_copy, '-o', tmp_path / 'bag', '--quiet',
                 match=f'{calib}:{row + 1}: R: NaN or infinite')  # fmt: skip


@pytest.mark.parametrize(('value', 'columns'), [(np.inf, [2]), (np.nan, [0, 1])])
def test_mat_imu_non_finite_is_refused_with_its_row(
    xirvio, synth_odometry, tmp_path, value, columns
):
    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    imu = read_vsvio_imu(root / 'imus' / '00.mat')
    imu[4, columns] = value  # a whole NaN row is a dropped sample; part of one is damage
    write_vsvio_imu(root / 'imus' / '00.mat', imu)
    xirvio.fails('kitti2bag', root, '-o', tmp_path / 'bag', '--quiet', match='row 5 of')


def test_source_built_in_code_with_nan_is_not_written(synth_odometry, tmp_path):
    from xirvio_ros.bag.kitti2bag import convert
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.kitti.sources import open_source

    source = open_source(synth_odometry)
    samples = source.imu.samples.copy()
    samples[3, 0] = np.nan
    with pytest.raises(XirvioError, match='IMU samples hold NaN'):
        convert(replace(source, imu=replace(source.imu, samples=samples)), tmp_path / 'b')
    assert not (tmp_path / 'b').exists()


def _overwrite_weights(model_path, bad_path, count=2000):
    """Copy ``model_path`` with ``count`` bytes of its largest weight overwritten (bit rot)."""
    shutil.copy(model_path, bad_path)
    with zipfile.ZipFile(bad_path) as archive:
        data = [i for i in archive.infolist() if '/data/' in i.filename]
        big = max(data, key=lambda i: i.file_size)
    with bad_path.open('r+b') as f:
        f.seek(big.header_offset)
        header = f.read(30)
        name_len, extra_len = struct.unpack('<HH', header[26:30])
        f.seek(big.header_offset + 30 + name_len + extra_len)
        f.write(b'\xff' * min(count, big.file_size))


def test_damaged_model_is_a_corrupt_model(
    xirvio, fault_model, fault_bag, synth_odometry, flow_cache, tmp_path
):
    bad = tmp_path / 'bad.ts'
    _overwrite_weights(fault_model, bad)
    xirvio.fails('eval', '--model', bad, '--data', synth_odometry, '--seqs', '00', '--out',
                 tmp_path / 'eval', '--cache', flow_cache, '--quiet',
                 match='corrupt model')  # fmt: skip
    xirvio.fails('replay', fault_bag, '--model', bad, '-o', tmp_path / 'out', '--quiet',
                 '--plots', tmp_path / 'plots', match='corrupt model')  # fmt: skip
    assert not (tmp_path / 'out').exists() and not (tmp_path / 'eval').exists()


def test_non_finite_loss_stops_training_and_keeps_the_checkpoint(
    xirvio, fault_ckpt, synth_odometry, flow_cache, tmp_path
):
    run = tmp_path / 'run'
    run.mkdir()
    ckpt = torch.load(fault_ckpt, weights_only=True)
    for group in ckpt['opt_g']['param_groups']:
        group['lr'] = float('nan')  # the next update makes every weight NaN
    torch.save(ckpt, run / 'ckpt.pt')
    before = (run / 'ckpt.pt').read_bytes()
    line = xirvio.fails('train', '--data', synth_odometry, '--out', run, '--resume', '--batch', 2,
                        '--max-steps', 4, '--cache', flow_cache, '--quiet',
                        match='non-finite')  # fmt: skip
    assert 'keeps the last good state' in line
    assert (run / 'ckpt.pt').read_bytes() == before


def test_checkpoint_with_nan_weights_is_refused(xirvio, fault_ckpt, tmp_path):
    ckpt = torch.load(fault_ckpt, weights_only=True)
    name = next(k for k, v in ckpt['model'].items() if v.is_floating_point())
    ckpt['model'][name] = torch.full_like(ckpt['model'][name], float('nan'))
    torch.save(ckpt, tmp_path / 'ckpt.pt')
    xirvio.fails('export', tmp_path / 'ckpt.pt', '-o', tmp_path / 'm.ts',
                 match=f'corrupt checkpoint: weight {name}')  # fmt: skip
    assert not (tmp_path / 'm.ts').exists()
