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

"""Checkpoints: plain data read with weights_only=True, parts checked, weights that fit."""

import pytest
import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.learning.checkpoint import (
    CKPT_FORMAT,
    model_from_checkpoint,
    read_checkpoint,
    write_checkpoint,
)
from xirvio_ros.model.config import preset
from xirvio_ros.model.xirvio import Xirvio


CFG = preset('tiny')


def _ckpt(model: Xirvio) -> dict:
    return {'format': CKPT_FORMAT, 'package_version': 'test', 'config': CFG.to_dict(),
            'train': {}, 'model': model.state_dict(), 'state': {'step': 0}}  # fmt: skip


@pytest.fixture
def tiny() -> Xirvio:
    torch.manual_seed(0)
    return Xirvio(CFG)


def test_round_trip_with_weights_only(tiny, tmp_path):
    write_checkpoint(_ckpt(tiny), tmp_path / 'ckpt.pt')
    assert torch.load(tmp_path / 'ckpt.pt', weights_only=True)['format'] == CKPT_FORMAT
    model, ckpt = model_from_checkpoint(tmp_path / 'ckpt.pt')
    assert ckpt['state'] == {'step': 0} and not model.training
    for name, value in tiny.state_dict().items():
        assert torch.equal(model.state_dict()[name], value), name
    assert [p.name for p in tmp_path.iterdir()] == ['ckpt.pt']  # no .ckpt.pt.tmp


def test_missing_part_is_refused(tiny, tmp_path):
    ckpt = _ckpt(tiny)
    del ckpt['state']
    torch.save(ckpt, tmp_path / 'ckpt.pt')
    with pytest.raises(XirvioError, match="corrupt checkpoint: 'state' is missing"):
        read_checkpoint(tmp_path / 'ckpt.pt')


def test_weights_of_another_model_are_named(tiny, tmp_path):
    ckpt = _ckpt(tiny)
    ckpt['model'] = {k: v for k, v in ckpt['model'].items() if 'critic' not in k}
    torch.save(ckpt, tmp_path / 'ckpt.pt')
    with pytest.raises(XirvioError, match=r'do not fit this version .* missing \(e\.g\. critic'):
        model_from_checkpoint(tmp_path / 'ckpt.pt')


def test_truncated_file_is_not_readable(tiny, tmp_path):
    write_checkpoint(_ckpt(tiny), tmp_path / 'ckpt.pt')
    data = (tmp_path / 'ckpt.pt').read_bytes()
    (tmp_path / 'ckpt.pt').write_bytes(data[: len(data) // 2])
    with pytest.raises(XirvioError, match='not a readable checkpoint'):
        read_checkpoint(tmp_path / 'ckpt.pt')


def test_exported_model_is_not_a_checkpoint(tiny, tmp_path):
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), str(tmp_path / 'm.ts'))
    with pytest.raises(XirvioError, match='an exported TorchScript model, not a training'):
        read_checkpoint(tmp_path / 'm.ts')
