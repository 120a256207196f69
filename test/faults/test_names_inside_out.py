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
Fault class: writes outside ``--out``. Names follow the KITTI patterns; nothing escapes.

Nor is anything read outside the folders given: a sequence name is never made into a path
(B08 of issue 20's table).
"""

import os

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.poses import write_poses


@pytest.mark.parametrize(
    ('args', 'match'),
    [
        (['--layout', 'raw', '--date', '../../../x'], 'YYYY_MM_DD'),
        (['--layout', 'raw', '--date', '2011_13_45'], 'YYYY_MM_DD'),
        (['--layout', 'raw', '--drive', '../../x'], 'four digits'),
        (['--layout', 'raw', '--drive', '1'], 'four digits'),
        (['--sequence', '../../../x'], 'two digits'),
        (['--sequence', '../../x'], 'two digits'),
        (['--sequence', 'ABSOLUTE'], 'two digits'),  # a path outside --out
    ],
)
def test_synth_names_are_kitti_names(xirvio, tmp_path, args, match):
    out = tmp_path / 'a' / 'b' / 'out'
    out.parent.mkdir(parents=True)
    args = [str(tmp_path / 'abs') if a == 'ABSOLUTE' else a for a in args]
    xirvio.fails('synth', '--frames', 2, '--size', '32x64', '--out', out, '--quiet', *args,
                 match=match)  # fmt: skip
    written = [os.path.join(d, f) for d, _, files in os.walk(tmp_path) for f in files]
    assert written == [] and os.listdir(out.parent) == []


def test_kitti2bag_sequence_is_a_kitti_name(xirvio, synth_odometry, tmp_path):
    xirvio.fails('kitti2bag', synth_odometry, '--sequence', '../../poses', '-o', tmp_path / 'b',
                 '--quiet', match='name of a folder')  # fmt: skip
    assert os.listdir(tmp_path) == []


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
