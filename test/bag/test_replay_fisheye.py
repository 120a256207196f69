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

"""A fisheye (``equidistant`` CameraInfo) through kitti2bag and replay: the pinhole's path."""

from dataclasses import replace
from pathlib import Path
import shutil

import numpy as np
import pytest
from xirvio_ros.bag.kitti2bag import convert
from xirvio_ros.bag.reader import read_topics
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.camera import fisheye_image, Intrinsics, pinhole
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.files.images import read_image_file, write_image_file
from xirvio_ros.kitti.calib import OdometryCalib, read_odometry_calib, write_odometry_calib
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.messages.convert import camera_info_intrinsics
from xirvio_ros.synth.sequence import SynthConfig, synthesize


SHIPPED = Path(__file__).resolve().parents[2] / 'models' / 'xirvio_synth.ts'
INFO = '/kitti/camera_color_left/camera_info'
#: A 160 x 120 fisheye of 120 deg across (k1..k4 as a RealSense T265's) and the wide pinhole
#: (124 x 96 deg, finer everywhere) whose images it is made from.
FISHEYE = Intrinsics(75.0, 75.0, 79.5, 59.5, 160, 120, (-0.0078, 0.045, -0.042, 0.0078), True)
WIDE = pinhole((90.0, 90.0, 169.5, 99.5), (200, 340))


def _fisheye_drive(wide_root: Path, out: Path, fisheye: Intrinsics) -> Path:
    """Copy the drive ``wide_root`` (rendered by WIDE) to ``out``, seen through ``fisheye``."""
    shutil.copytree(wide_root, out)
    seq = out / 'sequences' / '00'
    for png in sorted(seq.glob('image_[0-3]/*.png')):
        write_image_file(png, fisheye_image(read_image_file(png), WIDE, fisheye))
    calib = read_odometry_calib(seq / 'calib.txt')
    proj = calib.projections.copy()
    proj[:, :, :3] = fisheye.k
    proj[:, 0, 3] *= fisheye.fx / WIDE.fx  # the stereo term fx t_x
    write_odometry_calib(seq / 'calib.txt', OdometryCalib(proj, calib.t_cam0_velo))
    return out


def _bag(root: Path, fisheye_k=None, frames=None) -> Path:
    bag = root.with_name(root.name + '_bag')
    source = select_frames(open_source(root), None, frames)
    convert(source, bag, progress=False, fisheye_k=fisheye_k)
    return bag


def _positions(summary) -> np.ndarray:
    steps = [p for e in summary.estimates for _, p in (e.extra or [(e.t_ns, e.pose)])]
    return np.array([np.zeros(3)] + [p[:3, 3] for p in steps])


@pytest.fixture(scope='module')
def wide_drive(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp('fisheye') / 'wide'
    spec = f'{WIDE.fx},{WIDE.fy},{WIDE.cx},{WIDE.cy}'
    cfg = SynthConfig(frames=16, height=WIDE.height, width=WIDE.width, camera=spec, seed=0)
    synthesize(cfg, root, progress=False)
    return root


def test_a_fisheye_drive_gives_the_pinhole_path(wide_drive):
    fish_bag = _bag(_fisheye_drive(wide_drive, wide_drive.with_name('fish'), FISHEYE),
                    FISHEYE.distortion)  # fmt: skip
    info = read_topics(fish_bag, [INFO])[INFO][0][1]
    assert info.distortion_model == 'equidistant' and list(info.d) == list(FISHEYE.distortion)
    assert camera_info_intrinsics(info, INFO) == FISHEYE
    pin = replay(_bag(wide_drive), SHIPPED, seed=0, progress=False)
    fish = replay(fish_bag, SHIPPED, seed=0, progress=False)
    assert len(fish.estimates) == len(pin.estimates) == 13
    assert fish.stats.view_coverage == 1.0  # 120 deg across: all of the canonical 82 deg
    a, b = _positions(pin), _positions(fish)
    length = path_length_m(a)
    assert length > 5.0  # the drive moves: the 3 % below is of a real path
    assert abs(path_length_m(b) / length - 1) < 0.03
    assert np.linalg.norm(a - b, axis=1).max() < 0.03 * length


def test_a_narrow_fisheye_reports_its_coverage(wide_drive):
    narrow = replace(FISHEYE, fx=200.0, fy=200.0)  # 46 x 34 deg: narrower than the view
    narrow_drive = _fisheye_drive(wide_drive, wide_drive.with_name('narrow'), narrow)
    bag = _bag(narrow_drive, narrow.distortion, frames=5)  # one estimate is enough here
    summary = replay(bag, SHIPPED, seed=0, progress=False)
    assert 0.3 < summary.stats.view_coverage < 0.7
    shown = f'{summary.stats.view_coverage:.0%}'
    assert any(f"sees {shown} of the model's canonical view" in w for w in summary.warnings)


def test_fisheye_coefficients_that_are_not_numbers_are_refused(wide_drive, tmp_path):
    source = select_frames(open_source(wide_drive), None, None)
    with pytest.raises(XirvioError, match=r'fisheye coefficients \[0.0, nan, 0.0, 0.0\]'):
        convert(source, tmp_path / 'bag', progress=False, fisheye_k=(0.0, float('nan'), 0.0, 0.0))
    assert not (tmp_path / 'bag').exists()
