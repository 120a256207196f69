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

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.imu_mat import read_vsvio_imu
from xirvio_ros.kitti.odometry import read_odometry_sequence
from xirvio_ros.kitti.oxts import oxts_poses_enu
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.kitti.raw import read_raw_drive
from xirvio_ros.kitti.timestamps import DEFAULT_START_NS
from xirvio_ros.synth.degrade import Degradation, read_sidecar
from xirvio_ros.synth.sequence import SynthConfig, synthesize
from xirvio_ros.synth.writer import read_depth_png


SMALL = {'height': 48, 'width': 96}


def test_odometry_layout_reads_back(synth_odometry):
    seq = read_odometry_sequence(synth_odometry, '00')
    imu = read_vsvio_imu(seq.imu_mat, seq.frames)
    assert imu.shape == (111, 6) and np.isfinite(imu).all()
    assert 9.0 < imu[:, 2].mean() < 10.6
    depth = read_depth_png(synth_odometry / 'sequences' / '00' / 'depth' / '000000.png')
    assert depth.shape == (64, 128) and np.isinf(depth[0]).any() and np.isfinite(depth[-1]).all()
    degs, frames = read_sidecar(synth_odometry / 'sequences' / '00' / 'degradations.json')
    assert degs == [] and frames == 12


def test_same_seed_same_bytes(tmp_path):
    cfg = SynthConfig(frames=4, seed=9, **SMALL)
    synthesize(cfg, tmp_path / 'a', progress=False)
    synthesize(cfg, tmp_path / 'b', progress=False)
    for rel in ('sequences/00/image_2/000003.png', 'poses/00.txt', 'sequences/00/times.txt'):
        assert (tmp_path / 'a' / rel).read_bytes() == (tmp_path / 'b' / rel).read_bytes()
    assert np.array_equal(
        read_vsvio_imu(tmp_path / 'a/imus/00.mat'), read_vsvio_imu(tmp_path / 'b/imus/00.mat')
    )
    synthesize(SynthConfig(frames=4, seed=10, **SMALL), tmp_path / 'c', progress=False)
    assert (tmp_path / 'a/poses/00.txt').read_bytes() != (tmp_path / 'c/poses/00.txt').read_bytes()


def test_world_style_fixed_drawn_or_given(tmp_path):
    import cv2
    from xirvio_ros.synth.world import WorldStyle

    def image(name, **kw):
        synthesize(SynthConfig(frames=2, seed=3, **SMALL, **kw), tmp_path / name, progress=False)
        return cv2.imread(str(tmp_path / name / 'sequences/00/image_2/000001.png')).astype(float)

    fixed = image('fixed')
    assert np.array_equal(fixed, image('given', style=WorldStyle()))  # the default style
    assert not np.array_equal(fixed, image('drawn', randomise=True))  # drawn from the seed
    dark = image('dark', style=WorldStyle(gain=0.6), randomise=True)  # style wins over randomise
    assert dark.mean() == pytest.approx(0.6 * fixed.mean(), rel=0.02)


def test_kitti_trajectory_with_real_imu(kitti_data, tmp_path):
    cfg = SynthConfig(
        frames=6,
        first_frame=50,
        trajectory=kitti_data / 'poses' / '07.txt',
        imu_mat=kitti_data / 'imus' / '07.mat',
        sequence='07',
        **SMALL,
    )
    summary = synthesize(cfg, tmp_path / 'k07', progress=False)
    assert summary.imu_source.startswith('real')
    real = read_vsvio_imu(kitti_data / 'imus' / '07.mat')[500:551]
    assert np.array_equal(read_vsvio_imu(tmp_path / 'k07/imus/07.mat', 6), real)
    gt = read_poses(kitti_data / 'poses' / '07.txt').poses_w_cam[50:56]
    written = read_poses(tmp_path / 'k07/poses/07.txt').poses_w_cam
    assert np.allclose(written, np.linalg.inv(gt[0]) @ gt, atol=1e-8)


