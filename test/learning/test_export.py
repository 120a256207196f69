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

"""TorchScript export: fresh-process loading, eager/scripted agreement, metadata checks."""

import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
import torch
from xirvio_ros.app.cli import main
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.names import EXPORTED_METHODS
from xirvio_ros.learning.export import export_model, ExportedXirvio, metadata
from xirvio_ros.model.config import preset
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.load import (
    check_metadata,
    FORMAT_VERSION,
    IMU_CONVENTION,
    load_exported,
    METADATA_NAME,
)


FRESH = """
import json, sys, torch
extra = {'xirvio.json': ''}
m = torch.jit.load(sys.argv[1], _extra_files=extra)
meta = json.loads(extra['xirvio.json'])
torch.manual_seed(0)
n = meta['feature_width']
flow = torch.full((1, 2, 64, 128), 3.0)
vis = m.encode_flow(flow).unsqueeze(1).repeat(1, 3, 1)
pose, cov, w, scores, sel = m.infer(vis, torch.zeros(1, 3, 11, 6), 5, 3)
assert not [k for k in sys.modules if k.startswith('xirvio')]
print(json.dumps({'pose': list(pose.shape), 'scores': list(scores.shape), 'n': n}))
"""


def _export(variant, tmp_path, **changes):
    torch.manual_seed(0)
    cfg = preset(variant).with_(**changes) if changes else preset(variant)
    model = Xirvio(cfg).eval()
    path = tmp_path / f'{variant}.ts'
    export_model(model, cfg, {'state': {'step': 3}, 'data': ['x/00']}, path)
    return model, cfg, path


def test_loads_in_a_process_that_imports_only_torch(tmp_path):
    _, cfg, path = _export('tiny', tmp_path)
    env = {'PATH': os.environ.get('PATH', '/usr/bin'), 'HOME': str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, '-I', '-W', 'ignore', '-c', FRESH, str(path)],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out == {'pose': [1, 3, 6], 'scores': [1, 5], 'n': cfg.feature_width}


def test_the_file_has_exactly_the_exported_methods(tmp_path):
    _, _, path = _export('tiny', tmp_path)
    loaded, _ = load_exported(path)
    assert [m for m in EXPORTED_METHODS if not hasattr(loaded, m)] == []
    defined = {n for n, v in vars(ExportedXirvio).items() if callable(v) and not n.startswith('_')}
    assert defined - {'forward'} == set(EXPORTED_METHODS)


@pytest.mark.parametrize('variant', ['tiny', 's'])
def test_saved_file_agrees_with_eager(variant, tmp_path):
    model, cfg, path = _export(variant, tmp_path)
    loaded, meta = load_exported(path)
    assert meta['variant'] == variant and meta['feature_width'] == cfg.feature_width
    flow = torch.randn(2, 2, 64, 128) * 4
    torch.testing.assert_close(
        loaded.encode_flow(flow), model.encode_flow(flow), atol=1e-5, rtol=0
    )
    vis, imu = torch.randn(2, 3, cfg.feature_width), torch.randn(2, 3, 11, 6)
    for iterations in (1, 3, 16):
        torch.manual_seed(5)
        a = model.infer(vis, imu, iterations, 2)
        torch.manual_seed(5)
        b = loaded.infer(vis, imu, iterations, 2)
        for x, y in zip(a, b, strict=True):
            torch.testing.assert_close(y, x, atol=1e-5, rtol=0)


def test_metadata_has_the_contract_keys():
    cfg = preset('tiny')
    meta = metadata(cfg, {'state': {'step': 7}, 'data': ['a/00'], 'train': {'dis_preset': 'fast'}})
    for key in ('format_version', 'variant', 'window_frames', 'imu_samples_per_step', 'image_size',
                'feature_width', 'modalities', 'flow_backend', 'iterations_trained',
                'imu_normalisation', 'training', 'package_version'):  # fmt: skip
        assert key in meta
    assert meta['window_frames'] == 4 and meta['imu_samples_per_step'] == 11
    assert meta['image_size'] == [256, 512] and meta['flow_backend']['preset'] == 'fast'
    assert meta['training']['steps'] == 7


