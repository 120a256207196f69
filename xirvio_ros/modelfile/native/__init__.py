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
G_T's refinement iterations outside TorchScript: a small C kernel beside the model file.

An iteration of G_T refines a window's three tokens: its time is that of reading the decoder's
weights once, if each linear layer reads each weight row once for all the tokens. TorchScript's
matrix products on three rows take about three times a matrix-vector product, and an
iteration's ~80 small operators take as long again (docs/performance.md), so the runtime runs
the iterations by ``iterate.c`` (the same arithmetic: the fused self-attention, the folded
cross-attention, FiLM, the erf GELU) and everything else by the model file:

- :func:`load_kernel` compiles ``iterate.c`` with the system's C compiler (``$CC``, else
  ``cc``) once per source, compiler and CPU, into the cache (``$XIRVIO_CACHE``, else
  ``$XDG_CACHE_HOME/xirvio_ros``, else ``~/.cache/xirvio_ros``), and loads it; without a
  compiler it says why, and the runtime runs the model file's own iterations.
- :class:`NativeRefiner` holds one model's decoder weights (from its state dict) and runs
  ``n`` iterations of a batch of rows: ``[R, S, 6]`` -> ``[R, n, S, 6]``.
- :class:`NativeInfer` is the file's ``infer`` and ``infer_adaptive`` with the iterations
  native: the file's ``iteration_inputs``, the kernel, the file's ``critic_scores`` and
  ``summarise``. The same noise and the same outputs up to float32 summation order
  (``test/native/test_native.py``: within 1e-5 of the file's).

Nothing here changes the model file: a file exported before the split has no
``iteration_inputs`` and runs as before (:func:`native_methods_of`).
"""

from __future__ import annotations

import ctypes
import hashlib
from importlib import resources
import os
from pathlib import Path
import platform
import shlex
import shutil
import subprocess
import tempfile
from typing import Any

import torch
from torch import Tensor
from xirvio_ros.core.adaptive import ADAPTIVE_CHUNK, adaptive_chunk_size, adaptive_scan
from xirvio_ros.core.iterations import at_least_one
from xirvio_ros.core.names import SPLIT_METHODS


#: The file's methods the native path calls (files exported before it lack them).
__all__ = [
    'BoundCall',
    'cache_dir',
    'load_kernel',
    'NATIVE_METHODS',
    'native_methods_of',
    'NativeInfer',
    'NativeRefiner',
]


NATIVE_METHODS = SPLIT_METHODS
#: Compiler flags: no -ffast-math, whose start file would change the process's float mode.
FLAGS = (
    '-O3', '-fno-math-errno', '-fno-trapping-math', '-fno-signed-zeros', '-fassociative-math',
    '-shared', '-fPIC',
)  # fmt: skip
#: Tuned for the CPU it runs on, where the CPU's features are known (``/proc/cpuinfo``) and
#: the compiler takes it; otherwise the portable build.
NATIVE_FLAG = '-march=native'
#: Per-layer tensors of the weight table, in ``iterate.c``'s order (its header).
LAYER_WEIGHTS = (
    'norm1.weight', 'norm1.bias', 'self_attn.in_proj_weight', 'self_attn.in_proj_bias',
    'self_attn.out_proj.weight', 'self_attn.out_proj.bias', 'norm2.weight', 'norm2.bias',
    'cross_attn.out_proj.bias', 'norm3.weight', 'norm3.bias', 'ffn.0.weight', 'ffn.0.bias',
)  # fmt: skip
_P = ctypes.c_void_p


def cache_dir() -> Path:
    """Return the folder compiled kernels are kept in."""
    if os.environ.get('XIRVIO_CACHE'):
        return Path(os.environ['XIRVIO_CACHE'])
    base = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(base) / 'xirvio_ros'


def _cpu_flags() -> str:
    """Return the CPU's feature line of ``/proc/cpuinfo`` ('' where there is none)."""
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith(('flags', 'Features')):
                return line
    except OSError:
        pass
    return ''


def load_kernel(cache: Path | None = None) -> tuple[Any | None, str]:
    """
    Return the compiled kernel (a ``ctypes.CDLL``) and ``''``, or None and why it is not there.

    Compiles on the first call for a source, compiler and CPU (about a second), written
    atomically into ``cache`` (default :func:`cache_dir`), so runs beside each other share it.
    ``-march=native`` only where the CPU's features are known (they are in the cache key: a
    cache shared by two CPUs holds a build for each), and the portable build where the
    compiler refuses it.
    """
    try:
        return _load_kernel(cache)
    except Exception as err:  # noqa: BLE001  (any failure here means: run TorchScript)
        return None, f'the native iterations cannot be set up: {type(err).__name__}: {err}'


def _load_kernel(cache: Path | None) -> tuple[Any | None, str]:
    source = resources.files(__package__).joinpath('iterate.c').read_text()
    command = shlex.split(os.environ.get('CC') or 'cc')
    compiler = shutil.which(command[0]) if command else None
    if compiler is None:
        return None, f'no C compiler ({os.environ.get("CC") or "cc"}) on PATH'
    command[0] = compiler
    cpu = _cpu_flags()
    tunings = ([NATIVE_FLAG] if cpu else []) + ['']
    folder = cache if cache is not None else cache_dir()
    reason = ''
    for tuning in tunings:
        flags = [*FLAGS, tuning] if tuning else list(FLAGS)
        key = '\n'.join([source, *command, *flags, platform.machine(), cpu])
        lib_path = folder / f'iterate-{hashlib.sha256(key.encode()).hexdigest()[:16]}.so'
        if not lib_path.exists():
            reason = _compile(command, flags, source, folder, lib_path)
            if reason:
                continue
        lib, reason = _open(lib_path)
        if lib is None and reason.startswith('cannot load'):  # a damaged cache: build it again
            lib_path.unlink(missing_ok=True)
            reason = _compile(command, flags, source, folder, lib_path)
            if reason:
                continue
            lib, reason = _open(lib_path)
            if lib is None:
                reason += f' (remove {folder} to build the kernel again)'
        return lib, reason
    return None, reason


def _open(lib_path: Path) -> tuple[Any | None, str]:
    """Load a compiled kernel that only this user could have written."""
    info = lib_path.stat()
    if info.st_uid != os.getuid() or info.st_mode & 0o022:
        return None, f"{lib_path} is not this user's alone (owner or mode): not loaded"
    try:
        lib = ctypes.CDLL(str(lib_path))
    except OSError as err:
        return None, f'cannot load {lib_path}: {err}'
    lib.xirvio_scratch.restype = ctypes.c_long
    lib.xirvio_scratch.argtypes = [_P, ctypes.c_int]
    lib.xirvio_iterate.restype = ctypes.c_int
    lib.xirvio_iterate.argtypes = [_P, _P, _P, ctypes.c_int, _P, _P, _P, _P, ctypes.c_int, _P, _P]
    return lib, ''


def _compile(
    command: list[str], flags: list[str], source: str, folder: Path, lib_path: Path
) -> str:
    """Compile ``source`` to ``lib_path`` atomically; return '' or why it failed."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            src = Path(tmp) / 'iterate.c'
            src.write_text(source)
            out = Path(tmp) / lib_path.name
            cmd = [*command, *flags, '-o', str(out), str(src), '-lm']
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            if done.returncode != 0:
                first = (done.stderr.strip().splitlines() or ['no message'])[0]
                return f'{Path(command[0]).name} failed on iterate.c: {first}'
            os.chmod(out, 0o755)
            os.replace(out, lib_path)
    except (OSError, subprocess.SubprocessError) as err:
        return (
            f'cannot compile the native iterations in {folder}: {err} (XIRVIO_CACHE names '
            'another folder)'
        )
    return ''


def native_methods_of(module: Any) -> bool:
    """Return whether a loaded model file has the methods the native path calls."""
    return all(hasattr(module, name) for name in NATIVE_METHODS)


def _address(t: Tensor) -> int:
    return int(t.data_ptr())


class NativeRefiner:
    """
    G_T's decoder weights of one model, and the kernel that runs its iterations.

    ``state`` is the network's state dict (the model file's ``model.*`` entries, or an eager
    :class:`~xirvio_ros.model.xirvio.Xirvio`'s); ``heads`` the config's. Float32 on the CPU.
    """

    def __init__(self, lib: Any, state: dict[str, Tensor], heads: int, prefix: str = '') -> None:
        """Copy the decoder's weights out of ``state`` (keys under ``prefix``)."""
        self.lib = lib
        t = f'{prefix}transformer.'
        layers = 0
        while f'{t}layers.{layers}.norm1.weight' in state:
            layers += 1

        def get(name: str) -> Tensor:
            return state[t + name].detach().to('cpu', torch.float32).contiguous().clone()

        table = [
            get('query.weight'), get('query.bias'), get('query_pos')[0].contiguous(),
            get('norm.weight'), get('norm.bias'), get('head.weight'), get('head.bias'),
        ]  # fmt: skip
        for i in range(layers):
            table += [get(f'layers.{i}.{name}') for name in LAYER_WEIGHTS]
        for i in range(layers):
            table += [get(f'layers.{i}.ffn.3.weight'), get(f'layers.{i}.ffn.3.bias')]
        self._weights = table  # kept alive: the table holds their addresses
        self._table = (_P * len(table))(*[_address(x) for x in table])
        query = table[0]
        self.width = int(query.shape[0])
        self.noise_width = int(query.shape[1]) - 6
        self.hidden = int(table[7 + 11].shape[0]) if layers else 0
        self.heads = int(heads)
        self.layers = layers
        self.steps = int(table[2].shape[0])

    @property
    def weights(self) -> tuple[Tensor, ...]:
        """Return the tensors the kernel reads, in its table's order (its copies of the file's)."""
        return tuple(self._weights)

    def run(
        self, start: Tensor, z: Tensor, scale: Tensor, gains: Tensor, ctx: list[Tensor]
    ) -> Tensor:
        """
        Run ``len(gains)`` iterations from ``start`` ``[R, S, 6]``: poses ``[R, n, S, 6]``.

        ``z`` ``[R, S, Z]``, ``scale`` ``[6]``, ``gains`` ``[n, 6]`` and ``ctx`` (seven
        tensors a layer) as the file's ``iteration_inputs`` and ``iteration_gains`` give them.
        """
        return self.bind(z, scale, ctx).run(start, gains)

    def bind(self, z: Tensor, scale: Tensor, ctx: list[Tensor]) -> BoundCall:
        """Return a call's fixed inputs, checked and laid out once, to run chunks of it."""
        return BoundCall(self, z, scale, ctx)

    def check(self, z: Tensor, ctx: list[Tensor]) -> None:
        """Raise ``RuntimeError`` for a call's inputs of other shapes than the kernel reads."""
        s, d = self.steps, self.width
        if len(ctx) != 7 * self.layers:
            raise RuntimeError(f'native iterations: {len(ctx)} context tensors, expected '
                               f'{7 * self.layers}')  # fmt: skip
        rows, keys = int(ctx[0].shape[0]), int(ctx[0].shape[1])  # the folded keys' [R, K, D]
        want = {'z': (z, (rows, s, self.noise_width))}
        for i in range(self.layers):
            for j, shape in enumerate(
                [(rows, keys, d), (rows, keys, d), (rows, 1, keys)] + [(rows, s, d)] * 4
            ):
                want[f'context {i}.{j}'] = (ctx[7 * i + j], shape)
        for name, (t, shape) in want.items():
            if tuple(t.shape) != shape:
                raise RuntimeError(f'native iterations: {name} is {tuple(t.shape)}, expected '
                                   f'{shape}')  # fmt: skip


class BoundCall:
    """One call's noise, pose scale and context for the kernel: chunks of iterations run on it."""

    def __init__(
        self, refiner: NativeRefiner, z: Tensor, scale: Tensor, ctx: list[Tensor]
    ) -> None:
        """Check ``z`` and ``ctx`` (:meth:`NativeRefiner.check`) and lay them out for C."""
        refiner.check(z, ctx)
        self.refiner = refiner
        self.rows, r = int(ctx[0].shape[0]), refiner
        keys = int(ctx[0].shape[1])
        self.dims = (ctypes.c_int * 7)(
            r.width, r.hidden, r.heads, r.steps, r.noise_width, r.layers, keys
        )
        # Kept alive with the tables that hold their addresses.
        self._inputs = [c.to(torch.float32).contiguous() for c in ctx]
        self._table = (_P * len(self._inputs))(*[_address(c) for c in self._inputs])
        self._z, self._scale = (x.to(torch.float32).contiguous() for x in (z, scale))
        size = int(r.lib.xirvio_scratch(self.dims, self.rows))
        self._scratch = torch.empty(size, dtype=torch.float32)

    def run(self, start: Tensor, gains: Tensor) -> Tensor:
        """Run ``len(gains)`` iterations from ``start`` ``[R, S, 6]``: ``[R, n, S, 6]``."""
        r, n = self.refiner, int(gains.shape[0])
        if tuple(start.shape) != (self.rows, r.steps, 6) or tuple(gains.shape) != (n, 6):
            raise RuntimeError(f'native iterations: start {tuple(start.shape)} and gains '
                               f'{tuple(gains.shape)}, expected ({self.rows}, {r.steps}, 6) '
                               'and (n, 6)')  # fmt: skip
        p = start.to(torch.float32).contiguous().clone()
        gc = gains.to(torch.float32).contiguous()
        out = torch.empty(self.rows, n, r.steps, 6, dtype=torch.float32)
        rc = r.lib.xirvio_iterate(
            self.dims, r._table, self._table, self.rows, _address(p), _address(self._z),
            _address(self._scale), _address(gc), n, _address(out), _address(self._scratch),
        )  # fmt: skip
        if rc != 0:
            raise RuntimeError(f'native iterations refused sizes {list(self.dims)}')
        return out


class NativeInfer:
    """A loaded model file's ``infer`` and ``infer_adaptive`` with native iterations."""

    def __init__(self, module: Any, refiner: NativeRefiner) -> None:
        """Run ``module``'s (a frozen file keeping :data:`NATIVE_METHODS`) with ``refiner``."""
        self.module = module
        self.refiner = refiner

    def infer(
        self, visual: Tensor, imu: Tensor, iterations: int, samples: int
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Run the file's ``infer`` with the iterations run by the kernel."""
        mod = self.module
        start, z, weights, encodings, cond, scale, ctx = mod.iteration_inputs(visual, imu, samples)
        gains = mod.iteration_gains(at_least_one(iterations), scale)
        poses = self.refiner.run(start, z, scale, gains, ctx)  # [M B, I, S, 6]
        scores = mod.critic_scores(poses, encodings, cond)  # [M B, I]
        return mod.summarise(poses, scores, weights, samples)

    def infer_adaptive(
        self,
        visual: Tensor,
        imu: Tensor,
        iterations: int,
        samples: int,
        threshold: float,
        patience: int,
    ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Run the file's ``infer_adaptive`` (its chunks and stop rule), iterations native."""
        mod = self.module
        iterations = at_least_one(iterations)
        start, z, weights, encodings, cond, scale, ctx = mod.iteration_inputs(visual, imu, samples)
        gains = mod.iteration_gains(iterations, scale)
        critic = mod.critic_context(encodings, cond)  # once a call, as the file's
        call = self.refiner.bind(z, scale, ctx)  # likewise
        rows = int(start.shape[0])
        reference = torch.zeros(rows)
        since = torch.zeros(rows, dtype=torch.long)
        poses: list[Tensor] = []
        scores: list[Tensor] = []
        p, done = start, False
        while len(poses) < iterations and not done:
            size = adaptive_chunk_size(len(poses), iterations, patience, ADAPTIVE_CHUNK)
            block = call.run(p, gains.narrow(0, len(poses), size))
            p = block[:, -1]
            chunk = mod.critic_scores_in(block, critic)  # [M B, n]
            kept, reference, since, done = adaptive_scan(
                chunk, reference, since, len(poses) == 0, float(threshold), int(patience)
            )
            poses += [block[:, j] for j in range(kept)]
            scores += [chunk[:, j] for j in range(kept)]
        stacked = torch.stack(poses, dim=1)  # [M B, I_run, S, 6]
        return mod.summarise(stacked, torch.stack(scores, dim=1), weights, samples)
