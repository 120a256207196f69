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

"""Fault class: lost input. An output never is, contains or sits inside an input."""

import shutil

import pytest


@pytest.mark.parametrize(
    ('where', 'relation'),
    [
        ('drive', 'is the input'),
        ('day', 'contains the input'),
        ('extract', 'drive_0001_extract'),  # the 100 Hz OXTS beside the drive are read too
        ('inside', 'sits inside the input'),
    ],
)
def test_kitti2bag_never_replaces_its_source(xirvio, raw_drive_copy, where, relation):
    day = raw_drive_copy.parent
    out = {
        'drive': raw_drive_copy,
        'day': day,
        'extract': day / '2011_09_26_drive_0001_extract',
        'inside': raw_drive_copy / 'bag',
    }[where]
    before = xirvio.tree(day)
    xirvio.fails('kitti2bag', raw_drive_copy, '-o', out, '--overwrite', '--quiet', match=relation)
    assert xirvio.tree(day) == before


def test_kitti2bag_odometry_root_is_not_replaced(xirvio, synth_odometry, tmp_path):
    root = tmp_path / 'odo'
    shutil.copytree(synth_odometry, root)
    before = xirvio.tree(root)
    for out in (root, root / 'poses' / '00.txt', tmp_path):
        xirvio.fails('kitti2bag', root, '-o', out, '--overwrite', '--quiet', match='the input')
    assert xirvio.tree(root) == before


def test_export_never_replaces_its_checkpoint(xirvio, fault_ckpt, tmp_path):
    ckpt = tmp_path / 'ckpt.pt'
    shutil.copy(fault_ckpt, ckpt)
    before = ckpt.read_bytes()
    xirvio.fails('export', ckpt, '-o', ckpt, '--overwrite', match='is the input')
    xirvio.fails('export', ckpt, '-o', tmp_path, '--overwrite', match='contains the input')
    assert ckpt.read_bytes() == before


def test_replay_never_replaces_its_bag(xirvio, fault_bag, fault_model, tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(fault_bag, bag)
    before = xirvio.tree(bag)
    xirvio.fails('replay', bag, '--model', fault_model, '-o', bag, '--overwrite', '--quiet',
                 '--plots', tmp_path / 'plots', match='is the input')  # fmt: skip
    assert xirvio.tree(bag) == before


def test_synth_never_replaces_its_trajectory(xirvio, synth_odometry, tmp_path):
    shutil.copytree(synth_odometry / 'poses', tmp_path / 'kitti' / 'poses')
    poses = tmp_path / 'kitti' / 'poses' / '00.txt'
    before = poses.read_bytes()
    args = ['--trajectory', poses, '--frames', 3, '--size', '32x64', '--out', tmp_path / 'kitti']
    xirvio.fails('synth', *args, '--overwrite', '--quiet', match='contains the input')
    assert poses.read_bytes() == before


def test_overwrite_replaces_only_an_earlier_output(xirvio, synth_odometry, tmp_path, monkeypatch):
    mine = tmp_path / 'mine'
    mine.mkdir()
    (mine / 'thesis.tex').write_text('years of work\n')
    monkeypatch.chdir(mine)
    synth = ['synth', '--frames', 2, '--size', '32x64', '--overwrite', '--quiet', '--out']
    xirvio.fails(*synth, '.', match='the current folder')
    xirvio.fails(*synth, tmp_path, match='the current folder or one above it')
    xirvio.fails(*synth, mine, match='the current folder')
    monkeypatch.chdir(tmp_path)
    xirvio.fails(*synth, mine, match='not a KITTI layout written by xirvio synth')
    xirvio.fails('kitti2bag', synth_odometry, '-o', mine, '--overwrite', '--quiet',
                 match='not a rosbag2 folder')  # fmt: skip
    assert (mine / 'thesis.tex').read_text() == 'years of work\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['mine']


def test_replay_plots_never_go_into_the_bag(xirvio, fault_bag, fault_model, tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(fault_bag, bag)
    before = xirvio.tree(bag)
    xirvio.fails('replay', bag, '--model', fault_model, '--plots', bag / 'plots', '--quiet',
                 match='sits inside the input')  # fmt: skip
    assert xirvio.tree(bag) == before
