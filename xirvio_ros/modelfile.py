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
The model file: a TorchScript ``.ts`` with its ``xirvio.json`` metadata contract.

This is the runtime's only view of a model. It loads a file with ``torch.jit.load`` (no eager
model code), checks the metadata against what the caller needs (:func:`check_metadata`), and
refuses a corrupt file (:func:`smoke_test`). :mod:`xirvio_ros.export` writes such files; the
keys are listed in its :func:`~xirvio_ros.export.metadata`. Only format :data:`FORMAT_VERSION`
is read. Running a loaded model is :mod:`xirvio_ros.inference`'s.
"""

import json
from pathlib import Path
from typing import Any
import warnings
import zipfile

import torch
from xirvio_ros.errors import XirvioError
from xirvio_ros.uncertainty import Calibration


# torch 2.14 marks TorchScript deprecated; it is the export contract here (DESIGN.md), so its
# notices would only be noise on every load.
warnings.filterwarnings(
    'ignore', message=r'`torch\.jit\.\w+` is deprecated', category=FutureWarning
)

#: The only format this runtime reads (2 added ``frame_interval_s`` and ``imu_convention``; a
#: version 1 file is refused: export it again from its checkpoint).
FORMAT_VERSION = 2
#: The frame interval :mod:`~xirvio_ros.export` writes when a checkpoint does not say (KITTI
#: 10 Hz).
DEFAULT_FRAME_INTERVAL_S = 0.1
#: The axes the model's IMU samples are in (training data: KITTI OXTS, the vehicle frame).
IMU_CONVENTION = 'x forward, y left, z up (KITTI OXTS)'
METADATA_NAME = 'xirvio.json'


def _archive_names(path: Path) -> list[str]:
    """Return the names inside the zip archive ``path`` (empty when it is none)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return archive.namelist()
    except (zipfile.BadZipFile, OSError):
        return []


def _scripted(names: list[str]) -> bool:
    return any(n.endswith('/constants.pkl') for n in names)


def is_torchscript(path: Path) -> bool:
    """Return whether ``path`` is a TorchScript archive (a saved checkpoint is not)."""
    return _scripted(_archive_names(path))


def earlier_model(path: Path) -> str | None:
    """Return why ``path`` is not a model that ``--overwrite`` may replace (None: it is one)."""
    return None if is_torchscript(path) else 'not an exported TorchScript model'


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
#: Keys of format 2 that the runtime reads without a default.
FORMAT_KEYS = ('frame_interval_s', 'imu_convention')


def _is_checkpoint(path: Path) -> bool:
    names = _archive_names(path)
    return any(n.endswith('/data.pkl') for n in names) and not _scripted(names)


def read_metadata(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """Load the scripted module and its metadata; a clear error for a bad or missing file."""
    p = Path(path)
    if not p.is_file():
        raise XirvioError(f'{p}: model file not found (export one with xirvio export)')
    if not zipfile.is_zipfile(p):
        raise XirvioError(
            f'{p}: not a TorchScript model (not a zip archive); export one with xirvio export'
        )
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
    if meta.get('format_version') != FORMAT_VERSION:
        raise XirvioError(
            f'{path}: metadata format_version {meta.get("format_version")!r}, this runtime '
            f'reads {FORMAT_VERSION} only; export the model again from its checkpoint with '
            'this version (xirvio export CKPT -o NAME.ts)'
        )
    for key in FORMAT_KEYS:
        if key not in meta:
            raise XirvioError(
                f'{path}: metadata has no {key}; export the model again from its checkpoint'
            )
    convention = meta['imu_convention']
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
    if 'uncertainty' in meta:  # optional: older files publish the Monte-Carlo spread
        Calibration.from_meta(meta['uncertainty'], f'{path}: uncertainty')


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