def test_metadata_records_the_frame_interval_and_the_imu_convention():
    meta = metadata(preset('tiny'), {'frame_interval_s': 0.05})
    assert meta['format_version'] == FORMAT_VERSION == 2
    assert meta['frame_interval_s'] == 0.05
    assert meta['imu_convention'] == IMU_CONVENTION == 'x forward, y left, z up (KITTI OXTS)'
    assert metadata(preset('tiny'), {})['frame_interval_s'] == 0.1  # an older checkpoint


def test_version_1_file_is_refused_with_how_to_fix_it(tmp_path):
    from xirvio_ros.runtime.engine import Engine

    _, _, path = _export('tiny', tmp_path)
    extra = {METADATA_NAME: ''}
    module = torch.jit.load(str(path), _extra_files=extra)
    meta = json.loads(extra[METADATA_NAME])
    old = {k: v for k, v in meta.items() if k not in ('frame_interval_s', 'imu_convention')}
    old['format_version'] = 1
    v1 = tmp_path / 'v1.ts'
    torch.jit.save(module, str(v1), _extra_files={METADATA_NAME: json.dumps(old)})
    with pytest.raises(XirvioError, match='format_version 1, this runtime reads 2 only; export'):
        Engine(v1, 'cpu', warmup=False)


def test_shipped_model_is_the_current_format():
    _, meta = load_exported(Path(__file__).resolve().parents[2] / 'models' / 'xirvio_synth.ts')
    assert meta['format_version'] == FORMAT_VERSION
    assert meta['frame_interval_s'] == pytest.approx(0.1)


@pytest.mark.parametrize(
    ('change', 'match'),
    [
        ({'window_frames': 5}, 'window_frames = 5'),
        ({'imu_samples_per_step': 10}, 'imu_samples_per_step = 10'),
        ({'modalities': ['flow']}, 'modalities'),
        ({'flow_backend': {'name': 'pwc'}}, "flow backend 'pwc'"),
        ({'format_version': 99}, 'format_version 99'),
        ({'imu_convention': 'x up, y right, z forward'}, 'IMU convention'),
        ({'frame_interval_s': None}, 'no frame_interval_s'),
        ({'imu_convention': None}, 'no imu_convention'),
    ],
)
def test_mismatched_metadata_is_refused(change, match):
    meta = {**metadata(preset('tiny'), {}), **change}
    meta = {k: v for k, v in meta.items() if v is not None}
    with pytest.raises(XirvioError, match=match):
        check_metadata(meta, 'm.ts')


def test_backend_the_runtime_lacks_is_refused(tmp_path):
    _, _, path = _export('tiny', tmp_path)
    with pytest.raises(XirvioError, match="flow backend 'dis'"):
        load_exported(path, backends=('raft_small',))


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(XirvioError, match='model file not found'):
        load_exported(tmp_path / 'none.ts')
    bad = tmp_path / 'bad.ts'
    bad.write_bytes(b'not a zip file at all')
    with pytest.raises(XirvioError, match='not a TorchScript model'):
        load_exported(bad)
    _, _, good = _export('tiny', tmp_path)
    cut = tmp_path / 'cut.ts'
    cut.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(XirvioError, match='not a TorchScript model'):
        load_exported(cut)


def test_raft_model_exports_encode_pair(tmp_path):
    torch.manual_seed(0)
    cfg = preset('tiny').with_(flow_backend='raft_small', image_hw=(128, 256))
    model = Xirvio(cfg).eval()
    path = tmp_path / 'raft.ts'
    export_model(model, cfg, {}, path, raft_weights=None)
    loaded, meta = load_exported(path)
    img = torch.randint(0, 255, (1, 3, 128, 256), dtype=torch.uint8)
    flow, enc = loaded.encode_pair(img, img)
    assert flow.shape == (1, 2, 128, 256) and enc.shape == (1, cfg.feature_width)
    assert meta['flow_backend']['name'] == 'raft_small'


