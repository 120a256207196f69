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


"""A model file is code: one that could act on the world is refused before any of it runs."""

import json

import pytest
import torch
from torch import nn
from xirvio_ros.app.cli import main
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.learning.export import export_model
from xirvio_ros.model.config import preset
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.load import load_exported, METADATA_NAME
from xirvio_ros.modelfile.operators import ALLOWED_OPERATORS, graph_operators


def _fresh(tmp_path, variant='tiny', **changes):
    torch.manual_seed(0)
    cfg = preset(variant).with_(**changes) if changes else preset(variant)
    path = tmp_path / f'{variant}_{len(changes)}.ts'
    export_model(Xirvio(cfg).eval(), cfg, {}, path, raft_weights=None)
    return path


def _used(path):
    module = torch.jit.load(str(path))
    return set().union(*graph_operators(module).values())


def test_a_fresh_export_uses_exactly_the_allowed_operators(tmp_path):
    dis = _used(_fresh(tmp_path))
    raft = _used(_fresh(tmp_path, flow_backend='raft_small', image_hw=(128, 256)))
    assert dis <= ALLOWED_OPERATORS and raft <= ALLOWED_OPERATORS
    assert dis | raft == ALLOWED_OPERATORS, 'ALLOWED_OPERATORS lists operators no export uses'
    load_exported(tmp_path / 'tiny_0.ts')  # and it loads


class _Writes(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x

    @torch.jit.export
    def encode_flow(self, flow: torch.Tensor) -> torch.Tensor:
        mapped = torch.from_file('/tmp/xirvio_probe_from_file', shared=True, size=16)
        return flow.mean() + mapped.sum()


class _Saves(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x

    @torch.jit.export
    def infer(self, x: torch.Tensor) -> torch.Tensor:
        if bool(x.sum() > 0):  # inside a branch
            torch.ops.aten.save(x, '/tmp/xirvio_probe_save')
        return x


class _Prints(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for _ in range(2):  # inside a loop
            print('a side effect')
        return x


class _Inner(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.ops.xirvio_probe.touch(x)


class _Custom(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.inner = _Inner()  # a submodule's method, inlined

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.inner(x)


class _LoadHook(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.state = 0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x

    @torch.jit.export
    def __getstate__(self) -> tuple[int, bool]:
        return (self.state, self.training)

    @torch.jit.export
    def __setstate__(self, state: tuple[int, bool]) -> None:
        torch.ops.aten.save(torch.zeros(1), '/tmp/xirvio_probe_setstate')
        self.state = state[0]
        self.training = state[1]


@pytest.fixture(scope='module')
def custom_op():
    lib = torch.library.Library('xirvio_probe', 'DEF')
    lib.define('touch(Tensor x) -> Tensor')
    lib.impl('touch', lambda x: x + 1, 'CompositeExplicitAutograd')
    yield
    lib._destroy()  # noqa: SLF001 (torch's own way to drop a test library)


def _crafted(tmp_path, module, name):
    path = tmp_path / f'{name}.ts'
    meta = {'format': 2, 'variant': 'tiny'}
    torch.jit.save(
        torch.jit.script(module), str(path), _extra_files={METADATA_NAME: json.dumps(meta)}
    )
    return path


@pytest.mark.parametrize(
    ('module', 'found'),
    [
        (_Writes, 'encode_flow uses aten::from_file'),
        (_Saves, 'infer uses aten::save'),
        (_Prints, 'forward uses prim::Print'),
        (_Custom, 'forward uses xirvio_probe::touch'),
    ],
)
def test_a_file_with_side_effects_is_refused_before_it_runs(module, found, tmp_path, custom_op):
    path = _crafted(tmp_path, module(), module.__name__)
    with pytest.raises(XirvioError, match=f'refused: {found}') as info:
        load_exported(path)
    assert '\n' not in str(info.value)


def test_code_that_runs_at_load_is_refused_before_the_load(tmp_path):
    path = _crafted(tmp_path, _LoadHook(), 'hook')
    probe = torch.jit.load(str(path))  # loading it would run __setstate__ ...
    assert probe.state == 0
    written = __import__('pathlib').Path('/tmp/xirvio_probe_setstate')
    assert written.exists()
    written.unlink()
    with pytest.raises(XirvioError, match='defines __setstate__, code that would run'):
        load_exported(path)  # ... which the check does not
    assert not written.exists()


def test_the_cli_says_so_in_one_line(tmp_path, capsys):
    path = _crafted(tmp_path, _Writes(), 'writes')
    assert main(['export', str(path), '-o', str(tmp_path / 'again.ts')]) == 1
    err = capsys.readouterr().err.strip()
    assert 'refused: encode_flow uses aten::from_file' in err and len(err.splitlines()) == 1


def test_a_checked_file_is_remembered_by_its_bytes_and_only_a_mark_of_ours_counts(
    tmp_path, monkeypatch
):
    from xirvio_ros.modelfile.operators import checked_before

    monkeypatch.setenv('XIRVIO_CACHE', str(tmp_path / 'cache'))
    path = _fresh(tmp_path)
    data = path.read_bytes()
    assert not checked_before(data)
    load_exported(path)
    assert checked_before(data)
    assert not checked_before(data + b'\0')  # other bytes: checked again
    (mark,) = (tmp_path / 'cache' / 'checked').iterdir()
    mark.chmod(0o666)  # a mark others could have written is not believed
    assert not checked_before(data)
