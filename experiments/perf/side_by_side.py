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

r"""
Old code against new, timed side by side in one run: the runtime's time a frame.

    git -C /work/main archive 30d4e9c | tar -x -C /tmp/old30
    .venv/bin/python experiments/perf/side_by_side.py --old /tmp/old30 --variant s
    .venv/bin/python experiments/perf/side_by_side.py --old /tmp/old30 --size 376x1241 \
        --view 128x256

Two worker processes, one per source tree (``--old``, and this checkout), each build the same
network (seed 0; the old one loads the new one's state dict, so the weights are the same and
the state dict is unchanged), export it with their own ``export_model`` and load it with their
own runtime ``Engine`` (frozen, warmed up). The frames are rendered once by the synthetic world
(real texture for DIS). The parent asks the workers in turn, never both at once, to time
``--frames`` frames as the runtime runs them: with ``--view`` on the new side, the warp of the
new frame into the model's canonical view (its camera: KITTI's field of view at ``--size``);
one DIS flow and one encoding of the new frame (``encode_prepared``), then ``infer`` of the
window at I iterations with one sample. Each round gives each side's median a frame; the report
gives both medians and the new/old ratio (median over rounds), and the largest difference
between the two sides' outputs on the same inputs (a check that they compute the same thing).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time
from typing import Any


NEW_TREE = Path(__file__).resolve().parents[2]


def _worker(tree: str) -> None:
    """Serve timing requests on stdin (one JSON object a line) with the code of ``tree``."""
    sys.path.insert(0, tree)
    import numpy as np
    import torch
    from xirvio_ros.learning.export import export_model
    from xirvio_ros.model.config import preset
    from xirvio_ros.model.xirvio import Xirvio
    from xirvio_ros.runtime.engine import Engine

    engine: Any = None
    frames: Any = None
    for line in sys.stdin:
        req = json.loads(line)
        if req['op'] == 'load':
            torch.set_num_threads(req['threads'])
            torch.manual_seed(0)
            cfg = preset(req['variant'])
            if req.get('view'):  # the new side only: a model with the canonical camera
                cfg = cfg.with_(view_hw=tuple(req['view']))
            model = Xirvio(cfg).eval()
            if Path(req['state']).exists():
                model.load_state_dict(torch.load(req['state']))
            else:
                with torch.no_grad():  # FiLM and head off zero, so the outputs mean something
                    for name, p in model.named_parameters():
                        if 'film' in name or 'head' in name:
                            p.normal_(std=0.05)
                torch.save(model.state_dict(), req['state'])
            path = Path(req['dir']) / f'{req["side"]}.ts'
            export_model(model, cfg, {}, path, raft_weights=None)
            engine = Engine(path, 'cpu')
            frames = np.load(req['frames'])
            warp = None
            if req.get('view'):  # the runtime warps each frame into the view before its flow
                from xirvio_ros.core.camera import CameraWarp, parse_camera

                warp = CameraWarp(parse_camera('kitti', frames.shape[1:3]), engine.view)
            torch.manual_seed(1)
            vis, imu = (
                torch.randn(3, cfg.feature_width),
                np.random.default_rng(1).normal(size=(3, 11, 6)),
            )
            with torch.no_grad():
                out = engine.module.infer(
                    vis[None], torch.as_tensor(imu, dtype=torch.float32)[None], 16, 1
                )
            reply: dict[str, Any] = {
                'file': str(sys.modules['xirvio_ros'].__file__),
                'outputs': [o.double().flatten().tolist() for o in out],
            }
        else:
            imu = np.zeros((3, 11, 6), np.float32)
            imu[..., 2] = 9.81

            def prepare(frame: Any, engine: Any = engine, warp: Any = warp) -> Any:
                return engine.prepare(frame if warp is None else warp.warp(frame))

            prepared = [prepare(f) for f in frames]
            window = [engine.encode_prepared(prepared[i], prepared[i + 1]) for i in range(3)]
            times = []
            for i in range(req['frames']):
                t0 = time.perf_counter()
                p = prepare(frames[i + 1])
                window = (window + [engine.encode_prepared(prepared[i], p)])[-3:]
                engine.infer(torch.stack(window), imu, req['iterations'], 1)
                times.append(1e3 * (time.perf_counter() - t0))
            reply = {'ms': float(np.median(times))}
        print(json.dumps(reply), flush=True)


class _Side:
    def __init__(self, name: str, tree: Path) -> None:
        self.name = name
        self.proc = subprocess.Popen(
            [sys.executable, __file__, '--worker', str(tree)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=tree,
            env={**os.environ, 'PYTHONWARNINGS': 'ignore'},
        )  # fmt: skip

    def ask(self, **req: Any) -> dict[str, Any]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps(req) + '\n')
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f'{self.name} worker failed')
        return json.loads(line)

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def _render(count: int, path: Path, size_hw: tuple[int, int]) -> None:
    """Render ``count`` frames at ``size_hw`` through KITTI's field of view (``kitti``)."""
    import numpy as np
    from xirvio_ros.core.camera import parse_camera
    from xirvio_ros.synth.render import Camera, Renderer
    from xirvio_ros.synth.trajectory import procedural_trajectory
    from xirvio_ros.synth.world import build_world

    poses = procedural_trajectory(count, seed=3).frame_poses
    cam = parse_camera('kitti', size_hw)
    camera = Camera(cam.k, cam.height, cam.width)
    renderer = Renderer(build_world(poses[:, :3, 3], seed=3), camera)
    np.save(path, np.stack([renderer.render(p)[0] for p in poses]))