def test_degradations_are_recorded_and_dropouts_are_nan(tmp_path):
    degs = (Degradation('blackout', 1, 2), Degradation('imu_dropout', 3, 3))
    synthesize(SynthConfig(frames=5, degradations=degs, **SMALL), tmp_path / 'd', progress=False)
    back, _ = read_sidecar(tmp_path / 'd/sequences/00/degradations.json')
    assert tuple(back) == degs
    imu = read_vsvio_imu(tmp_path / 'd/imus/00.mat', 5)
    assert np.array_equal(np.nonzero(np.isnan(imu[:, 0]))[0], [30])
    import cv2

    black = cv2.imread(str(tmp_path / 'd/sequences/00/image_2/000001.png'))
    assert black.max() == 0


def test_bad_config_and_existing_output(tmp_path):
    synthesize(SynthConfig(frames=2, **SMALL), tmp_path / 'x', progress=False)
    with pytest.raises(XirvioError, match='already exists; pass --overwrite'):
        synthesize(SynthConfig(frames=2, **SMALL), tmp_path / 'x', progress=False)
    synthesize(SynthConfig(frames=3, **SMALL), tmp_path / 'x', overwrite=True, progress=False)
    assert read_odometry_sequence(tmp_path / 'x', '00').frames == 3
    with pytest.raises(XirvioError, match='--imu needs --trajectory'):
        synthesize(SynthConfig(frames=2, imu_mat=Path('a.mat'), **SMALL), tmp_path / 'y')
    with pytest.raises(XirvioError, match='ends past the last frame'):
        synthesize(
            SynthConfig(frames=2, degradations=(Degradation('dark', 0, 5),), **SMALL),
            tmp_path / 'y',
        )
    assert sorted(p.name for p in tmp_path.iterdir()) == ['x']


def _raw(tmp_path, name, **kw):
    synthesize(SynthConfig(layout='raw', seed=6, **SMALL, **kw), tmp_path / name, progress=False)
    return read_raw_drive(tmp_path / name / '2011_09_26' / '2011_09_26_drive_0001_sync')


