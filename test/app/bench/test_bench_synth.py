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


"""``xirvio bench synth``'s measurement: one core, one OpenCV thread, both restored."""

import os

import cv2
import pytest
from xirvio_ros.app.bench.synth import bench_synth, SynthBench
from xirvio_ros.core.errors import XirvioError


def test_bench_synth_times_one_sequence_and_restores_cores_and_threads():
    cores = os.sched_getaffinity(0) if hasattr(os, 'sched_getaffinity') else None
    threads = cv2.getNumThreads()
    result = bench_synth(frames=3, size_hw=(32, 64))
    assert result.frames == 3 and result.size_hw == (32, 64)
    assert result.seconds > 0 and result.fps == pytest.approx(3 / result.seconds)
    assert cv2.getNumThreads() == threads
    if cores is not None:
        assert os.sched_getaffinity(0) == cores
    (line,) = result.lines()
    assert line.startswith('bench synth: 3 frames at 32x64 on one core: ')


def test_bench_synth_report_text():
    result = SynthBench(frames=50, size_hw=(256, 512), seconds=4.0, walls=7)
    assert result.lines() == [
        'bench synth: 50 frames at 256x512 on one core: 12.5 frames/s (world build, render, '
        'PNG write, IMU; 7 walls)'
    ]


def test_bench_synth_refuses_a_bad_size_and_restores_threads():
    threads = cv2.getNumThreads()
    with pytest.raises(XirvioError, match='--size must be at least 16x16'):
        bench_synth(frames=3, size_hw=(8, 64))
    assert cv2.getNumThreads() == threads
