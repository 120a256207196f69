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
Fault class: unchecked arguments. Every number has a range, stated in --help; data caps.

The node's parameters too: a pose (extrinsic) names the bad number, the frames are frame ids
that differ. A comment names the case of issue 20's table a test comes from (E07, N04, ...).
"""

import time

import pytest
from xirvio_ros.app.cli import build_parser
from xirvio_ros.app.cli.args import subcommand_options
from xirvio_ros.core.errors import XirvioError


TRAIN = ['train', '--data', 'nowhere', '--out', 'nowhere']
REPLAY = ['replay', 'nowhere', '--model', 'nowhere.ts']
EVAL = ['eval', '--gt', 'nowhere', '--results', 'nowhere', '--seqs', '00']


@pytest.mark.parametrize(
    ('args', 'match'),
    [
        ([*TRAIN, '--batch', '0'], '--batch: must be 1..4096'),
        ([*TRAIN, '--batch', '-4'], '--batch: must be 1..4096'),
        ([*TRAIN, '--max-steps', '0'], '--max-steps: must be 1..'),
        ([*TRAIN, '--checkpoint-every', '0'], '--checkpoint-every: must be 1..'),
        ([*TRAIN, '--lr', '-1'], '--lr: must be > 0'),
        ([*TRAIN, '--lr', 'nan'], '--lr: must be > 0'),
        ([*TRAIN, '--dropout', '2'], '--dropout: must be >= 0 and <= 0.95'),
        ([*TRAIN, '--seed', '-1'], '--seed: must be 0..'),
        ([*TRAIN, '--flow-size', '0x0'], '--flow-size: 0x0: each side 8..1024'),
        ([*TRAIN, '--batch', 'many'], "--batch: expected an integer 1..4096, got 'many'"),
        ([*EVAL, '--repeats', '0'], '--repeats: must be 1..100'),
        ([*REPLAY, '--iterations', '-2'], '--iterations: must be 1..64'),
        ([*REPLAY, '--iterations', '65'], '--iterations: must be 1..64'),
        ([*REPLAY, '--samples', '0'], '--samples: must be 1..64'),
        (['synth', '--out', 'nowhere', '--first-frame', '-5'], '--first-frame: must be 0..'),
        (['synth', '--out', 'nowhere', '--size', '100000x100000'], 'each side 16..4096'),
        (['bench', 'convert', '--repeats', '0'], '--repeats: must be 1..100'),
        (['synth'], 'the following arguments are required: --out'),
    ],
)
def test_bad_arguments_are_one_line_and_exit_1(xirvio, args, match):
    began = time.perf_counter()
    xirvio.fails(*args, match=match)
    assert time.perf_counter() - began < 5  # refused at the command line, before any work


def test_every_numeric_option_has_a_range_in_its_help():
    options = list(subcommand_options(build_parser()))
    assert {'synth', 'train', 'replay', 'play', 'bench'} <= {name for name, _, _ in options}
    for name, strings, action in options:
        unchecked = action.type in (int, float) and action.choices is None
        assert not unchecked, f'xirvio {name} {list(strings)}: no range'
        describe = getattr(action.type, 'describe', None)
        if describe is not None:
            assert describe() in (action.help or ''), (name, action.dest)


def test_train_batch_is_capped_by_the_windows(xirvio, synth_odometry, flow_cache, tmp_path):
    run = tmp_path / 'run'
    xirvio.fails('train', '--data', synth_odometry, '--out', run, '--batch', 64, '--max-steps', 1,
                 '--cache', flow_cache, '--quiet', match='more than the')  # fmt: skip
    assert not run.exists()  # a failed start leaves no empty run folder


def test_random_degradations_are_capped_by_the_frames(xirvio, tmp_path):
    xirvio.fails('synth', '--frames', 3, '--size', '32x64', '--random-degradations', 1000,
                 '--out', tmp_path / 's', '--quiet', match='hold at most 0')  # fmt: skip
    assert not (tmp_path / 's').exists()


def test_start_stamps_fit_a_ros_stamp(xirvio, tmp_path):
    for start in ('9999-12-31 23:59:59', '2038-01-19 03:14:07', '1900-01-01 00:00:00'):
        xirvio.fails('synth', '--frames', 3, '--size', '32x64', '--layout', 'raw', '--start',
                     start, '--out', tmp_path / 's', '--quiet', match='2038-01-19')  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_kitti2bag_start_keeps_every_stamp_in_ros_range(xirvio, synth_odometry, tmp_path):
    # F12: "internal error error: 'i' format requires -2147483648 <= number <= 2147483647".
    line = xirvio.fails('kitti2bag', synth_odometry, '-o', tmp_path / 'bag', '--quiet', '--start',
                        '2038-01-19 03:14:07', match='the image stamped 2038-01-19')  # fmt: skip
    assert 'the range of a ROS 2 stamp' in line and 'earlier --start' in line
    assert list(tmp_path.iterdir()) == []


# Options and the node's parameters (E07, N04, N11, N12; N05, N06 in test_inputs.py) --------


def test_a_zero_quaternion_option_is_named(xirvio, synth_bag, tiny_model, tmp_path):
    # E07: "a pose is x y z qx qy qz qw (a non-zero quaternion), got [...]": no option named.
    for option in ('--imu-extrinsic', '--extrinsic'):
        said = f'{option}: rotation quaternion (x, y, z, w) (0, 0, 0, 0) has norm 0'
        xirvio.fails('replay', synth_bag, '--model', tiny_model, option, *[0] * 7, match=said)


@pytest.mark.parametrize(
    ('values', 'said'),
    [
        ([float('nan'), 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 'extrinsic x is nan; expected a finite'),
        ([0.0, 0.0, 1e300, 0.0, 0.0, 0.0, 1.0], 'extrinsic z is 1e+300; expected a finite'),
        ([1.0, 2.0], 'or [x, y, z, qx, qy, qz, qw], got 2 numbers'),
    ],
)
def test_a_pose_parameter_names_the_bad_number(values, said):
    # N04: "extrinsic must be [0.0] (from TF) or [x, y, z, qx, qy, qz, qw]" for 7 numbers.
    from xirvio_ros.core.options import pose_parameter, validate_parameter

    with pytest.raises(XirvioError) as exc:
        pose_parameter('extrinsic', values)
    assert said in str(exc.value) and 'pass -p "extrinsic:=' in str(exc.value)
    assert said in validate_parameter('extrinsic', values)  # the run-time check says the same


@pytest.mark.parametrize(
    ('odom', 'base', 'said'),
    [
        ('base_link', 'base_link', "odom_frame and base_frame are both 'base_link'"),  # N11
        ('', 'base_link', "odom_frame must be a frame id such as odom or base_link, got ''"),
        ('odom', ' ', 'base_frame must be a frame id'),  # N12
        ('/odom', 'base_link', "odom_frame '/odom': a tf2 frame id has no leading slash"),
    ],
)
def test_frame_parameters_are_frame_ids_that_differ(odom, base, said):
    from xirvio_ros.core.options import frame_parameters

    with pytest.raises(XirvioError) as exc:
        frame_parameters(odom, base)
    assert said in str(exc.value)
    assert frame_parameters('odom', 'base_link') == ('odom', 'base_link')


def test_resume_with_another_variant_is_refused(xirvio, fault_ckpt, synth_odometry, tmp_path):
    # Round 2's open case: --resume --variant s continued the tiny run as tiny, without a word.
    run = tmp_path / 'run'
    run.mkdir()
    (run / 'ckpt.pt').write_bytes(fault_ckpt.read_bytes())
    xirvio.fails(
        'train', '--data', synth_odometry, '--out', run, '--resume', '--variant', 's', '--quiet',
        match='--variant s: ' + str(run / 'ckpt.pt') + ' is a run of XIRVIO-tiny',
    )  # fmt: skip


def test_a_flow_cache_inside_the_data_is_refused(xirvio, synth_odometry, tmp_path):
    # Round 2's open case: train --cache DATA/cache wrote into the input.
    xirvio.fails(
        'train', '--data', synth_odometry, '--out', tmp_path / 'run', '--cache',
        synth_odometry / 'cache', '--max-steps', '1', '--quiet',
        match=f'sits inside the input {synth_odometry}',
    )  # fmt: skip
    assert not (synth_odometry / 'cache').exists()


def test_twenty_thousand_topics_make_one_short_line(xirvio, synth_bag):
    # 20,000 --topics names printed one line of 169,085 characters.
    names = [f'/t{i}' for i in range(20_000)]
    line = xirvio.fails('play', synth_bag, '--topics', *names, match='and 19992 more')
    assert len(line) < 1000
