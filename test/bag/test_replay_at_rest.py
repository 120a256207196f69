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


"""Standing still on a real recording: the EuRoC excerpt at rest, through replay."""

from pathlib import Path

import numpy as np
import pytest
from xirvio_ros.app.cli import main
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.geometry import so3_log
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.runtime.status import diagnostics_summary


ROOT = Path(__file__).resolve().parents[2]
MICRO = ROOT.parent / 'shared' / 'data' / 'euroc' / 'V1_01_easy_micro'
SHIPPED = ROOT / 'models' / 'xirvio_synth.ts'


@pytest.fixture(scope='module')
def euroc_bag(tmp_path_factory) -> Path:
    if not MICRO.is_dir():
        pytest.skip(f'the real EuRoC excerpt is not at {MICRO}')
    bag = tmp_path_factory.mktemp('euroc') / 'v1'
    gt = MICRO / 'groundtruth_tum.txt'
    assert main(['euroc2bag', str(MICRO), '-o', str(bag), '--gt', str(gt), '--quiet']) == 0
    return bag


def _path(summary):
    poses = [np.eye(4)] + [
        p for e in summary.estimates for _, p in (e.extra or [(e.t_ns, e.pose)])
    ]
    return np.array(poses)


def test_a_robot_at_rest_stays_put_with_a_consistent_covariance(euroc_bag):
    # Before the rest detector: a 52.4 m path and 39.6 deg over these 4.7 s at rest.
    summary = replay(euroc_bag, SHIPPED, seed=0, progress=False)
    poses = _path(summary)
    # The 20 Hz camera is used at the model's 10 Hz: 48 of the 95 frames, 45 estimates.
    assert len(summary.estimates) == 45 and summary.stats.skipped_frames == 47
    assert any('camera rate 20.0 Hz, used 10.0 Hz' in line for line in summary.lines())
    assert path_length_m(poses) < 0.10
    assert np.degrees(np.linalg.norm(so3_log(poses[-1][:3, :3]))) < 1.0
    assert np.abs(np.array([e.twist for e in summary.estimates])).max() < 1e-12  # zero twist
    assert summary.consistency['position'].mean_nees < 10
    s = summary.stats
    assert s.stops == 1 and s.rest_steps >= 45 and s.at_rest
    # The ADIS16448's bias, 0.08 rad/s about its z (base_link's x), learnt and shown.
    assert s.gyro_bias_rps is not None and abs(s.gyro_bias_rps[0] - 0.08) < 0.01
    assert any('at rest: ' in line and 'gyro bias' in line for line in summary.lines())
    _, _, values = diagnostics_summary(s, 0.0, 0.0)
    assert (
        values['at rest'].startswith('yes (')
        and '+0.07' in values['gyro bias [rad/s] (learnt at rest)']
    )


def test_without_the_rest_detector_the_model_alone_drifts(euroc_bag):
    summary = replay(euroc_bag, SHIPPED, seed=0, progress=False, rest_detection=False)
    assert path_length_m(_path(summary)) > 1.0  # what the detector is for
    _, _, values = diagnostics_summary(summary.stats, 0.0, 0.0)
    assert values['at rest'].startswith('off')
