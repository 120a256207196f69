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

"""The native iterations: the kernel against G_T's own, the engine's path, the fallbacks."""

import os
from pathlib import Path
import shutil

import numpy as np
import pytest
import torch
from xirvio_ros.core.options import Adaptive
from xirvio_ros.learning.export import export_model
from xirvio_ros.model.config import preset
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.native import load_kernel, NativeRefiner
from xirvio_ros.runtime.engine import Engine


needs_cc = pytest.mark.skipif(
    shutil.which(os.environ.get('CC') or 'cc') is None, reason='no C compiler (cc) on PATH'
)


def _model(variant: str) -> Xirvio:
    """Return a network with random weights, FiLM and head too (zero at initialisation)."""
    torch.manual_seed(0)
    model = Xirvio(preset(variant)).eval()
    with torch.no_grad():
        for name, value in model.named_parameters():
            if 'film' in name or 'head' in name:
                value.normal_(0.0, 0.05)
    return model


@pytest.fixture(scope='module')
def kernel(tmp_path_factory):
    lib, reason = load_kernel(tmp_path_factory.mktemp('kernel'))
    if lib is None:
        pytest.skip(f'the native kernel does not build here: {reason}')
    return lib


@needs_cc
@pytest.mark.parametrize(('variant', 'rows'), [('tiny', 1), ('tiny', 3), ('s', 1)])
def test_kernel_iterations_equal_the_transformers(kernel, variant, rows):
    model = _model(variant)
    g, cfg = model.transformer, preset(variant)
    gen = torch.Generator().manual_seed(1)
    steps, width = model.steps, model.feature_width
    features = torch.randn(rows, steps, 3 * width, generator=gen)
    cond = torch.randn(rows, steps, 2 * width, generator=gen)
    z = torch.randn(rows, steps, model.noise_width, generator=gen)
    start = 0.1 * torch.randn(rows, steps, 6, generator=gen)
    with torch.no_grad():
        want = g(features, cond, z, 16, start)  # [R, I, S, 6], the plain loop
        scripted = torch.jit.script(g)(features, cond, z, 16, start)
        scale = g.scale()
        flat = [t.contiguous() for c in g.context(features, cond) for t in c]
        gains = torch.stack(g.step_gains(scale, 16))
    refiner = NativeRefiner(kernel, model.state_dict(), cfg.heads)
    got = refiner.run(start, z, scale, gains, flat)
    assert got.shape == want.shape == (rows, 16, steps, 6)
    assert float(want[:, -1].abs().max()) > 0.1  # the iterations moved the poses
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(got, scripted, rtol=1e-5, atol=1e-5)
    # A part of the iterations from where the last part stopped continues them exactly.
    first = refiner.run(start, z, scale, gains[:5], flat)
    rest = refiner.run(first[:, -1], z, scale, gains[5:], flat)
    torch.testing.assert_close(torch.cat([first, rest], dim=1), got, rtol=0, atol=0)


@pytest.fixture(scope='module')
def random_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('native') / 'tiny.ts'
    export_model(_model('tiny'), preset('tiny'), {}, path, raft_weights=None)
    return path


@pytest.fixture(scope='module')
def engines(random_file) -> tuple[Engine, Engine]:
    native = Engine(random_file, 'cpu', warmup=False)
    return native, Engine(random_file, 'cpu', warmup=False, native=False)


@needs_cc
@pytest.mark.parametrize(
    ('adaptive', 'samples'),
    [(None, 1), (None, 3), (Adaptive(), 1), (Adaptive(1e9, 2), 3)],
    ids=['fixed-1', 'fixed-3', 'adaptive-1', 'stopping-3'],
)
def test_the_engine_gives_the_files_outputs_with_native_iterations(engines, adaptive, samples):
    native, plain = engines
    assert native.iterations_backend == 'native' and native.native_reason == ''
    assert plain.iterations_backend == 'torchscript' and 'native_iterations' in plain.native_reason
    gen = torch.Generator().manual_seed(2)
    vis = torch.randn(native.steps, native.width, generator=gen)
    imu = torch.randn(native.steps, native.k, 6, generator=gen).numpy()
    torch.manual_seed(5)
    got = native.infer(vis, imu, 12, samples, adaptive)
    torch.manual_seed(5)
    want = plain.infer(vis, imu, 12, samples, adaptive)
    assert got.iterations == want.iterations  # the same stop of adaptive iterations
    if adaptive is not None and adaptive.threshold > 1e6:
        assert want.iterations == 3  # no rise beats 1e9: the first score and its patience
    np.testing.assert_allclose(got.poses, want.poses, atol=1e-5)
    np.testing.assert_allclose(got.scores, want.scores, atol=1e-5)
    np.testing.assert_allclose(got.weights, want.weights, atol=1e-6)
    np.testing.assert_array_equal(got.selected, want.selected)


