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
from xirvio_ros.core.geometry import matrix_from_pose6
from xirvio_ros.kitti.drive_map import ODOMETRY_TO_RAW
from xirvio_ros.kitti.poses import read_poses, write_poses


@pytest.mark.parametrize('seq', [f'{i:02d}' for i in range(11)])
def test_all_ground_truth_files(kitti_data, seq):
    poses = read_poses(kitti_data / 'poses' / f'{seq}.txt')
    assert not poses.indexed
    # One pose per frame of the raw drive span the sequence was cut from.
    assert poses.poses_w_cam.shape == (ODOMETRY_TO_RAW[seq].frames, 4, 4)
    assert np.allclose(poses.poses_w_cam[0], np.eye(4), atol=1e-5)
    assert np.array_equal(poses.frame_index, np.arange(poses.frame_index.size))


def test_real_results_in_both_formats(kitti_data):
    plain = read_poses(kitti_data / 'results' / 'example_1' / '09.txt')
    indexed = read_poses(kitti_data / 'results' / 'example_0' / '09.txt')
    assert not plain.indexed and indexed.indexed
    assert plain.poses_w_cam.shape[0] == 1591
    assert indexed.frame_index.size < 1591 and np.all(np.diff(indexed.frame_index) > 0)


@pytest.mark.parametrize('indexed', [False, True])
def test_write_read_round_trip(tmp_path, indexed):
    poses = matrix_from_pose6(np.random.default_rng(0).normal(size=(5, 6)))
    idx = np.array([0, 2, 3, 7, 9]) if indexed else None
    write_poses(tmp_path / 'p.txt', poses, idx)
    back = read_poses(tmp_path / 'p.txt')
    assert back.indexed == indexed
    assert np.allclose(back.poses_w_cam, poses, atol=1e-8)
    if indexed:
        assert np.array_equal(back.frame_index, idx)


@pytest.mark.parametrize(
    ('text', 'message'),
    [
        ('1 0 0 0 0 1 0 0 0 0 1\n', r'p.txt:1: expected 12 numbers'),
        ('1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 x 0 0 1 0\n', r'p.txt:2: expected 12 numbers'),
        ('1 0 0 0 0 1 0 0 0 0 1 0\n3 1 0 0 0 0 1 0 0 0 0 1 0\n', r'p.txt:2: mixes'),
        ('2 0 0 0 0 1 0 0 0 0 1 0\n', r'p.txt:1: the 3x3 part is not a rotation'),
        (
            '5 1 0 0 0 0 1 0 0 0 0 1 0\n4 1 0 0 0 0 1 0 0 0 0 1 0\n',
            r'p.txt:2: frame index 4 does not',
        ),
        ('', 'no poses'),
    ],
)
def test_bad_pose_files(tmp_path, text, message):
    (tmp_path / 'p.txt').write_text(text)
    with pytest.raises(XirvioError, match=message):
        read_poses(tmp_path / 'p.txt')
