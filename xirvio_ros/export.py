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
TorchScript export: one ``.ts`` file the node loads with ``torch.jit.load`` and nothing else.

The file holds the scripted network and an extra file ``xirvio.json`` (the metadata contract of
DESIGN.md). Exported methods:

- ``encode_flow(flow [B, 2, H, W]) -> [B, N_C]``: visual encoding of a flow field (pixels at
  ``image_size``); the ``dis`` backend computes the flow outside the model.
- ``encode_pair(img0, img1) -> (flow [B, 2, H, W], encoding [B, N_C])``: uint8 RGB
  ``[B, 3, H, W]`` in, RAFT-S inside (``raft_small`` models only; ``dis`` models raise).
- ``infer(visual [B, S, N_C], imu [B, S, K, 6], iterations, samples)`` -> pose ``[B, S, 6]``,
  covariance ``[B, S, 6, 6]``, weights ``[B, C, S]``, critic scores ``[B, I]``, selected ``[B]``.

:func:`load_exported` checks the metadata against what the caller needs and refuses a mismatch
with a message that names it.
"""

import io
import json
from pathlib import Path
from typing import Any
import warnings
import zipfile

import torch
from torch import nn, Tensor
from xirvio_ros import __version__
from xirvio_ros.errors import XirvioError
from xirvio_ros.fsutil import check_not_input, check_output, write_bytes_atomic
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.encoders import RaftBackend
from xirvio_ros.model.xirvio import Xirvio


# torch 2.14 marks TorchScript deprecated; it is the export contract here (DESIGN.md), so its
# notices would only be noise on every load.
warnings.filterwarnings(
    'ignore', message=r'`torch\.jit\.\w+` is deprecated', category=FutureWarning
)

#: 2 added ``frame_interval_s`` and ``imu_convention``; version 1 files still load, and the
#: runtime assumes KITTI's 0.1 s and the OXTS convention for them (and says so).
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
#: The frame interval assumed when a checkpoint or a version 1 file does not say (KITTI 10 Hz).
DEFAULT_FRAME_INTERVAL_S = 0.1
#: The axes the model's IMU samples are in (training data: KITTI OXTS, the vehicle frame).
IMU_CONVENTION = 'x forward, y left, z up (KITTI OXTS)'
METADATA_NAME = 'xirvio.json'


class _NoFlowBackend(nn.Module):
    """Stands in for RAFT in ``dis`` models, whose flow is computed outside the network."""

    def forward(self, img0: Tensor, img1: Tensor) -> Tensor:
        """Refuse: a ``dis`` model has no image-to-flow path."""
        raise RuntimeError('this model uses the dis flow backend: compute flow outside')


class ExportedXirvio(nn.Module):
    """The network with the flow backend it needs, as one scriptable module."""

    def __init__(self, model: Xirvio, raft: RaftBackend | None) -> None:
        """Wrap ``model``; ``raft`` for ``raft_small`` models, None for ``dis``."""
        super().__init__()
        self.model = model
        self.raft = raft if raft is not None else _NoFlowBackend()

    @torch.jit.export
    def encode_flow(self, flow: Tensor) -> Tensor:
        """``[B, 2, H, W]`` -> ``[B, N_C]``."""
        return self.model.encode_flow(flow)

    @torch.jit.export
    def encode_pair(self, img0: Tensor, img1: Tensor) -> tuple[Tensor, Tensor]:
        """RAFT-S flow and its encoding of two uint8 RGB batches ``[B, 3, H, W]``."""
        flow = self.raft(img0, img1)
        return flow, self.model.encode_flow(flow)

    @torch.jit.export
    def infer(
        self, visual: Tensor, imu: Tensor, iterations: int, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Critic-selected pose, covariance, weights, scores and selected iteration."""
        return self.model.infer(visual, imu, iterations, samples)

    def forward(
        self, visual: Tensor, imu: Tensor, iterations: int, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Return the same as :meth:`infer`."""
        return self.infer(visual, imu, iterations, samples)


def metadata(cfg: XirvioConfig, ckpt: dict[str, Any]) -> dict[str, Any]:
    """Return the ``xirvio.json`` contract of a model trained as ``ckpt`` describes."""
    train = ckpt.get('train', {})
    return {
        'format_version': FORMAT_VERSION,
        'variant': cfg.variant,
        'window_frames': cfg.window_frames,
        'imu_samples_per_step': cfg.imu_samples,
        'image_size': list(cfg.image_hw),
        'feature_width': cfg.feature_width,
        'modalities': list(cfg.modalities),
        'flow_backend': {
            'name': cfg.flow_backend,
            'preset': train.get('dis_preset', 'medium'),
            'flow_size': list(cfg.flow_input_hw),
            'raft_updates': cfg.raft_updates,
        },
        'iterations_trained': cfg.iterations,
        'frame_interval_s': float(ckpt.get('frame_interval_s') or DEFAULT_FRAME_INTERVAL_S),
        'imu_convention': IMU_CONVENTION,
        'imu_normalisation': {'mean': list(cfg.imu_mean), 'std': list(cfg.imu_std)},
        'training': {
            'data': ckpt.get('data', []),
            'steps': ckpt.get('state', {}).get('step', 0),
            'windows': ckpt.get('windows', 0),
        },
        'package_version': __version__,
        'config': cfg.to_dict(),
    }


def earlier_model(path: Path) -> str | None:
    """Return why ``path`` is not a model that ``--overwrite`` may replace (None: it is one)."""
    try:
        with zipfile.ZipFile(path) as archive:
            if any(n.endswith('/constants.pkl') for n in archive.namelist()):
                return None
    except (zipfile.BadZipFile, OSError):
        pass
    return 'not an exported TorchScript model'


def check_model_output(
    out: str | Path, overwrite: bool = False, inputs: tuple[str | Path, ...] = ()
) -> None:
    """
    Check the output of an export before any work (see :func:`xirvio_ros.fsutil.check_output`).

    Raises
    ------
    XirvioError
        Also when ``out`` does not end in ``.ts``: eval and the node tell models by it.

    """
    check_not_input(out, inputs)
    if Path(out).suffix != '.ts':
        raise XirvioError(f'{out}: name the exported model NAME.ts (eval and the node expect it)')
    check_output(out, overwrite, inputs, folder=False, replaceable=earlier_model)


def export_model(
    model: Xirvio,
    cfg: XirvioConfig,
    ckpt: dict[str, Any],
    out: str | Path,
    raft_weights: str | Path | None = 'default',
    overwrite: bool = False,
    inputs: tuple[str | Path, ...] = (),
) -> dict[str, Any]:
    """
    Script ``model`` and save it with its metadata to ``out`` (written atomically).

    ``out`` must not exist unless ``overwrite``, and may not be one of ``inputs``. The scripted
    model must give finite outputs on zeros (:func:`smoke_test`), or nothing is written.
    """
    path = Path(out)
    check_model_output(path, overwrite, inputs)
    raft = RaftBackend(cfg, raft_weights) if cfg.flow_backend == 'raft_small' else None
    wrapper = ExportedXirvio(model.eval(), raft).eval()
    scripted = torch.jit.script(wrapper)
    meta = metadata(cfg, ckpt)
    smoke_test(scripted, meta, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()  # in memory: torch's file writer aborts the process on a full disk
    torch.jit.save(scripted, buffer, _extra_files={METADATA_NAME: json.dumps(meta, indent=1)})
    write_bytes_atomic(path, buffer.getbuffer())  # no .NAME.tmp is left on any failure
    return meta


def export_checkpoint(
    ckpt_path: str | Path,
    out: str | Path,
    raft_weights: str | Path | None = 'default',
    overwrite: bool = False,
) -> dict[str, Any]:
    """Export a training checkpoint to a TorchScript file (``xirvio export``; see export_model)."""
    from xirvio_ros.checkpoint import checkpoint_config, model_from_checkpoint

    check_model_output(out, overwrite, (ckpt_path,))  # before the checkpoint is read
    model, ckpt = model_from_checkpoint(ckpt_path)
    cfg = checkpoint_config(ckpt, ckpt_path)
    return export_model(model, cfg, ckpt, out, raft_weights, overwrite, (ckpt_path,))


def _non_finite_tensor(module: Any) -> str | None:
    for name, tensor in [*module.named_parameters(), *module.named_buffers()]:
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            return str(name)
    return None


def smoke_test(module: Any, meta: dict[str, Any], path: str | Path) -> None:
    """
    Refuse a model whose weights are not finite, or whose inference on zeros is not.

    A damaged ``.ts`` file (bytes overwritten on disk) still loads; its outputs are NaN. This
    check runs ``encode_flow`` and ``infer`` on zeros at the sizes of ``meta``.

    Raises
    ------
    XirvioError
        ``PATH: corrupt model: ...`` naming the first bad weight or output.

    """
    bad = _non_finite_tensor(module)
    if bad is not None:
        raise XirvioError(
            f'{path}: corrupt model: weight {bad} holds NaN or infinite values; export it again'
        )
    try:
        steps = int(meta['window_frames']) - 1
        height, width = (int(v) for v in meta['image_size'])
        with torch.no_grad():
            encoding = module.encode_flow(torch.zeros(1, 2, height, width))
            visual = torch.zeros(1, steps, int(meta['feature_width']))
            imu = torch.zeros(1, steps, int(meta['imu_samples_per_step']), 6)
            outputs = (encoding, *module.infer(visual, imu, int(meta['iterations_trained']), 1))
    except Exception as exc:  # TorchScript raises RuntimeError; bad metadata KeyError/ValueError
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise XirvioError(f'{path}: corrupt model: inference on zeros fails ({first})') from exc
    names = ('encoding', 'pose', 'covariance', 'weights', 'scores', 'selected')
    for name, value in zip(names, outputs, strict=False):
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise XirvioError(
                f'{path}: corrupt model: inference on zeros gives a non-finite {name}; export '
                'it again from its checkpoint'
            )


REQUIRED = {'window_frames': 4, 'imu_samples_per_step': 11}


def _is_checkpoint(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
    except (zipfile.BadZipFile, OSError):
        return False
    return any(n.endswith('/data.pkl') for n in names) and not any(
        n.endswith('/constants.pkl') for n in names
    )


def read_metadata(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """Load the scripted module and its metadata; a clear error for a bad or missing file."""
    p = Path(path)
    if not p.is_file():
        raise XirvioError(f'{p}: model file not found (export one with xirvio export)')
    extra = {METADATA_NAME: ''}
    try:
        module = torch.jit.load(str(p), map_location='cpu', _extra_files=extra)
    except Exception as exc:  # torch raises RuntimeError, ValueError, zipfile errors...
        if _is_checkpoint(p):
            raise XirvioError(
                f'{p}: a training checkpoint, not an exported model; export it first with '
                f'xirvio export {p} -o NAME.ts'
            ) from exc
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
        raise XirvioError(f'{p}: not a TorchScript model ({type(exc).__name__}: {first})') from exc
    if not extra[METADATA_NAME]:
        raise XirvioError(f'{p}: no {METADATA_NAME} inside; export it with xirvio export')
    try:
        meta = json.loads(extra[METADATA_NAME])
    except json.JSONDecodeError as exc:
        raise XirvioError(f'{p}: {METADATA_NAME} is not JSON ({exc})') from exc
    return module, meta


def check_metadata(
    meta: dict[str, Any],
    path: str | Path,
    backends: tuple[str, ...] = ('dis', 'raft_small'),
    required: dict[str, Any] | None = None,
) -> None:
    """Refuse metadata that the runtime cannot use, naming the first mismatch."""
    if meta.get('format_version') not in READABLE_VERSIONS:
        raise XirvioError(
            f'{path}: metadata format_version {meta.get("format_version")!r}, this runtime '
            f'reads {", ".join(map(str, READABLE_VERSIONS))}; export the model again with '
            'this version'
        )
    convention = meta.get('imu_convention', IMU_CONVENTION)
    if convention != IMU_CONVENTION:
        raise XirvioError(
            f'{path}: model IMU convention {convention!r}, the runtime rotates IMU samples into '
            f'{IMU_CONVENTION!r} only'
        )
    for key, want in {**REQUIRED, **(required or {})}.items():
        if meta.get(key) != want:
            raise XirvioError(
                f'{path}: model has {key} = {meta.get(key)!r}, the runtime needs {want!r}'
            )
    modalities = meta.get('modalities')
    if modalities != ['flow', 'imu_rotation', 'imu_translation']:
        raise XirvioError(
            f'{path}: model modalities {modalities!r}, the runtime needs '
            "['flow', 'imu_rotation', 'imu_translation']"
        )
    name = (meta.get('flow_backend') or {}).get('name')
    if name not in backends:
        raise XirvioError(
            f'{path}: flow backend {name!r}, the runtime here supports {", ".join(backends)}'
        )


def load_exported(
    path: str | Path,
    backends: tuple[str, ...] = ('dis', 'raft_small'),
    required: dict[str, Any] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Return the scripted model and its checked metadata; refuse a corrupt model."""
    module, meta = read_metadata(path)
    check_metadata(meta, path, backends, required)
    smoke_test(module, meta, path)
    return module, meta