def test_dis_model_refuses_encode_pair(tmp_path):
    _, _, path = _export('tiny', tmp_path)
    loaded, _ = load_exported(path)
    img = torch.zeros(1, 3, 64, 128, dtype=torch.uint8)
    with pytest.raises(Exception, match='dis flow backend'):
        loaded.encode_pair(img, img)


def test_export_cli(synth_odometry, tmp_path, capsys):
    from xirvio_ros.learning.train.config import TrainConfig
    from xirvio_ros.learning.train.loop import train

    run = tmp_path / 'run'
    cfg = TrainConfig(data=[synth_odometry], out=run, batch=4, iterations=3, max_steps=1,
                      progress=False, cache_dir=tmp_path / 'c')  # fmt: skip
    train(cfg)
    out = tmp_path / 'models' / 'tiny.ts'
    assert main(['export', str(run / 'ckpt.pt'), '-o', str(out)]) == 0
    assert 'XIRVIO-tiny (dis flow), trained 1 steps with I = 3' in capsys.readouterr().out
    _, meta = load_exported(out)
    assert meta['iterations_trained'] == 3 and meta['training']['data'] == ['odo/00']
    assert meta['frame_interval_s'] == pytest.approx(0.1)  # the fixture's 10 Hz, as trained
    assert main(['export', str(tmp_path / 'none.pt'), '-o', str(tmp_path / 'other.ts')]) == 1
    assert 'checkpoint not found' in capsys.readouterr().err
    assert main(['export', str(run / 'ckpt.pt'), '-o', str(out)]) == 1
    assert 'pass --overwrite' in capsys.readouterr().err
    assert main(['export', str(run / 'ckpt.pt'), '-o', str(out), '--overwrite']) == 0


