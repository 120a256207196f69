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
``xirvio bench synth``: the synthetic world's render-and-write rate on one core.

The process is pinned to one of its cores and OpenCV to one thread while the sequence is built,
rendered and written (world build, render, PNG write, IMU) into a temporary folder; both are
restored afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import tempfile
import time

import cv2
from xirvio_ros.synth.sequence import SynthConfig, synthesize


@dataclass(frozen=True)
class SynthBench:
    """The time one synthetic odometry sequence took on one core."""

    frames: int
    size_hw: tuple[int, int]
    seconds: float
    walls: int

    @property
    def fps(self) -> float:
        """Return the rate in frames per second."""
        return self.frames / self.seconds

    def lines(self) -> list[str]:
        """Return the report (one line)."""
        h, w = self.size_hw
        return [
            f'bench synth: {self.frames} frames at {h}x{w} on one core: '
            f'{self.fps:.1f} frames/s (world build, render, PNG write, IMU; '
            f'{self.walls} walls)'
        ]


def bench_synth(frames: int = 50, size_hw: tuple[int, int] = (256, 512)) -> SynthBench:
    """
    Time synthesising ``frames`` frames of ``size_hw`` on one core with one OpenCV thread.

    Raises
    ------
    XirvioError
        On a configuration :func:`xirvio_ros.synth.sequence.synthesize` refuses (fewer than 2
        frames, a side under 16 pixels).

    """
    pinned = hasattr(os, 'sched_setaffinity')
    cores = os.sched_getaffinity(0) if pinned else set()
    threads = cv2.getNumThreads()
    height, width = size_hw
    try:
        if pinned:
            os.sched_setaffinity(0, {min(cores)})
        cv2.setNumThreads(1)
        with tempfile.TemporaryDirectory() as tmp:
            began = time.perf_counter()
            cfg = SynthConfig(frames=frames, height=height, width=width)
            summary = synthesize(cfg, Path(tmp) / 'seq', progress=False)
            total = time.perf_counter() - began
    finally:
        if pinned:
            os.sched_setaffinity(0, cores)
        cv2.setNumThreads(threads)
    return SynthBench(frames, (height, width), total, summary.walls)
