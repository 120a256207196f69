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


"""``xirvio bench convert``'s measurement: the report, and a synthetic drive as the source."""

import pytest
from xirvio_ros.app.bench.convert import bench_convert, bench_convert_synthetic, ConvertBench
from xirvio_ros.core.errors import XirvioError


def test_convert_report_text_with_and_without_a_source():
    rates = {'mcap': 50.0, 'sqlite3': 25.0, 'mcap + zstd': 40.0}
    result = ConvertBench(10, (32, 64), 100.0, rates)
    body = [
        'bench convert: 10 frames at 32x64',
        '  decode only (the floor):   100.0 frames/s',
        '  convert mcap               50.0 frames/s  ratio 0.50',
        '  convert sqlite3            25.0 frames/s  ratio 0.25',
        '  convert mcap + zstd        40.0 frames/s  ratio 0.40',
    ]
    assert result.lines() == body
    described = ConvertBench(10, (32, 64), 100.0, rates, source='somewhere')
    assert described.lines() == ['source: somewhere', *body]


def test_bench_convert_synthetic_times_a_temporary_raw_drive():
    result = bench_convert_synthetic(frames=3, size_hw=(32, 64), repeats=1)
    assert result.frames == 3 and result.size_hw == (32, 64)
    assert result.source == 'a synthetic raw drive (3 colour frames at 32x64)'
    assert set(result.convert_fps) == {'mcap', 'sqlite3', 'mcap + zstd'}
    assert result.decode_fps > 0 and all(fps > 0 for fps in result.convert_fps.values())
    lines = result.lines()
    assert lines[:2] == [
        'source: a synthetic raw drive (3 colour frames at 32x64)',
        'bench convert: 3 frames at 32x64',
    ]
    assert len(lines) == 6


@pytest.mark.parametrize('repeats', [0, 101])
def test_bench_convert_refuses_repeats_out_of_range(tmp_path, repeats):
    with pytest.raises(XirvioError, match='repeats must be an integer 1..100'):
        bench_convert_synthetic(frames=3, size_hw=(32, 64), repeats=repeats)
    with pytest.raises(XirvioError, match='repeats must be an integer 1..100'):
        bench_convert(tmp_path, repeats)
