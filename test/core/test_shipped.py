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
Where vio_node's default model is found, and what it does on held-out windows.

The held-out piece: KITTI 10 (never trained on) from frame 790, with a 140 deg turn, 120
synthetic frames along the real trajectory with the real IMU, through KITTI 10's own camera at
0.35 of its size, as the learning benchmark renders them.
"""

from pathlib import Path

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.shipped import default_model_path, model_dirs
from xirvio_ros.learning.evaluate import evaluate_sequence, gyro_follow, gyro_in_camera, load_model
from xirvio_ros.learning.flowcache import FlowSettings
from xirvio_ros.learning.windows import load_sequence, SequenceSteps
from xirvio_ros.modelfile.load import load_exported
from xirvio_ros.synth.sequence import SynthConfig, synthesize


ROOT = Path(__file__).resolve().parents[2]


def test_a_checkout_finds_its_models_folder(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)  # as with the pip wheels only
    assert model_dirs()[-1] == ROOT / 'models'
    assert default_model_path('README.md') == ROOT / 'models' / 'README.md'


def test_an_installed_share_folder_comes_first(monkeypatch, tmp_path: Path) -> None:
    share = tmp_path / 'share'
    (share / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (share / 'ament_index' / 'resource_index' / 'packages' / 'xirvio_ros').write_text('')
    (share / 'xirvio_ros' / 'models').mkdir(parents=True)
    (share / 'xirvio_ros' / 'models' / 'm.ts').write_bytes(b'x')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert default_model_path('m.ts') == share / 'xirvio_ros' / 'models' / 'm.ts'


def test_no_model_says_where_it_looked() -> None:
    with pytest.raises(XirvioError, match='model_path:=PATH') as err:
        default_model_path('none.ts')
    assert str(ROOT / 'models') in str(err.value)


MODEL = ROOT / 'models' / 'xirvio_synth.ts'


@pytest.fixture(scope='module')
def turn(kitti_data: Path, tmp_path_factory) -> tuple[Path, SequenceSteps]:
    root = tmp_path_factory.mktemp('turn') / 'odometry'
    cfg = SynthConfig(
        frames=120, first_frame=790, height=130, width=429, camera='kitti:10', sequence='10',
        seed=210,
        trajectory=kitti_data / 'poses' / '10.txt', imu_mat=kitti_data / 'imus' / '10.mat',
    )  # fmt: skip
    synthesize(cfg, root, progress=False)
    model = load_model(MODEL)  # its flow settings: the canonical view, if it has one
    settings = FlowSettings.of_model(model.config, model.flow_preset)
    seq = load_sequence(root, '10', settings, cache_dir=root.parent / 'flows', progress=False)
    return root, seq


@pytest.mark.slow
def test_rotation_follows_the_integrated_gyro(turn: tuple[Path, SequenceSteps]) -> None:
    root, seq = turn
    model = load_exported(MODEL)[0].model
    result = evaluate_sequence(model, seq, 16, seed=0)
    gyro = gyro_in_camera(root, '10', seq)[: result.relative.shape[0]]
    pred = gyro_follow(result.relative, gyro)
    truth = gyro_follow(seq.targets[: gyro.shape[0]].astype(np.float32), gyro)
    # Yaw (the camera's y axis), where the car turns: as the issue asks.
    corr, slope = pred['y']
    assert corr >= 0.99 and abs(slope - 1.0) <= 0.05, pred
    # Pitch and roll rates are a few mrad a step, and there the ground truth itself follows
    # the gyro with a correlation of only 0.86-0.88 (KITTI 05, 07, 10): a model that learned
    # the true rotation cannot reach 0.99. It must follow the gyro at least as closely as the
    # ground truth does, at about the gyro's size: the model of the canonical camera follows
    # them with slopes 0.91-0.97 over the whole of 05, 07 and 10 and 0.90 (roll) on this piece.
    for axis in ('x', 'z'):
        corr, slope = pred[axis]
        assert corr >= truth[axis][0] - 0.02 and abs(slope - 1.0) <= 0.12, (axis, pred, truth)
