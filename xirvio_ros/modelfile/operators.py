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
A model file that can only compute: what a ``.ts`` may run, checked before any of it runs.

A TorchScript file is code. Its methods can call any TorchScript operator, and some act on the
world: ``aten::from_file(..., shared=True)`` maps and writes a file, ``aten::save`` writes one,
``prim::Print`` prints, a custom operator runs whatever was registered under its name. And a
``__setstate__`` in the file runs while ``torch.jit.load`` reads it. So a file is read in two
checks (:func:`xirvio_ros.modelfile.load.read_metadata`):

1. Before it is loaded, :func:`check_archive` refuses a file whose code defines
   ``__setstate__`` (an exported XIRVIO has none), so nothing of the file runs at load.
2. Once loaded, before any method runs, :func:`check_operators` walks the graph of every method
   the package calls (:data:`~xirvio_ros.core.names.EXPORTED_METHODS` and ``forward``), with
   every function and submodule method it calls inlined, through every branch and loop, and
   refuses an operator outside :data:`ALLOWED_OPERATORS`: the operators that ``xirvio export``
   writes for every variant and flow backend (``test/modelfile/test_operators.py`` checks that
   a fresh export needs exactly these). None of them reads or writes a file, prints, or reaches
   the network.

A file that passed is remembered by the SHA-256 of its bytes in the user's cache (a load of the
same bytes skips the graph walk, about 0.5 s); the bytes checked are the bytes loaded.

A user may trust a model file that passes these checks as far as this: it computes tensors from
the inputs the runtime gives it and its own weights; how good those are is the model's metadata
and its evaluation, not this check. Checkpoints (``.pt``) are read with
``torch.load(weights_only=True)`` (:mod:`xirvio_ros.learning.checkpoint`), RAFT weights likewise.
"""

from __future__ import annotations

from collections.abc import Iterator
import hashlib
import io
import os
from pathlib import Path
import re
from typing import Any
import zipfile

import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.names import EXPORTED_METHODS
from xirvio_ros.modelfile.native import cache_dir


#: Every operator an exported XIRVIO uses (tiny, S, M, L; dis and raft_small; fixed and adaptive).
ALLOWED_OPERATORS = frozenset({
    'aten::Bool',
    'aten::Float',
    'aten::__and__',
    'aten::__contains__',
    'aten::__derive_index',
    'aten::__getitem__',
    'aten::__is__',
    'aten::__isnot__',
    'aten::__not__',
    'aten::__range_length',
    'aten::_native_multi_head_attention',
    'aten::adaptive_avg_pool1d',
    'aten::adaptive_avg_pool2d',
    'aten::adaptive_avg_pool3d',
    'aten::add',
    'aten::add_',
    'aten::all',
    'aten::amax',
    'aten::any',
    'aten::append',
    'aten::arange',
    'aten::argmax',
    'aten::avg_pool2d',
    'aten::baddbmm',
    'aten::batch_norm',
    'aten::cat',
    'aten::chunk',
    'aten::contiguous',
    'aten::conv1d',
    'aten::conv2d',
    'aten::detach',
    'aten::dim',
    'aten::div',
    'aten::dropout',
    'aten::einsum',
    'aten::eq',
    'aten::expand',
    'aten::expm1',
    'aten::flatten',
    'aten::floordiv',
    'aten::format',
    'aten::ge',
    'aten::gelu',
    'aten::grid_sampler',
    'aten::gt',
    'aten::index',
    'aten::instance_norm',
    'aten::is_autocast_enabled',
    'aten::is_grad_enabled',
    'aten::layer_norm',
    'aten::le',
    'aten::len',
    'aten::linear',
    'aten::linspace',
    'aten::list',
    'aten::log',
    'aten::lt',
    'aten::matmul',
    'aten::mean',
    'aten::meshgrid',
    'aten::mul',
    'aten::ne',
    'aten::neg',
    'aten::permute',
    'aten::pow',
    'aten::randn',
    'aten::reciprocal',
    'aten::relu',
    'aten::relu_',
    'aten::remainder',
    'aten::repeat',
    'aten::reshape',
    'aten::scaled_dot_product_attention',
    'aten::select',
    'aten::sigmoid',
    'aten::size',
    'aten::slice',
    'aten::softmax',
    'aten::softplus',
    'aten::split',
    'aten::sqrt',
    'aten::squeeze',
    'aten::stack',
    'aten::sub',
    'aten::sum',
    'aten::t',
    'aten::tanh',
    'aten::tensor',
    'aten::to',
    'aten::transpose',
    'aten::unflatten',
    'aten::unsqueeze',
    'aten::upsample_bilinear2d',
    'aten::view',
    'aten::warn',
    'aten::where',
    'aten::zeros',
    'aten::zeros_like',
    'prim::Constant',
    'prim::GetAttr',
    'prim::If',
    'prim::ListConstruct',
    'prim::ListUnpack',
    'prim::Loop',
    'prim::RaiseException',
    'prim::SetAttr',
    'prim::TupleConstruct',
    'prim::TupleIndex',
    'prim::TupleUnpack',
    'prim::Uninitialized',
    'prim::device',
    'prim::dtype',
    'prim::is_nested',
    'prim::max',
    'prim::min',
    'prim::requires_grad',
    'prim::type',
    'prim::unchecked_cast',
})  # fmt: skip
#: The methods whose graphs are checked: all that the package ever calls on a model file.
CHECKED_METHODS = EXPORTED_METHODS + ('forward',)
#: A hook of the file's own that ``torch.jit.load`` would run while reading it.
_LOAD_HOOK = re.compile(rb'\bdef\s+__setstate__\s*\(')
#: The code of a file larger than this is not scanned but refused [bytes].
MAX_CODE_BYTES = 64 * 1024 * 1024


def check_archive(path: str | Path, data: bytes | None = None) -> None:
    """
    Refuse a ``.ts`` archive whose code would run while it is loaded (``__setstate__``).

    ``data``: the file's bytes, when the caller has read them (the bytes it will load).

    Raises
    ------
    XirvioError
        ``PATH: refused: ...`` naming the code file, before ``torch.jit.load`` reads it.

    """
    p = Path(path)
    try:
        with zipfile.ZipFile(io.BytesIO(data) if data is not None else p) as archive:
            code = [i for i in archive.infolist() if i.filename.endswith('.py')]
            if sum(i.file_size for i in code) > MAX_CODE_BYTES:
                raise XirvioError(
                    f'{p}: refused: its code is over {MAX_CODE_BYTES >> 20} MiB; an exported '
                    'XIRVIO holds well under 1 MiB'
                )
            for info in code:
                if _LOAD_HOOK.search(archive.read(info)):
                    raise XirvioError(
                        f'{p}: refused: {info.filename} defines __setstate__, code that would '
                        'run while the file loads; an exported XIRVIO has none (export the '
                        'model again with xirvio export, or use a model you trust)'
                    )
    except (zipfile.BadZipFile, OSError, RuntimeError) as exc:
        raise XirvioError(f'{p}: not a TorchScript model ({exc})') from exc


def _kinds(block: Any) -> Iterator[str]:
    for node in block.nodes():
        yield node.kind()
        for inner in node.blocks():
            yield from _kinds(inner)


def graph_operators(module: Any) -> dict[str, set[str]]:
    """Return ``method -> operators`` of a loaded file's :data:`CHECKED_METHODS` (inlined)."""
    return {
        name: set(_kinds(getattr(module, name).inlined_graph))
        for name in CHECKED_METHODS
        if hasattr(module, name)
    }


