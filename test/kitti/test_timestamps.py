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

import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti import timestamps as ts


def test_utc_stamp_exact_to_the_nanosecond():
    t = ts.parse_utc_stamp('2011-09-26 13:02:25.967790592')
    assert t == 1317042145 * 10**9 + 967790592
    assert ts.format_utc_stamp(t) == '2011-09-26 13:02:25.967790592'
    assert ts.parse_utc_stamp('2011-09-26 13:02:25.5') == 1317042145 * 10**9 + 500_000_000


def test_seconds_parse_exactly():
    assert ts.parse_seconds_ns('1.036765e-01') == 103_676_500
    assert ts.parse_seconds_ns('4.540000000e+02') == 454 * 10**9


@pytest.mark.parametrize(
    'bad', ['2011-09-26', '2011-13-26 13:02:25.1', 'yesterday', '2011-09-26 25:00:00']
)
def test_bad_stamp_is_a_clear_error(bad):
    with pytest.raises(XirvioError, match='stamp'):
        ts.parse_utc_stamp(bad)


def test_round_trip_files(tmp_path):
    stamps = [1317042145967790592, 1317042146070920448, 1317042146174361088]
    ts.write_utc_stamps(tmp_path / 'timestamps.txt', stamps)
    assert ts.read_utc_stamps(tmp_path / 'timestamps.txt') == stamps
    rel = [0, 103_676_500, 207_353_001]
    ts.write_times_ns(tmp_path / 'times.txt', rel)
    assert ts.read_times_ns(tmp_path / 'times.txt') == rel


def test_backward_stamp_names_file_and_line(tmp_path):
    path = tmp_path / 'timestamps.txt'
    path.write_text('2011-09-26 13:02:25.1\n2011-09-26 13:02:25.3\n2011-09-26 13:02:25.2\n')
    with pytest.raises(XirvioError, match=r'timestamps.txt:3: stamp does not increase'):
        ts.read_utc_stamps(path)


def test_malformed_line_names_file_and_line(tmp_path):
    path = tmp_path / 'times.txt'
    path.write_text('0.0\n0.1\nabc\n')
    with pytest.raises(XirvioError, match=r'times.txt:3: expected a number of seconds'):
        ts.read_times_ns(path)


def test_a_day_the_month_lacks_is_refused_not_rolled_over():
    # 2011-02-30 was taken as 2011-03-02 (calendar.timegm rolls over).
    with pytest.raises(XirvioError, match='2011-02 has 28 days'):
        ts.parse_utc_stamp('2011-02-30 10:00:00')
    assert ts.parse_utc_stamp('2012-02-29 00:00:00') == 1330473600 * 10**9  # a leap day
