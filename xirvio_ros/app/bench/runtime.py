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
``xirvio bench runtime``: per-frame latency of the runtime, broken down by stage.

For each flow backend (``dis``; ``raft_small`` with random weights, which time the same), the
given variant at 256 x 512 and each iteration count: flow, encoders (flow encoding, IMU encoders
and policy), the transformer's iterations and the critic, timed separately on the eager model,
and the whole cached pipeline (one flow and one encoding per frame, then ``infer`` of the
exported model) against a naive one that recomputes the three flows of every window. Frames are
rendered by the synthetic world so that DIS sees real texture. Peak memory is the process's
maximum resident set size after each backend.

The bound of an iteration (:func:`iteration_bound`): one iteration of G_T refines three tokens,
so it is bound by reading its weights, not by arithmetic. The report gives the bytes of the
weights one iteration reads (:func:`iteration_weight_bytes`: the decoder's, not the memory's
keys and values or the FiLM, which are computed once a call), the time this machine takes to
stream as many bytes through one matrix-vector product (``torch.mv``, best of the repeats), and
the per-iteration time of the exported model's ``infer`` (I = 16 against I = 1, so the critic's
share of an iteration is in it) over that bound: as the runtime runs it (the native iterations
of :mod:`xirvio_ros.modelfile.native` where they build) and with the file's TorchScript iterations,
and G_T's iteration alone in the native kernel.