def _mark(data: bytes) -> Path | None:
    """Return the cache mark of a file of these bytes that passed (None: no cache folder)."""
    key = hashlib.sha256(data)
    key.update(f'{torch.__version__}\n{sorted(ALLOWED_OPERATORS)}'.encode())
    try:
        return cache_dir() / 'checked' / key.hexdigest()
    except (KeyError, RuntimeError, OSError):  # no home folder to keep a cache in
        return None


def checked_before(data: bytes) -> bool:
    """
    Return whether a file of exactly these bytes passed :func:`check_operators` before.

    The mark is a file named by the SHA-256 of the bytes (and of torch's version and the
    allowlist) in the user's cache (:func:`~xirvio_ros.modelfile.native.cache_dir`), believed only
    when this user alone can write it, as the compiled kernels there.
    """
    mark = _mark(data)
    try:
        info = mark.stat() if mark is not None else None
    except OSError:
        return False
    return info is not None and info.st_uid == os.getuid() and not info.st_mode & 0o022


def remember_checked(data: bytes) -> None:
    """Mark a file of these bytes as checked (nothing when the cache cannot be written)."""
    mark = _mark(data)
    if mark is None:
        return
    try:
        mark.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        tmp = mark.with_name(f'.{mark.name}.{os.getpid()}')
        tmp.write_bytes(b'operators allowed\n')
        os.chmod(tmp, 0o600)
        os.replace(tmp, mark)
    except OSError:
        pass  # a read-only cache: the next load checks again


def check_operators(module: Any, path: str | Path) -> None:
    """
    Refuse a loaded file whose methods use an operator outside :data:`ALLOWED_OPERATORS`.

    Raises
    ------
    XirvioError
        ``PATH: refused: METHOD uses OPERATOR ...``, one line, for the first such operator.

    """
    try:
        found = graph_operators(module)
    except RuntimeError as exc:  # a graph that cannot be inlined (an interface call)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise XirvioError(f'{path}: refused: its graphs cannot be checked ({first})') from exc
    for method, kinds in sorted(found.items()):
        extra = sorted(kinds - ALLOWED_OPERATORS)
        if extra:
            more = f' (and {len(extra) - 1} more)' if len(extra) > 1 else ''
            raise XirvioError(
                f'{path}: refused: {method} uses {extra[0]}{more}, an operator an exported XIRVIO '
                'does not use (it could read or write files, print or run foreign code); '
                'export the model again with xirvio export, or use a model you trust'
            )