def main() -> int:
    """Run the comparison (module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--old', type=Path, help='the old source tree (git archive)')
    parser.add_argument('--worker', help=argparse.SUPPRESS)
    parser.add_argument('--variant', default='s')
    parser.add_argument('--iterations', type=int, nargs='+', default=[1, 4, 16])
    parser.add_argument('--rounds', type=int, default=5)
    parser.add_argument('--frames', type=int, default=20, help='frames timed a round')
    parser.add_argument('--threads', type=int, default=2, help='torch threads of each side')
    parser.add_argument(
        '--size', default='256x512', help='frame size HxW (KITTI field of view; 376x1241: KITTI)'
    )
    parser.add_argument(
        '--view', help='the new side: a model with this canonical view HxW (128x256: the recipe)'
    )
    args = parser.parse_args()
    size_hw = tuple(int(v) for v in args.size.split('x'))
    view = [int(v) for v in args.view.split('x')] if args.view else None
    if args.worker:
        _worker(args.worker)
        return 0
    if args.old is None:
        parser.error('--old TREE is needed')
    with tempfile.TemporaryDirectory() as tmp:
        frames = Path(tmp) / 'frames.npy'
        _render(args.frames + 2, frames, size_hw)  # type: ignore[arg-type]
        state = str(Path(tmp) / 'state.pt')
        sides = [_Side('new', NEW_TREE), _Side('old', args.old.resolve())]
        loaded = {}
        for s in sides:  # new first: it writes the state dict the old one loads
            loaded[s.name] = s.ask(
                op='load', variant=args.variant, threads=args.threads, state=state, dir=tmp,
                frames=str(frames), side=s.name, view=view if s.name == 'new' else None,
            )  # fmt: skip
        diff = max(
            abs(a - b)
            for x, y in zip(loaded['new']['outputs'], loaded['old']['outputs'], strict=True)
            for a, b in zip(x, y, strict=True)
        )
        ms: dict[tuple[str, int], list[float]] = {}
        began = os.getloadavg()[0]
        for _ in range(args.rounds):
            for count in args.iterations:
                for s in sides:
                    t = s.ask(op='time', iterations=count, frames=args.frames)['ms']
                    ms.setdefault((s.name, count), []).append(t)
        for s in sides:
            s.close()
    print(
        f'side by side: XIRVIO-{args.variant.upper()} dis, frames {args.size}, new side view '
        f'{args.view or "none (images as they come)"}, {args.threads} threads '
        f'each, {args.rounds} rounds of {args.frames} frames, load average '
        f'{began:.2f} -> {os.getloadavg()[0]:.2f}'
    )
    for name in ('new', 'old'):
        print(f'  {name}: {loaded[name]["file"]}')
    print(f'  largest output difference (I = 16, same weights and inputs): {diff:.3g}')
    print('  I    old ms/frame   new ms/frame   new/old (median of rounds)')
    for count in args.iterations:
        old, new = ms[('old', count)], ms[('new', count)]
        ratios = sorted(n / o for n, o in zip(new, old, strict=True))
        mid_old, mid_new = sorted(old)[len(old) // 2], sorted(new)[len(new) // 2]
        print(
            f'  {count:<3}  {mid_old:12.1f}   {mid_new:12.1f}   {ratios[len(ratios) // 2]:.3f} '
            f'(rounds {ratios[0]:.3f}..{ratios[-1]:.3f})'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
