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
refuses a corrupt file (:func:`smoke_test`). :mod:`xirvio_ros.learning.export` writes such files;
the keys are listed in its :func:`~xirvio_ros.learning.export.metadata`. Only format
:data:`FORMAT_VERSION` is read. Running a loaded model is :mod:`xirvio_ros.modelfile.infer`'s.
"""

import io
import json
import math
from pathlib import Path
from typing import Any
import warnings
import zipfile

import torch
from xirvio_ros.core.camera import Intrinsics
from xirvio_ros.core.dis_flow import PRESETS
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.options import ITERATIONS
from xirvio_ros.core.uncertainty import Calibration
from xirvio_ros.modelfile.operators import (
    check_archive,
    check_operators,
    checked_before,
    remember_checked,
)


# torch 2.14 marks TorchScript deprecated; it is the export contract here (DESIGN.md), so its
# notices would only be noise on every load.
warnings.filterwarnings(
    'ignore', message=r'`torch\.jit\.\w+` is deprecated', category=FutureWarning
)

#: The only format this runtime reads (2 added ``frame_interval_s`` and ``imu_convention``; a
#: version 1 file is refused: export it again from its checkpoint).
FORMAT_VERSION = 2
#: The frame interval :mod:`~xirvio_ros.learning.export` writes when a checkpoint does not say
#: (KITTI 10 Hz).
DEFAULT_FRAME_INTERVAL_S = 0.1
#: The axes the model's IMU samples are in (training data: KITTI OXTS, the vehicle frame).
IMU_CONVENTION = 'x forward, y left, z up (KITTI OXTS)'
METADATA_NAME = 'xirvio.json'
#: The longest frame interval a model may say it was trained at [s] (0.1 Hz).
MAX_FRAME_INTERVAL_S = 10.0
#: The shortest [s] (1 kHz): below it no camera delivers frames and the runtime's gap checks
#: would mark every step degraded.
MIN_FRAME_INTERVAL_S = 0.001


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


def _check_backend_module(module: Any, meta: dict[str, Any], path: str | Path) -> None:
    """Refuse a file whose submodules contradict its metadata's flow backend."""
    children = dict(module.named_children())
    if 'model' not in children:
        raise XirvioError(
            f'{path}: corrupt model: no network (submodule model) inside; export it again'
        )
    raft = children.get('raft')
    stand_in = raft is None or getattr(raft, 'original_name', '') == '_NoFlowBackend'
    name = (meta.get('flow_backend') or {}).get('name')
    if (name == 'raft_small') == stand_in:
        holds = 'no RAFT network' if stand_in else 'a RAFT network'
        raise XirvioError(
            f'{path}: {METADATA_NAME} says flow backend {name!r}, but the file holds {holds}; '
            'export the model again from its checkpoint'
        )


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
    _check_backend_module(module, meta, path)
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
    if p.is_dir():
        found = sorted(p.glob('*.ts'))
        hint = f'e.g. {found[0]}' if found else 'export one with xirvio export CKPT -o NAME.ts'
        raise XirvioError(f'{p}: a folder, not a model file; pass an exported NAME.ts ({hint})')
    if p.exists() and not p.is_file():
        raise XirvioError(
            f'{p}: not a regular file (a pipe, device or socket); pass an exported NAME.ts'
        )
    if not p.is_file():
        raise XirvioError(f'{p}: model file not found (export one with xirvio export)')
    if not zipfile.is_zipfile(p):
        raise XirvioError(
            f'{p}: not a TorchScript model (not a zip archive); export one with xirvio export'
        )
    try:  # the bytes checked are the bytes loaded (Python's open takes any file name)
        data = p.read_bytes()
    except OSError as exc:
        raise XirvioError(f'{p}: cannot be read ({exc.strerror or exc})') from exc
    check_archive(p, data)  # nothing of the file runs at load
    extra = {METADATA_NAME: ''}
    try:
        buffer = io.BytesIO(data)
        buffer.name = str(p)  # type: ignore[attr-defined]  # (what a file object would say)
        module = torch.jit.load(buffer, map_location='cpu', _extra_files=extra)
    except Exception as exc:  # torch raises RuntimeError, ValueError, zipfile errors...
        if _is_checkpoint(p):
            raise XirvioError(
                f'{p}: a training checkpoint, not an exported model; export it first with '
                f'xirvio export {p} -o NAME.ts'
            ) from exc
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
        raise XirvioError(f'{p}: not a TorchScript model ({type(exc).__name__}: {first})') from exc
    if not checked_before(data):  # before any of its methods runs
        check_operators(module, p)
        remember_checked(data)
    if not extra[METADATA_NAME]:
        raise XirvioError(f'{p}: no {METADATA_NAME} inside; export it with xirvio export')
    try:
        meta = json.loads(extra[METADATA_NAME])
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, a 5000-digit int, [[[[...
        raise XirvioError(
            f'{p}: {METADATA_NAME} is not JSON metadata ({_json_error(exc)}); export the model '
            'again from its checkpoint (xirvio export CKPT -o NAME.ts)'
        ) from exc
    return module, meta


def _json_error(exc: Exception) -> str:
    """Return why ``json.loads`` refused a text, in a few words."""
    if isinstance(exc, RecursionError):
        return 'its values are nested too deeply'
    if isinstance(exc, json.JSONDecodeError):
        return str(exc)
    return str(exc).split(';')[0].split(':')[0]  # e.g. 'Exceeds the limit (4300 digits) ...'


def _shown(value: Any) -> str:
    """Return ``value`` as JSON text (a string quoted as Python does), at most 60 characters."""
    try:
        text = repr(value) if isinstance(value, str) else json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


def _whole(value: Any, lo: int, hi: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi


def _real(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _size(value: Any, lo: int, hi: int) -> bool:
    return isinstance(value, list) and len(value) == 2 and all(_whole(v, lo, hi) for v in value)


def _reals(value: Any, count: int, positive: bool = False) -> bool:
    ok = isinstance(value, list) and len(value) == count and all(_real(v) for v in value)
    return ok and (not positive or all(v > 0 for v in value))


#: Each contract key (``a.b``: key ``b`` of the object ``a``) and what its value must be, as a
#: test and in words. Ranges are what export and training can write.
_CONTRACT: tuple[tuple[str, Any, str], ...] = (
    ('variant', lambda v: isinstance(v, str) and bool(v), 'the variant name (e.g. "tiny")'),
    ('image_size', lambda v: _size(v, 16, 4096), '[height, width], whole numbers 16..4096'),
    ('feature_width', lambda v: _whole(v, 1, 65536), 'a whole number 1..65536'),
    ('flow_backend.preset', lambda v: v in PRESETS, f'one of {", ".join(PRESETS)}'),
    ('flow_backend.flow_size', lambda v: _size(v, 1, 4096), '[height, width], 1..4096 each'),
    ('flow_backend.raft_updates', lambda v: _whole(v, 1, 100), 'a whole number 1..100'),
    (
        'iterations_trained',
        lambda v: _whole(v, int(ITERATIONS.lo), int(ITERATIONS.hi)),
        f'a whole number {int(ITERATIONS.lo)}..{int(ITERATIONS.hi)} (the training iterations)',
    ),
    (
        'frame_interval_s',
        lambda v: _real(v) and MIN_FRAME_INTERVAL_S <= v <= MAX_FRAME_INTERVAL_S,
        f'seconds between frames, >= {MIN_FRAME_INTERVAL_S:g} and <= {MAX_FRAME_INTERVAL_S:g}',
    ),
    ('imu_normalisation', lambda v: isinstance(v, dict), 'an object with mean and std'),
    ('imu_normalisation.mean', lambda v: _reals(v, 6), 'six finite numbers'),
    ('imu_normalisation.std', lambda v: _reals(v, 6, True), 'six finite numbers > 0'),
    ('training', lambda v: isinstance(v, dict), 'an object with data, steps and windows'),
    ('training.data', lambda v: isinstance(v, list), 'a list of the training sequences'),
    ('training.steps', lambda v: _whole(v, 0, 2**62), 'a whole number >= 0'),
    ('training.windows', lambda v: _whole(v, 0, 2**62), 'a whole number >= 0'),
    ('package_version', lambda v: isinstance(v, str), 'the version of xirvio that wrote it'),
    ('config', lambda v: isinstance(v, dict), 'an object: the model configuration'),
)
#: Keys of ``config`` and the top-level values they must equal (one model, told twice).
_CONFIG_SAME = {
    'variant': 'variant',
    'feature_width': 'feature_width',
    'iterations': 'iterations_trained',
    'window_frames': 'window_frames',
    'imu_samples': 'imu_samples_per_step',
    'image_hw': 'image_size',
    'flow_input_hw': 'flow_backend.flow_size',
    'flow_backend': 'flow_backend.name',
    'raft_updates': 'flow_backend.raft_updates',
    'imu_mean': 'imu_normalisation.mean',
    'imu_std': 'imu_normalisation.std',
    'modalities': 'modalities',
}
_MISSING = object()


def _get(meta: dict[str, Any], key: str) -> Any:
    """Return ``meta[a][b]`` for ``a.b`` (:data:`_MISSING` where a part is absent)."""
    value: Any = meta
    for part in key.split('.'):
        if not isinstance(value, dict) or part not in value:
            return _MISSING
        value = value[part]
    return value


def _contract_error(path: str | Path, key: str, value: Any, expected: str) -> XirvioError:
    found = 'missing' if value is _MISSING else f'{_shown(value)}'
    return XirvioError(
        f'{path}: {METADATA_NAME} key {key} is {found}, expected {expected}; the file was not '
        'written by xirvio export or was changed since: export the model again from its '
        'checkpoint (xirvio export CKPT -o NAME.ts)'
    )


_ARCHITECTURE_KEYS = (
    'feature_width', 'encoder_layers', 'transformer_layers', 'critic_layers', 'hidden_width',
    'heads',
)  # fmt: skip
#: Each variant's architecture, as :mod:`xirvio_ros.model.config`'s presets build it (training
#: always starts from the preset): the config keys and their values (a test keeps the two equal).
VARIANT_ARCHITECTURES: dict[str, dict[str, int]] = {
    'tiny': dict(zip(_ARCHITECTURE_KEYS, (32, 2, 1, 1, 64, 4), strict=True)),
    's': dict(zip(_ARCHITECTURE_KEYS, (256, 4, 4, 4, 512, 8), strict=True)),
    'm': dict(zip(_ARCHITECTURE_KEYS, (384, 6, 4, 4, 768, 8), strict=True)),
    'l': dict(zip(_ARCHITECTURE_KEYS, (512, 8, 4, 4, 1024, 8), strict=True)),
}


def _layers(names: list[str], prefix: str) -> int:
    """Return how many numbered submodules ``PREFIX.N.`` the parameter ``names`` hold."""
    found = {n[len(prefix) :].split('.')[0] for n in names if n.startswith(prefix)}  # noqa: E203
    return len([f for f in found if f.isdigit()])


def _network_shapes(module: Any) -> dict[str, Any]:
    """Return what the network inside a file says of itself: widths, layers, sizes."""
    shapes = {n: tuple(p.shape) for n, p in module.named_parameters()}
    names = list(shapes)
    flow = getattr(getattr(module, 'model', None), 'flow_encoder', None)
    head = shapes.get('model.flow_encoder.head.weight', (0,))
    ffn = shapes.get('model.transformer.layers.0.ffn.0.weight', (0,))
    queries = shapes.get('model.transformer.query_pos', (0, 0))
    return {
        'config.feature_width': head[0],
        'config.encoder_layers': _layers(names, 'model.flow_encoder.blocks.'),
        'config.transformer_layers': _layers(names, 'model.transformer.layers.'),
        'config.critic_layers': _layers(names, 'model.critic.encoder.layers.'),
        'config.hidden_width': ffn[0],
        'window_frames': queries[1] + 1 if len(queries) > 1 else 0,
        'image_size': [getattr(flow, 'image_h', 0), getattr(flow, 'image_w', 0)],
        'flow_backend.flow_size': [getattr(flow, 'input_h', 0), getattr(flow, 'input_w', 0)],
    }


def check_network(module: Any, meta: dict[str, Any], path: str | Path) -> None:
    """
    Refuse metadata whose variant or image size is not the network's inside the file.

    The variant names its architecture (:data:`VARIANT_ARCHITECTURES`), which the config must
    have, and the weights' shapes must be that architecture (feature width, layers, hidden
    width, window); the image and flow sizes the flow encoder was built for must be the
    metadata's. Metadata changed consistently (``variant`` and ``config.variant``, or
    ``image_size`` and ``config.image_hw`` together) would otherwise load and give other
    estimates.

    Raises
    ------
    XirvioError
        ``PATH: ...`` naming the key, what it says and what the network has.

    """
    variant = meta['variant']
    if variant not in VARIANT_ARCHITECTURES:
        raise _contract_error(
            path, 'variant', variant, f'one of {", ".join(VARIANT_ARCHITECTURES)}'
        )
    for key, want in VARIANT_ARCHITECTURES[variant].items():
        if _get(meta['config'], key) != want:
            raise _contract_error(
                path, f'config.{key}', _get(meta['config'], key), f'{want} (variant {variant!r})'
            )
    if 'model' not in dict(module.named_children()):
        return  # no network at all: the smoke test says so
    for key, found in _network_shapes(module).items():
        said = _get(meta, key)
        if said != found:
            raise XirvioError(
                f'{path}: {METADATA_NAME} says {key} {_shown(said)} (variant {variant!r}), but '
                f'the network inside has {_shown(found)}; the metadata is not that of these '
                'weights: export the model again from its checkpoint (xirvio export CKPT -o '
                'NAME.ts)'
            )


def check_metadata(
    meta: Any,
    path: str | Path,
    backends: tuple[str, ...] = ('dis', 'raft_small'),
    required: dict[str, Any] | None = None,
    module: Any = None,
) -> None:
    """
    Refuse metadata that the runtime cannot use, naming the first bad key and what it needs.

    Every key :func:`xirvio_ros.learning.export.metadata` writes is checked for its type and range
    (a list for the whole, NaN, a zero or negative interval or size, a missing key), and the
    model ``config`` against the keys that repeat it. With the loaded ``module``, the variant
    and the image size are checked against its weights too (:func:`check_network`).

    Raises
    ------
    XirvioError
        ``PATH: ...`` naming the key.

    """
    if not isinstance(meta, dict):
        raise XirvioError(
            f'{path}: {METADATA_NAME} holds a JSON {type(meta).__name__}, expected an object '
            'of the export keys; export the model again from its checkpoint (xirvio export '
            'CKPT -o NAME.ts)'
        )
    version = meta.get('format_version')
    if version != FORMAT_VERSION or type(version) is not int:
        raise XirvioError(
            f'{path}: metadata format_version {_shown(version)}, this runtime '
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
            f'{path}: model IMU convention {_shown(convention)}, the runtime rotates IMU samples '
            f'into {IMU_CONVENTION!r} only'
        )
    for key, want in {**REQUIRED, **(required or {})}.items():
        value = meta.get(key)
        if value != want or isinstance(value, bool) or type(value) is not type(want):
            raise XirvioError(
                f'{path}: model has {key} = {_shown(value)}, the runtime needs {want!r}'
            )
    modalities = meta.get('modalities')
    if modalities != ['flow', 'imu_rotation', 'imu_translation']:
        raise XirvioError(
            f'{path}: model modalities {_shown(modalities)}, the runtime needs '
            "['flow', 'imu_rotation', 'imu_translation']"
        )
    backend = meta.get('flow_backend')
    if not isinstance(backend, dict):
        raise _contract_error(path, 'flow_backend', _get(meta, 'flow_backend'), 'an object')
    name = backend.get('name')
    if name not in backends:
        raise XirvioError(
            f'{path}: flow backend {_shown(name)}, the runtime here supports {", ".join(backends)}'
        )
    for key, ok, expected in _CONTRACT:
        value = _get(meta, key)
        if value is _MISSING or not ok(value):
            raise _contract_error(path, key, value, expected)
    for key, top in _CONFIG_SAME.items():
        value, want = _get(meta['config'], key), _get(meta, top)
        if value != want:
            raise _contract_error(path, f'config.{key}', value, f'{_shown(want)} (as {top})')
    if 'uncertainty' in meta:  # optional: older files publish the Monte-Carlo spread
        if not isinstance(meta['uncertainty'], dict):
            raise _contract_error(path, 'uncertainty', meta['uncertainty'], 'an object')
        Calibration.from_meta(meta['uncertainty'], f'{path}: uncertainty')
    model_view(meta, path)
    if module is not None:
        check_network(module, meta, path)


def model_view(meta: dict[str, Any], path: str | Path) -> Intrinsics | None:
    """
    Return the canonical camera a model's flow sees, at the size it sees it (None: none).

    Metadata ``camera`` (optional: a model from before the canonical camera takes images as
    they come): ``k`` ``[fx, fy, cx, cy]`` at ``size`` (the model's ``image_size``: its field
    of view) and ``view_size``, the size the images are warped to for the flow.

    Raises
    ------
    XirvioError
        ``PATH: ...`` naming the bad key.

    """
    if 'camera' not in meta:
        return None
    cam = meta['camera']
    if not isinstance(cam, dict):
        raise _contract_error(path, 'camera', cam, 'an object with k, size and view_size')
    model = Intrinsics.from_describe(cam, f'{path}: {METADATA_NAME} key camera')
    if [model.height, model.width] != meta.get('image_size'):
        raise _contract_error(path, 'camera.size', cam.get('size'), 'the image_size')
    view = cam.get('view_size', _MISSING)
    if not _size(view, 16, 4096):
        raise _contract_error(path, 'camera.view_size', view, '[height, width], 16..4096 each')
    told = _get(meta['config'], 'view_hw')
    if not isinstance(told, list) or told != view:
        raise _contract_error(path, 'config.view_hw', told, f'{view} (as camera.view_size)')
    return model.resized(int(view[0]), int(view[1]))


def load_exported(
    path: str | Path,
    backends: tuple[str, ...] = ('dis', 'raft_small'),
    required: dict[str, Any] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Return the scripted model and its checked metadata; refuse a corrupt model."""
    module, meta = read_metadata(path)
    check_metadata(meta, path, backends, required, module)
    smoke_test(module, meta, path)
    return module, meta