The camera warp (:func:`bench_warp`): the time to warp one image of a few real cameras (KITTI's
two, a 4:3 and a 16:9 one) into the canonical view that a model trained through it flows on
(:mod:`xirvio_ros.core.camera`; the training recipe's 128 x 256), which the runtime adds to every
frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
import resource
import tempfile
import time

import numpy as np
from numpy.typing import NDArray
import torch
from xirvio_ros.core.dis_flow import DisFlow, to_gray
from xirvio_ros.learning.export import export_model
from xirvio_ros.model.config import preset
from xirvio_ros.model.encoders import RaftBackend
from xirvio_ros.model.policy import apply_weights
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.runtime.engine import Engine


@dataclass
class Bound:
    """An iteration's time against streaming its weights through a matrix-vector product."""

    weight_bytes: int
    stream_ms: float
    #: Per iteration of the engine's ``infer`` (I = 16 against I = 1, the critic's scoring of
    #: each iteration included), run by ``backend``.
    iteration_ms: float
    backend: str = 'torchscript'
    #: The same with the file's TorchScript iterations, when the engine runs native ones.
    torchscript_ms: float | None = None
    #: G_T's iteration alone in the native kernel (no critic), when the engine has it.
    kernel_ms: float | None = None
    #: The critic's weights that scoring one more iteration reads (:func:`critic_weight_bytes`)
    #: and the stream time of G_T's and those together: the bound of ``iteration_ms``.
    critic_bytes: int = 0
    both_stream_ms: float = 0.0

    @property
    def ratio(self) -> float:
        """Return the iteration's time over the bound (1: as fast as the weights stream)."""
        return self.times(self.iteration_ms)

    def times(self, ms: float) -> float:
        """Return ``ms`` over the bound."""
        return ms / max(self.stream_ms, 1e-9)

    def times_both(self, ms: float) -> float:
        """Return ``ms`` over the bound of G_T's and the critic's weights together."""
        return ms / max(self.both_stream_ms, 1e-9)


@dataclass
class BackendBench:
    """Milliseconds per frame of one backend."""

    backend: str
    flow_ms: float
    pair_ms: float
    stages: dict[int, dict[str, float]]  # iterations -> encoders/transformer/critic ms
    cached_ms: dict[int, float]
    naive_ms: dict[int, float]
    peak_rss_mb: float
    bound: Bound | None = None


def iteration_weight_bytes(model: Xirvio) -> int:
    """
    Return the bytes of the weights one G_T iteration reads.

    The query projection, each decoder layer's norms, self-attention and feed-forward block,
    the cross-attention's folded keys and values (``2 H S N_C`` values and ``H S`` offsets, made
    once a call in place of its query and output projections) with its output bias, the final
    norm and the head; not the encoder, the memory or the FiLM layers (once a call).
    """
    t = model.transformer
    tensors = [*t.query.parameters(), t.query_pos, *t.norm.parameters(), *t.head.parameters()]
    values = 0
    for layer in t.layers:
        tensors += [*layer.norm1.parameters(), *layer.norm2.parameters()]
        tensors += [*layer.norm3.parameters(), *layer.self_attn.parameters()]
        tensors += [layer.cross_attn.out_proj.bias, *layer.ffn.parameters()]
        values += layer.heads * model.steps * (2 * layer.width + 1)  # folded keys and values
    return sum(x.numel() * x.element_size() for x in tensors) + 4 * values


def critic_weight_bytes(model: Xirvio) -> int:
    """
    Return the bytes of the critic's weights that scoring one iteration's poses reads.

    The pose embedding, each encoder layer's norms, self-attention and feed-forward block, the
    final norm and the score; not the encodings' projection, the positions or the FiLM layers
    (once a call: :meth:`Critic.context <xirvio_ros.model.critic.Critic.context>`).
    """
    c = model.critic
    tensors = [*c.pose_embed.parameters(), *c.encoder.norm.parameters(), *c.score.parameters()]
    for layer in c.encoder.layers:
        tensors += [*layer.norm1.parameters(), *layer.attn.parameters()]
        tensors += [*layer.norm2.parameters(), *layer.ffn.parameters()]
    return sum(x.numel() * x.element_size() for x in tensors)


def stream_ms(weight_bytes: int, repeats: int) -> float:
    """Milliseconds of one ``torch.mv`` over a float32 matrix of ``weight_bytes`` (best)."""
    cols = 1024
    rows = max(weight_bytes // (4 * cols), 1)
    matrix = torch.randn(rows, cols)
    vector = torch.randn(cols)
    return _best_ms(lambda: torch.mv(matrix, vector), max(repeats, 10))


def iteration_bound(
    model: Xirvio,
    engine: Engine,
    repeats: int,
    high: int = 16,
    torchscript: Engine | None = None,
) -> Bound:
    """
    Time an iteration of ``engine`` (I = ``high`` against I = 1) against its weight stream.

    With native iterations, also G_T's iteration alone in the kernel and, given
    ``torchscript`` (the same file with ``native=False``), the file's own iterations.
    """
    vis = torch.randn(3, model.feature_width)
    imu = np.zeros((3, 11, 6), np.float32)

    def per_iteration(e: Engine) -> float:
        one = _best_ms(lambda: e.infer(vis, imu, 1, 1), max(repeats, 20))
        many = _best_ms(lambda: e.infer(vis, imu, high, 1), max(repeats, 20))
        return (many - one) / (high - 1)

    nbytes, critic = iteration_weight_bytes(model), critic_weight_bytes(model)
    bound = Bound(
        nbytes, stream_ms(nbytes, max(repeats, 50)), per_iteration(engine),
        engine.iterations_backend, critic_bytes=critic,
        both_stream_ms=stream_ms(nbytes + critic, max(repeats, 50)),
    )  # fmt: skip
    if engine.native is not None:
        bound.kernel_ms = _kernel_ms(engine, vis, imu, repeats, high)
        if torchscript is not None:
            bound.torchscript_ms = per_iteration(torchscript)
    return bound


def _kernel_ms(
    engine: Engine, vis: torch.Tensor, imu: NDArray[np.float32], repeats: int, high: int
) -> float:
    """Milliseconds of one G_T iteration in the native kernel (``high`` against one)."""
    assert engine.native is not None
    module, refiner = engine.native.module, engine.native.refiner
    with torch.no_grad():
        start, z, _, _, _, scale, ctx = module.iteration_inputs(
            vis[None], torch.as_tensor(imu)[None], 1
        )
        gains = module.iteration_gains(high, scale)
        one = _best_ms(lambda: refiner.run(start, z, scale, gains[:1], ctx), max(repeats, 50))
        many = _best_ms(lambda: refiner.run(start, z, scale, gains, ctx), max(repeats, 50))
    return (many - one) / (high - 1)


#: Cameras whose warp into the canonical view is timed: label, spec, height x width.
WARP_CAMERAS: tuple[tuple[str, str, tuple[int, int]], ...] = (
    ('KITTI 00-02', 'kitti:00', (376, 1241)),
    ('KITTI 04-10', 'kitti:05', (370, 1226)),
    ('VGA 4:3 65 deg', 'hfov:65', (480, 640)),
    ('720p 16:9 70 deg', 'hfov:70', (720, 1280)),
)


@dataclass
class WarpBench:
    """Milliseconds a frame of one camera's warp into the canonical view."""

    camera: str
    size_hw: tuple[int, int]
    warp_ms: float
    coverage: float


def bench_warp(view_hw: tuple[int, int], repeats: int) -> list[WarpBench]:
    """
    Time :class:`~xirvio_ros.core.camera.CameraWarp` of each :data:`WARP_CAMERAS` into ``view_hw``.

    The runtime warps every colour image once before its flow (best of ``repeats``; a
    textured frame, since the cost does not depend on the content).
    """
    from xirvio_ros.core.camera import CameraWarp, canonical_camera, parse_camera

    out = []
    rng = np.random.default_rng(0)
    for label, spec, hw in WARP_CAMERAS:
        warp = CameraWarp(parse_camera(spec, hw), canonical_camera(view_hw))
        image = rng.integers(0, 256, size=(*hw, 3), dtype=np.uint8)
        ms = _best_ms(lambda warp=warp, image=image: warp.warp(image), max(repeats, 10))
        out.append(WarpBench(label, hw, ms, warp.coverage))
    return out


def warp_lines(results: list[WarpBench], view_hw: tuple[int, int]) -> list[str]:
    """Return the warp's part of the report."""
    out = [f'  camera warp into the canonical {view_hw[0]}x{view_hw[1]} view (once a frame):']
    for r in results:
        out.append(
            f'    {r.camera:<17} {f"{r.size_hw[1]}x{r.size_hw[0]}":>9}: {r.warp_ms:5.2f} ms, '
            f'coverage {100.0 * r.coverage:.0f} %'
        )
    return out


def _frames(count: int, hw: tuple[int, int]) -> list[np.ndarray]:
    from xirvio_ros.synth.render import kitti_like_camera, Renderer
    from xirvio_ros.synth.trajectory import procedural_trajectory
    from xirvio_ros.synth.world import build_world

    traj = procedural_trajectory(count, seed=3)
    poses = traj.frame_poses
    renderer = Renderer(build_world(poses[:, :3, 3], seed=3), kitti_like_camera(*hw))
    return [renderer.render(p)[0] for p in poses]


def _best_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()
    best = float('inf')
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def _stages(model: Xirvio, iterations: int, repeats: int) -> dict[str, float]:
    n = model.feature_width
    vis = torch.randn(1, 3, n)
    imu = torch.randn(1, 3, 11, 6)
    with torch.no_grad():
        gyro, accel = model.encode_imu(imu)
        parts = [vis, gyro, accel]
        enc = torch.cat(parts, dim=-1)
        weights = model.policy(enc)
        cond = torch.cat([gyro, accel], dim=-1)
        z = model.noise(1, torch.device('cpu'))
        weighted = apply_weights(parts, weights)
        poses = model.transformer(weighted, cond, z, iterations)

        def encoders() -> None:
            g, a = model.encode_imu(imu)
            model.policy(torch.cat([vis, g, a], dim=-1))

        return {
            'encoders': _best_ms(encoders, repeats),
            'transformer': _best_ms(
                lambda: model.transformer(weighted, cond, z, iterations), repeats
            ),
            'critic': _best_ms(lambda: model.critic.score_iterations(poses, enc, cond), repeats),
        }


def bench_backend(
    backend: str, variant: str, counts: tuple[int, ...], frames: int, repeats: int
) -> BackendBench:
    """Time one backend (see the module doc)."""
    torch.manual_seed(0)
    cfg = preset(variant).with_(flow_backend=backend)
    model = Xirvio(cfg).eval()
    imgs = _frames(frames + 1, cfg.image_hw)
    if backend == 'raft_small':
        raft = RaftBackend(cfg, None)
        pair = [torch.from_numpy(i).permute(2, 0, 1)[None] for i in imgs[:2]]

        def flow_only() -> None:
            raft(pair[0], pair[1])
    else:
        dis = DisFlow()
        gray = [to_gray(i) for i in imgs[:2]]

        def flow_only() -> None:
            dis(gray[0], gray[1], cfg.flow_input_hw, cfg.image_hw)

    with torch.no_grad():
        flow_ms = _best_ms(flow_only, repeats)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'm.ts'
        export_model(model, cfg, {}, path, raft_weights=None)
        engine = Engine(path, 'cpu')
        pair_ms = []
        for i in range(frames):
            engine.encode_pair(imgs[i], imgs[i + 1])
            pair_ms.append(engine.timing.flow_ms + engine.timing.encode_ms)
        per_pair = float(np.median(pair_ms))
        cached, naive, stages = {}, {}, {}
        vis = torch.randn(3, cfg.feature_width)
        imu = np.zeros((3, 11, 6), np.float32)
        for count in counts:
            infer = _best_ms(lambda count=count: engine.infer(vis, imu, count, 1), repeats)
            cached[count] = per_pair + infer
            naive[count] = 3 * per_pair + infer
            stages[count] = _stages(model, count, repeats)
        bound = None
        if backend == 'dis':
            plain = Engine(path, 'cpu', native=False)
            bound = iteration_bound(model, engine, repeats, torchscript=plain)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return BackendBench(backend, flow_ms, per_pair, stages, cached, naive, peak, bound)


def lines(results: list[BackendBench], variant: str) -> list[str]:
    """Return the report."""
    threads = torch.get_num_threads()
    out = [f'bench runtime: XIRVIO-{variant.upper()} at 256x512 on {threads} CPU threads']
    for r in results:
        out.append(
            f'  {r.backend}: one flow pass {r.flow_ms:.1f} ms; flow + encoding of a new frame '
            f'{r.pair_ms:.1f} ms; peak RSS {r.peak_rss_mb:.0f} MB'
        )
        for count, ms in r.cached_ms.items():
            st = r.stages[count]
            rtf = 100.0 / ms
            out.append(
                f'    I={count:<3} cached {ms:7.1f} ms/frame  naive {r.naive_ms[count]:7.1f} '
                f'({r.naive_ms[count] / ms:.2f}x)  vs one flow pass {ms / r.flow_ms:.2f}x  '
                f'real-time factor at 10 Hz {rtf:.2f}  [encoders {st["encoders"]:.1f}, '
                f'transformer {st["transformer"]:.1f}, critic {st["critic"]:.1f} ms]'
            )
        b = r.bound
        if b is not None:
            out += _bound_lines(b)
    return out


def _bound_lines(b: Bound) -> list[str]:
    """Return the per-iteration part of the report."""
    both = (b.weight_bytes + b.critic_bytes) / 1e6
    out = [
        f'    the bound: G_T reads {b.weight_bytes / 1e6:.2f} MB of weights an iteration; a '
        f'matrix-vector product over as many bytes takes {b.stream_ms:.3f} ms here (with the '
        f"critic's {b.critic_bytes / 1e6:.2f} MB that scoring it reads: "
        f'{b.both_stream_ms:.3f} ms)',
    ]
    if b.kernel_ms is not None:
        out.append(
            f"    G_T's iteration alone in the native kernel: {b.kernel_ms:.3f} ms, "
            f'{b.times(b.kernel_ms):.2f}x that bound'
        )
    rows = [(b.backend, b.iteration_ms)]
    rows += [('torchscript', b.torchscript_ms)] if b.torchscript_ms is not None else []
    for name, ms in rows:
        out.append(
            f"    per iteration of infer (I=16 against I=1, the critic's scoring included), "
            f'{name}: {ms:.2f} ms, {b.times(ms):.2f}x the bound of G_T, '
            f'{b.times_both(ms):.2f}x that of the {both:.2f} MB of both'
        )
    return out
