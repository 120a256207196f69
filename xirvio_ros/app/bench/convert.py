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
``xirvio bench convert``: conversion rate beside the rate of only decoding the same images.

Decoding the PNGs is the floor that conversion cannot beat: the converter decodes each image once
(one thread, ahead of the writer) and then serialises and writes it. Both are timed on the same
files, warm in the page cache, best of ``repeats``. Without a KITTI source,
:func:`bench_convert_synthetic` times a synthetic raw drive written to a temporary folder.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
import shutil
import tempfile
import time

from xirvio_ros.bag.kitti2bag import BagOptions, convert, read_image
from xirvio_ros.core.options import REPEATS
from xirvio_ros.kitti.sources import KittiSource, open_source, select_frames
from xirvio_ros.synth.sequence import SynthConfig, synthesize


@dataclass(frozen=True)
class ConvertBench:
    """Measured rates in frames per second; ``source`` describes a synthetic source."""

    frames: int
    size_hw: tuple[int, int]
    decode_fps: float
    convert_fps: dict[str, float]
    source: str | None = None

    def lines(self) -> list[str]:
        """Return the report, one storage per line (after the source's, if described)."""
        h, w = self.size_hw
        out = [] if self.source is None else [f'source: {self.source}']
        out.append(f'bench convert: {self.frames} frames at {h}x{w}')
        out.append(f'  decode only (the floor): {self.decode_fps:7.1f} frames/s')
        for name, fps in self.convert_fps.items():
            ratio = fps / self.decode_fps
            out.append(f'  convert {name:<13}   {fps:7.1f} frames/s  ratio {ratio:.2f}')
        return out


def _decode_seconds(source: KittiSource, repeats: int) -> float:
    best = float('inf')
    for _ in range(repeats):
        began = time.perf_counter()
        for path in source.frames.paths:
            read_image(path, source.frames.channels)
        best = min(best, time.perf_counter() - began)
    return best


def _convert_seconds(
    source: KittiSource, options: BagOptions, folder: Path, repeats: int
) -> float:
    best = float('inf')
    for i in range(repeats):
        out = folder / f'bag{i}'
        began = time.perf_counter()
        convert(source, out, options, progress=False)
        best = min(best, time.perf_counter() - began)
        shutil.rmtree(out)
    return best


def bench_convert(source_path: Path, repeats: int = 3) -> ConvertBench:
    """
    Time decoding and converting (mcap, sqlite3, mcap + zstd) the source at ``source_path``.

    Raises
    ------
    XirvioError
        When ``repeats`` is outside :data:`xirvio_ros.core.options.REPEATS`, or the source cannot
        be opened.

    """
    REPEATS.check(repeats, 'repeats')
    source = select_frames(open_source(source_path), None, None)
    for path in source.frames.paths:
        path.read_bytes()
    first = read_image(source.frames.paths[0], source.frames.channels)
    frames = source.frames.t_ns.size
    decode_s = _decode_seconds(source, repeats)
    variants = {
        'mcap': BagOptions(),
        'sqlite3': BagOptions(storage='sqlite3'),
        'mcap + zstd': BagOptions(compress=True),
    }
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        _convert_seconds(select_frames(source, 0, 3), BagOptions(), folder, 1)
        rates = {
            name: frames / _convert_seconds(source, options, folder, repeats)
            for name, options in variants.items()
        }
    return ConvertBench(frames, (first.shape[0], first.shape[1]), frames / decode_s, rates)


def bench_convert_synthetic(
    frames: int = 50, size_hw: tuple[int, int] = (256, 512), repeats: int = 3
) -> ConvertBench:
    """
    Synthesise a raw drive of ``frames`` colour frames at ``size_hw`` and time converting it.

    The drive lives in a temporary folder for the measurement only (see :func:`bench_convert`).

    Raises
    ------
    XirvioError
        When ``repeats`` is outside :data:`xirvio_ros.core.options.REPEATS`, or on a drive
        :func:`xirvio_ros.synth.sequence.synthesize` refuses (fewer than 2 frames, a side under
        16 pixels).

    """
    REPEATS.check(repeats, 'repeats')
    height, width = size_hw
    with tempfile.TemporaryDirectory() as tmp:
        cfg = SynthConfig(frames=frames, height=height, width=width, layout='raw')
        synthesize(cfg, Path(tmp) / 'raw', progress=False)
        drive = Path(tmp) / 'raw' / cfg.date / f'{cfg.date}_drive_{cfg.drive}_sync'
        result = bench_convert(drive, repeats)
    source = f'a synthetic raw drive ({frames} colour frames at {height}x{width})'
    return replace(result, source=source)