@pytest.mark.parametrize(
    ('cc', 'words'),
    [('/nonexistent/cc', 'no C compiler'), ('false', 'failed on iterate.c')],
)
def test_without_a_working_compiler_the_files_iterations_run_and_say_why(
    random_file, tmp_path, monkeypatch, cc, words
):
    monkeypatch.setenv('CC', cc)
    monkeypatch.setenv('XIRVIO_CACHE', str(tmp_path / 'cache'))
    engine = Engine(random_file, 'cpu', warmup=False)
    assert engine.iterations_backend == 'torchscript' and words in engine.native_reason
    assert not list((tmp_path / 'cache').glob('**/*.so'))  # nothing half-written is left
    vis = torch.zeros(engine.steps, engine.width)
    assert engine.infer(vis, np.zeros((engine.steps, engine.k, 6)), 4, 1).iterations == 4


@needs_cc
def test_the_kernel_is_compiled_once_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv('XIRVIO_CACHE', str(tmp_path))
    lib, reason = load_kernel()
    assert lib is not None and reason == ''
    built = list(tmp_path.iterdir())
    assert len(built) == 1 and built[0].suffix == '.so'
    stamp = built[0].stat().st_mtime_ns
    assert load_kernel()[0] is not None
    assert list(tmp_path.iterdir()) == built and built[0].stat().st_mtime_ns == stamp


@needs_cc
def test_an_empty_cached_kernel_is_built_again(tmp_path):
    # An empty .so in the cache was never rebuilt: every later run fell back to TorchScript.
    first, second = tmp_path / 'a', tmp_path / 'b'
    load_kernel(first)  # to learn the cache's name of this build
    name = next(first.glob('*.so')).name
    second.mkdir()
    (second / name).write_bytes(b'')  # (never truncate a loaded library: that crashes)
    lib, reason = load_kernel(second)
    assert lib is not None and reason == '' and (second / name).stat().st_size > 0


@needs_cc
def test_the_load_check_catches_a_kernel_that_disagrees(random_file):
    engine = Engine(random_file, 'cpu', warmup=False)  # its own: the test spoils its kernel
    assert engine.check_native() == ''
    weights = engine.native.refiner.weights  # the tensors the kernel reads (its own copies)
    with torch.no_grad():
        weights[6].add_(0.5)  # G_T's head bias: every iteration's step changes
    reason = engine.check_native()
    assert 'differ from the file' in reason or 'select other iterations' in reason


def test_an_unwritable_cache_falls_back_and_names_the_variable(random_file, tmp_path, monkeypatch):
    blocker = tmp_path / 'a file'
    blocker.write_text('not a folder')
    monkeypatch.setenv('XIRVIO_CACHE', str(blocker / 'cache'))
    engine = Engine(random_file, 'cpu', warmup=False)
    if shutil.which(os.environ.get('CC') or 'cc') is not None:
        assert 'cannot compile' in engine.native_reason and 'XIRVIO_CACHE' in engine.native_reason
    assert engine.iterations_backend == 'torchscript'


@needs_cc
def test_a_compiler_command_with_arguments_builds_the_kernel(tmp_path, monkeypatch):
    monkeypatch.setenv('XIRVIO_CACHE', str(tmp_path))
    monkeypatch.setenv('CC', f'{os.environ.get("CC") or "cc"} -DXIRVIO_TEST=1')
    lib, reason = load_kernel()
    assert lib is not None, reason


@needs_cc
def test_the_refiner_refuses_inputs_of_other_shapes(kernel):
    model = _model('tiny')
    g = model.transformer
    refiner = NativeRefiner(kernel, model.state_dict(), preset('tiny').heads)
    features, cond = torch.zeros(1, 3, 3 * 32), torch.zeros(1, 3, 2 * 32)
    with torch.no_grad():
        flat = [t.contiguous() for c in g.context(features, cond) for t in c]
        scale = g.scale()
        gains = torch.stack(g.step_gains(scale, 2))
    start, z = torch.zeros(1, 3, 6), torch.zeros(1, 3, model.noise_width)
    assert refiner.run(start, z, scale, gains, flat).shape == (1, 2, 3, 6)
    with pytest.raises(RuntimeError, match='z is'):
        refiner.run(start, torch.zeros(2, 3, model.noise_width), scale, gains, flat)
    with pytest.raises(RuntimeError, match='context tensors'):
        refiner.run(start, z, scale, gains, flat[:-1])