def test_one_drive_at_10_and_30_hz(tmp_path):
    ten, thirty = (
        _raw(tmp_path, 'ten', seconds=1.0),
        _raw(tmp_path, 'thirty', seconds=1.0, camera_hz=30),
    )
    frame_t = [thirty.cameras[2].t_ns - DEFAULT_START_NS, ten.cameras[2].t_ns - DEFAULT_START_NS]
    assert frame_t[0].tolist() == [round(k * 1e9 / 30) for k in range(31)]
    assert frame_t[1].tolist() == [k * 100_000_000 for k in range(11)]
    assert len(thirty.cameras[2].paths) == 31 and thirty.oxts.t_ns.size == 31
    # The IMU (and its 100 Hz OXTS) is the same drive's, packet for packet.
    assert np.array_equal(thirty.oxts_100hz.t_ns, ten.oxts_100hz.t_ns)
    assert np.array_equal(thirty.oxts_100hz.values, ten.oxts_100hz.values)
    # The ground truth at the images: the same poses at the shared stamps, ...
    assert np.array_equal(thirty.oxts.t_ns, thirty.cameras[2].t_ns)
    truth30, truth10 = oxts_poses_enu(thirty.oxts), oxts_poses_enu(ten.oxts)
    np.testing.assert_array_equal(truth30[::3], truth10)
    # ... and at the others a pose on the path, between the IMU packets around it.
    dense = oxts_poses_enu(ten.oxts_100hz)[:, :3, 3]
    for k in (1, 2, 16):
        i = int(frame_t[0][k] // 10_000_000)
        w = (frame_t[0][k] - i * 10_000_000) / 10_000_000
        between = (1 - w) * dense[i] + w * dense[i + 1]
        assert np.linalg.norm(truth30[k, :3, 3] - between) < 2e-3  # metres (OXTS text precision)
    with pytest.raises(XirvioError, match='use --layout raw for other camera rates'):
        synthesize(SynthConfig(frames=3, camera_hz=30, **SMALL), tmp_path / 'odo')
    assert not (tmp_path / 'odo').exists()


def test_30_hz_raw_through_kitti2bag_is_a_30_hz_image_topic(tmp_path, capsys):
    from xirvio_ros.app.cli import main
    from xirvio_ros.bag.kitti2bag import camera_topics
    from xirvio_ros.bag.reader import read_topics

    src = tmp_path / 'raw'
    synth = ['synth', '--fps', '30', '--layout', 'raw', '--seconds', '0.5', '--size', '64x128']
    assert main([*synth, '--seed', '2', '--out', str(src), '--quiet']) == 0
    assert '16 at 64x128, 0.5 s at 30 Hz' in capsys.readouterr().out
    bag = tmp_path / 'bag'
    assert main(['kitti2bag', str(src / '2011_09_26'), '-o', str(bag), '--quiet']) == 0
    image, _ = camera_topics(2)
    msgs = read_topics(bag, [image, '/kitti/oxts/imu'])
    stamps = np.array([t for t, _ in msgs[image]])
    assert stamps.size == 16 and np.isin(np.diff(stamps), [33_333_333, 33_333_334]).all()
    assert len(msgs['/kitti/oxts/imu']) == 51  # 100 Hz over 0.5 s


def test_bad_rates_and_lengths_are_one_line(tmp_path, capsys):
    from xirvio_ros.app.cli import main

    for args, said in [
        (['--fps', '61'], '--fps: must be >= 1 and <= 60, got 61'),
        (['--fps', '20'], '--fps 20: the odometry layout holds 10 Hz images only'),
        (['--frames', '5', '--seconds', '2'], "--frames and --seconds both give the drive's"),
        (['--seconds', '0.05', '--layout', 'raw'], '--seconds 0.05 at 10 Hz holds fewer than 2'),
    ]:
        assert main(['synth', '--out', str(tmp_path / 's'), '--quiet', *args]) == 1
        err = capsys.readouterr().err
        assert said in err and err.count('\n') == 1, err
    assert list(tmp_path.iterdir()) == []


def test_a_handheld_walk_at_20_hz_through_the_command(tmp_path, capsys):
    from xirvio_ros.app.cli import main

    src = tmp_path / 'walk'
    walk = ['synth', '--motion', 'handheld', '--fps', '20', '--layout', 'raw', '--seconds', '3']
    args = [*walk, '--size', '48x64', '--camera', 'hfov:65', '--seed', '4', '--quiet']
    assert main([*args, '--out', str(src)]) == 0
    said = capsys.readouterr().out
    assert '61 at 48x64, 3.0 s at 20 Hz' in said, said
    drive = read_raw_drive(src / '2011_09_26' / '2011_09_26_drive_0001_sync')
    truth_m = oxts_poses_enu(drive.oxts)[:, :3, 3]
    speed = np.linalg.norm(np.diff(truth_m[:, :2], axis=0), axis=1) * 20.0
    assert speed.max() <= 1.5 and 0.2 <= speed.mean()  # a walk, not a drive
    assert main([*args, '--out', str(tmp_path / 'car'), '--motion', 'car']) == 0
    assert 'top speed 1.' not in capsys.readouterr().out  # the car drives at 3-14 m/s
    poses = tmp_path / 'poses.txt'
    poses.write_text('1 0 0 0 0 1 0 0 0 0 1 0\n' * 40)
    assert main([*args, '--out', str(tmp_path / 'x'), '--trajectory', str(poses)]) == 1
    err = capsys.readouterr().err
    assert '--motion handheld shapes the procedural path; --trajectory gives its own' in err
    assert err.count('\n') == 1 and not (tmp_path / 'x').exists()


def test_ctrl_c_leaves_nothing(tmp_path):
    out = tmp_path / 'big'
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'xirvio_ros.app.cli',
            'synth',
            '--frames',
            '400',
            '--size',
            '64x128',
            '--out',
            str(out),
            '--quiet',
        ],
        stderr=subprocess.PIPE,
        text=True,
        # A shell that starts jobs in the background hands them SIGINT ignored; Ctrl-C is what
        # this test is about, so give the child the default disposition back.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 60
    while (
        not list(tmp_path.glob('.big.partial-*/big/sequences/00/image_2/*.png'))
        and time.time() < deadline
    ):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # 130 from main(); under parallel load CPython was once seen to end the process by SIGINT
    # after main() had caught the interrupt and printed its line. Both mean 'interrupted'.
    assert proc.returncode in (130, -signal.SIGINT), err
    assert 'interrupted' in err and 'Traceback' not in err
    assert os.listdir(tmp_path) == []
