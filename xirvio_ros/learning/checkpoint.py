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
Training checkpoints (``RUN_DIR/ckpt.pt``): data, never code.

A checkpoint is a dict of tensors and plain types (str, int, float, bool, None, list, tuple,
dict) written with ``torch.save``. It is read with ``torch.load(weights_only=True)``, whose
unpickler builds nothing else, so a file crafted to run code when it is unpickled is refused
before any of it runs. Train (``--resume``), export and eval read checkpoints only through
:func:`read_checkpoint`.

A fine-tune (``xirvio train --init``) starts from a checkpoint or from an exported model file
(:func:`init_checkpoint`): the file is loaded through the model file's checks (its operators,
its metadata contract, a smoke test), and its networks and model configuration become a
checkpoint's. Optimiser state and the training options are not in a model file and start
afresh.
"""

from __future__ import annotations

import io
from pathlib import Path
import pickle
from typing import Any
import warnings

import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.atomic import write_bytes_atomic
from xirvio_ros.model.config import XirvioConfig
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.load import is_torchscript, load_exported


CKPT_FORMAT = 1
#: Keys every checkpoint holds, with the type of each value.
REQUIRED: dict[str, type] = {
    'format': int,
    'config': dict,
    'train': dict,
    'model': dict,
    'state': dict,
}


def write_checkpoint(ckpt: dict[str, Any], path: str | Path) -> None:
    """
    Write ``ckpt`` to ``path`` atomically: a hidden temporary file renamed over it.

    On any failure, a full disk, Ctrl-C and SIGTERM included, the temporary file is removed and
    ``path`` keeps its previous content.
    """
    buffer = io.BytesIO()
    torch.save(ckpt, buffer)  # in memory: torch's file writer aborts the process on a full disk
    write_bytes_atomic(final=Path(path), data=buffer.getbuffer())


def _non_finite(state: dict[str, Any]) -> str | None:
    for name, value in state.items():
        if isinstance(value, torch.Tensor) and value.is_floating_point():
            if not bool(torch.isfinite(value).all()):
                return str(name)
    return None


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """
    Load a checkpoint written by ``xirvio train``, refusing anything else.

    Raises
    ------
    XirvioError
        On a missing file, a file that is not a checkpoint, one that holds code or objects
        other than tensors and plain types, one that lacks a part, or weights that are NaN or
        infinite.

    """
    p = Path(path)
    if p.is_dir():
        found = [q for q in (p / 'ckpt.pt', *sorted(p.glob('*.ts'))) if q.is_file()]
        hint = f' (e.g. {found[0]})' if found else ''
        raise XirvioError(
            f'{p}: a folder, not a checkpoint file; pass the ckpt.pt of a training run or an '
            f'exported NAME.ts model{hint}'
        )
    if not p.is_file():
        raise XirvioError(f'{p}: checkpoint not found')
    if is_torchscript(p):
        raise XirvioError(f'{p}: an exported TorchScript model, not a training checkpoint')
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')  # torch's notes on pickle protocols
            ckpt = torch.load(p, map_location='cpu', weights_only=True)
    except pickle.UnpicklingError as exc:
        if 'weights only' not in str(exc).lower():
            raise XirvioError(f'{p}: not a readable checkpoint (damaged: {exc})') from exc
        raise XirvioError(
            f'{p}: refused: it holds objects other than tensors and plain types (code could '
            'run when it is loaded); a checkpoint written by xirvio train holds none'
        ) from exc
    except Exception as exc:  # torch raises many types for a damaged file
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
        raise XirvioError(
            f'{p}: not a readable checkpoint ({type(exc).__name__}: {first})'
        ) from exc
    if not isinstance(ckpt, dict) or ckpt.get('format') != CKPT_FORMAT:
        raise XirvioError(f'{p}: not an xirvio checkpoint (format {CKPT_FORMAT})')
    for key, kind in REQUIRED.items():
        if not isinstance(ckpt.get(key), kind):
            raise XirvioError(
                f'{p}: corrupt checkpoint: {key!r} is missing or not a {kind.__name__}'
            )
    bad = _non_finite(ckpt['model'])
    if bad is not None:
        raise XirvioError(
            f'{p}: corrupt checkpoint: weight {bad} holds NaN or infinite values; use an '
            'earlier checkpoint or train again'
        )
    return ckpt


def checkpoint_config(ckpt: dict[str, Any], path: str | Path) -> XirvioConfig:
    """Return the model configuration stored in ``ckpt`` (read from ``path``)."""
    try:
        return XirvioConfig.from_dict(ckpt['config'])
    except (TypeError, ValueError) as exc:
        raise XirvioError(f'{path}: corrupt checkpoint: bad model config ({exc})') from exc


def model_from_checkpoint(path: str | Path) -> tuple[Xirvio, dict[str, Any]]:
    """Return the trained model (eval mode) and its checkpoint dict."""
    ckpt = read_checkpoint(path)
    model = Xirvio(checkpoint_config(ckpt, path))
    load_weights(model, ckpt, path)
    return model.eval(), ckpt


def load_weights(model: torch.nn.Module, ckpt: dict[str, Any], path: str | Path) -> None:
    """
    Load ``ckpt['model']`` into ``model``, naming what does not fit.

    Raises
    ------
    XirvioError
        When weights are missing, unexpected or of another shape (a checkpoint of another
        version of the model, or a damaged one).

    """
    version = ckpt.get('package_version', 'unknown')
    try:
        result = model.load_state_dict(ckpt['model'], strict=False)
    except RuntimeError as exc:  # a weight of another shape
        lines = [ln.strip() for ln in str(exc).splitlines() if 'size mismatch' in ln]
        detail = lines[0] if lines else str(exc).strip().splitlines()[-1]
        raise XirvioError(
            f'{path}: the weights do not fit the model ({detail}); written by xirvio {version}'
        ) from exc
    missing, unexpected = result.missing_keys, result.unexpected_keys
    if missing or unexpected:
        parts = [f'{len(missing)} missing (e.g. {missing[0]})'] if missing else []
        parts += [f'{len(unexpected)} unexpected (e.g. {unexpected[0]})'] if unexpected else []
        raise XirvioError(
            f'{path}: the weights do not fit this version of the model: {", ".join(parts)}; '
            f'written by xirvio {version}, so train again or use that version'
        )


def init_checkpoint(path: str | Path) -> dict[str, Any]:
    """
    Return the checkpoint a fine-tune starts from: ``path``'s, or an exported model file's.

    Raises
    ------
    XirvioError
        For a file that is neither, fails the model file's checks, or whose networks do not
        fit this version of the model.

    """
    p = Path(path)
    if not p.is_file() or not is_torchscript(p):
        return read_checkpoint(p)
    module, meta = load_exported(p)  # the checks of every model file: it is untrusted input
    cfg = checkpoint_config({'config': meta['config']}, p)
    own = Xirvio(cfg).state_dict()
    state = {k.removeprefix('model.'): v.detach().clone() for k, v in module.state_dict().items()}
    ckpt = {
        'format': CKPT_FORMAT,
        'config': cfg.to_dict(),
        'train': {'dis_preset': meta['flow_backend'].get('preset')},
        'model': {k: state[k] for k in own if k in state},
        'state': {'step': int(meta.get('training', {}).get('steps', 0))},
        'frame_interval_s': float(meta['frame_interval_s']),
        'package_version': meta.get('package_version', 'unknown'),
    }
    missing = sorted(set(own) - set(ckpt['model']))
    if missing:
        raise XirvioError(
            f'{p}: the model file lacks {len(missing)} weight(s) of this version of the model '
            f'(e.g. {missing[0]}); fine-tune from its training checkpoint, or train anew'
        )
    bad = _non_finite(ckpt['model'])
    if bad is not None:
        raise XirvioError(f'{p}: weight {bad} holds NaN or infinite values')
    return ckpt
