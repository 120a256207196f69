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


"""The paper's KITTI split: which sequences a run trains on, and what it says about them."""

import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.loop import train
from xirvio_ros.learning.train.splits import EVAL_SEQUENCES, TRAIN_SEQUENCES, training_sequences


def test_the_split_is_the_papers():
    assert TRAIN_SEQUENCES == ('00', '01', '02', '06', '08', '09')
    assert EVAL_SEQUENCES == ('05', '07', '10')


def test_paper_split_is_the_default_for_kitti_names():
    names = ['00', '01', '04', '05', '06', '07', '10', '11', 'city']
    keep, notes = training_sequences(names, [])
    assert keep == ['00', '01', '06', 'city']  # 04 never, 05/07/10 held out, 11 not in the split
    assert any('04 05 07 10 11' in n for n in notes)
    assert not any('warning' in n for n in notes)


def test_an_evaluation_sequence_in_training_is_warned_about():
    keep, notes = training_sequences(['00', '05', '07'], ['00', '05'])
    assert keep == ['00', '05']
    assert notes == [
        'warning: sequence 05 is evaluated in the paper split and is in the training set'
    ]


def test_training_refuses_a_root_with_only_held_out_sequences(synth_odometry, tmp_path):
    root = tmp_path / 'only05'
    (root / 'sequences').mkdir(parents=True)
    (root / 'poses').mkdir()
    (root / 'imus').mkdir()
    (root / 'sequences' / '05').symlink_to(synth_odometry / 'sequences' / '00')
    (root / 'poses' / '05.txt').symlink_to(synth_odometry / 'poses' / '00.txt')
    (root / 'imus' / '05.mat').symlink_to(synth_odometry / 'imus' / '00.mat')
    cfg = TrainConfig(data=[root], out=tmp_path / 'run', progress=False, cache_dir=tmp_path)
    with pytest.raises(XirvioError, match='need --seqs'):
        train(cfg)