def test_calibrated_file_keeps_the_network_and_carries_the_calibration(
    tiny_model, calibrated_model, tmp_path
):
    import torch
    from xirvio_ros.core.errors import XirvioError
    from xirvio_ros.core.uncertainty import Calibration
    from xirvio_ros.learning.export import calibrate_model_file
    from xirvio_ros.modelfile.load import read_metadata
    from xirvio_ros.runtime.engine import Engine

    _, meta = read_metadata(calibrated_model)
    cal = Calibration.from_meta(meta['uncertainty'])
    assert cal.steps >= 20 and cal.pieces == 1 and cal.scale_std >= 0
    assert 'uncertainty' not in read_metadata(tiny_model)[1]
    plain, calibrated = torch.jit.load(str(tiny_model)), torch.jit.load(str(calibrated_model))
    for a, b in zip(plain.state_dict().values(), calibrated.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert Engine(calibrated_model, warmup=False).calibration == cal
    assert Engine(tiny_model, warmup=False).calibration is None
    with pytest.raises(XirvioError, match='exists'):
        calibrate_model_file(tiny_model, cal.to_meta(), calibrated_model)
    with pytest.raises(XirvioError):
        calibrate_model_file(tiny_model, cal.to_meta(), tiny_model, overwrite=True)  # its input
    bad = {**cal.to_meta(), 'scale_std': -1.0}
    with pytest.raises(XirvioError, match='bad.ts: uncertainty: standard deviations'):
        calibrate_model_file(tiny_model, bad, tmp_path / 'bad.ts')
    assert list(tmp_path.iterdir()) == []  # nothing written


class _BeforeAdaptive(torch.nn.Module):
    """What xirvio export wrote before adaptive iterations: the same network, ``infer`` only."""

    def __init__(self, model):
        super().__init__()
        from xirvio_ros.learning.export import NoFlowBackend

        self.model = model
        self.raft = NoFlowBackend()

    @torch.jit.export
    def encode_flow(self, flow: torch.Tensor) -> torch.Tensor:
        return self.model.encode_flow(flow)

    @torch.jit.export
    def encode_pair(
        self, img0: torch.Tensor, img1: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        flow = self.raft(img0, img1)
        return flow, self.model.encode_flow(flow)

    @torch.jit.export
    def infer(
        self, visual: torch.Tensor, imu: torch.Tensor, iterations: int, samples: int
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.model.infer(visual, imu, iterations, samples)

    def forward(
        self, visual: torch.Tensor, imu: torch.Tensor, iterations: int, samples: int
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.infer(visual, imu, iterations, samples)


def _window(cfg):
    gen = torch.Generator().manual_seed(2)
    imu = torch.randn(3, 11, 6, generator=gen) * 0.1
    imu[..., 2] += 9.81
    return torch.randn(3, cfg.feature_width, generator=gen), imu


def test_exported_file_has_adaptive_iterations(tmp_path):
    from xirvio_ros.core.options import Adaptive
    from xirvio_ros.runtime.engine import Engine

    model, cfg, path = _export('tiny', tmp_path)
    engine = Engine(path, 'cpu')  # frozen, as the runtime runs it
    assert engine.adaptive_available
    vis, imu = _window(cfg)
    with torch.no_grad():
        torch.manual_seed(3)
        want = model.infer_adaptive(vis[None], imu[None], 16, 1, 1e9, 2)
    torch.manual_seed(3)
    draws = engine.infer(vis, imu.numpy(), 16, 1, Adaptive(1e9, 2))
    assert draws.iterations == want[3].shape[1] == 3  # no rise beats 1e9: 1 + patience
    np.testing.assert_allclose(draws.scores[0], want[3].numpy(), atol=1e-6)
    np.testing.assert_allclose(draws.mean[0], want[0][0].numpy(), atol=1e-6)
    assert engine.infer(vis, imu.numpy(), 16, 1).iterations == 16  # fixed without settings


def test_a_file_from_before_adaptive_iterations_runs_fixed_and_exports_again(tmp_path, capsys):
    from xirvio_ros.core.options import Adaptive
    from xirvio_ros.runtime.engine import Engine
    from xirvio_ros.runtime.estimator import Estimator

    torch.manual_seed(0)
    cfg = preset('tiny')
    model = Xirvio(cfg).eval()
    old = tmp_path / 'before.ts'
    meta = metadata(cfg, {'state': {'step': 3}})
    torch.jit.save(
        torch.jit.script(_BeforeAdaptive(model).eval()), str(old),
        _extra_files={METADATA_NAME: json.dumps(meta)},
    )  # fmt: skip
    engine = Engine(old, 'cpu')  # loads and runs as before
    assert not engine.adaptive_available
    vis, imu = _window(cfg)
    assert engine.infer(vis, imu.numpy(), 5, 1).iterations == 5
    with pytest.raises(XirvioError, match='exported before adaptive iterations.*xirvio export'):
        engine.infer(vis, imu.numpy(), 5, 1, Adaptive())
    estimator = Estimator(engine, iterations=5, adaptive=Adaptive())
    assert any('adaptive iterations are unavailable' in w and 'runs 5 iterations' in w
               for w in estimator.warnings)  # fmt: skip
    assert not Estimator(engine, iterations=5).warnings
    # Exported again: the same network and metadata, now with adaptive iterations.
    new = tmp_path / 'again.ts'
    assert main(['export', str(old), '-o', str(new)]) == 0
    assert 'XIRVIO-tiny (dis flow), trained 3 steps' in capsys.readouterr().out
    again, new_meta = load_exported(new)
    assert hasattr(again, 'infer_adaptive') and new_meta == meta
    before, _ = load_exported(old)
    for a, b in zip(before.state_dict().values(), again.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    with torch.no_grad():
        torch.manual_seed(4)
        want = before.infer(vis[None], imu[None], 6, 2)
        torch.manual_seed(4)
        got = again.infer(vis[None], imu[None], 6, 2)
    for a, b in zip(got, want, strict=True):
        torch.testing.assert_close(a, b, atol=1e-6, rtol=0)
