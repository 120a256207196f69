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
KITTI timestamps as integer nanoseconds.

Raw-layout ``timestamps.txt`` lines look like ``2011-09-26 13:02:25.967790592`` (UTC, 9 decimals);
odometry ``times.txt`` lines are seconds from the sequence start such as ``1.036765e-01``. Both are
parsed exactly (no float rounding) into ``int`` nanoseconds.
"""

from __future__ import annotations

import calendar
from decimal import Decimal, InvalidOperation
from pathlib import Path
import re
import time

from xirvio_ros.core.errors import at_line, XirvioError
from xirvio_ros.files.text import read_text


#: The last second a ROS 2 stamp can hold (``builtin_interfaces/Time.sec`` is an int32).
ROS_MAX_S = 2**31 - 1
_STAMP = re.compile(r'^(\d{4})-(\d{2})-(\d{2}) (\d{2}):(\d{2}):(\d{2})(?:\.(\d{1,9}))?$')


def parse_utc_stamp(text: str) -> int:
    """
    Parse ``YYYY-MM-DD HH:MM:SS[.fffffffff]`` (UTC) into nanoseconds since the epoch.

    Raises
    ------
        XirvioError: if the text does not have that form, or lies outside the range of a ROS 2
            stamp (1970-01-01 00:00:00 to 2038-01-19 03:14:07 UTC).

    """
    match = _STAMP.match(text.strip())
    if match is None:
        raise XirvioError(
            f"expected a stamp like '2011-09-26 13:02:25.967790592', got {text.strip()!r}"
        )
    year, month, day, hour, minute, sec = (int(g) for g in match.groups()[:6])
    frac = (match.group(7) or '').ljust(9, '0')
    try:
        seconds = calendar.timegm((year, month, day, hour, minute, sec, 0, 0, 0))
        time.gmtime(seconds)
    except (ValueError, OverflowError) as exc:
        raise XirvioError(f'stamp {text.strip()!r} is not a valid date: {exc}') from exc
    if not (1 <= month <= 12 and 1 <= day <= 31 and hour < 24 and minute < 60 and sec < 61):
        raise XirvioError(f'stamp {text.strip()!r} is not a valid date and time')
    if day > calendar.monthrange(year, month)[1]:  # timegm would roll 02-30 over to 03-02
        raise XirvioError(
            f'stamp {text.strip()!r} is not a valid date: {year:04d}-{month:02d} has '
            f'{calendar.monthrange(year, month)[1]} days'
        )
    if not 0 <= seconds <= ROS_MAX_S:
        raise XirvioError(
            f'stamp {text.strip()!r} is outside 1970-01-01 00:00:00 .. 2038-01-19 03:14:07 UTC, '
            'the range of a ROS 2 stamp (int32 seconds)'
        )
    return seconds * 1_000_000_000 + int(frac)


#: Start time given to odometry-layout sequences, whose ``times.txt`` is relative, when nothing
#: better is known (the synthetic writer and ``kitti2bag`` agree on it).
DEFAULT_START_NS = parse_utc_stamp('2011-09-26 12:00:00')


def format_utc_stamp(t_ns: int) -> str:
    """Format nanoseconds since the epoch as KITTI's ``YYYY-MM-DD HH:MM:SS.fffffffff`` (UTC)."""
    seconds, frac = divmod(int(t_ns), 1_000_000_000)
    return time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(seconds)) + f'.{frac:09d}'


def parse_seconds_ns(text: str) -> int:
    """Parse a decimal number of seconds (``1.036765e-01``) exactly into integer nanoseconds."""
    try:
        value = Decimal(text.strip())
    except InvalidOperation as exc:
        raise XirvioError(f'expected a number of seconds, got {text.strip()!r}') from exc
    if not value.is_finite():
        raise XirvioError(f'expected a finite number of seconds, got {text.strip()!r}')
    if not -ROS_MAX_S <= value <= ROS_MAX_S:
        raise XirvioError(f'{text.strip()} seconds is beyond the range of a ROS 2 stamp')
    return int((value * 1_000_000_000).to_integral_value())


def _read_lines(path: Path) -> list[str]:
    if not path.is_file():
        raise XirvioError(f'{path}: file not found')
    lines = read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


def _check_increasing(path: Path, stamps: list[int]) -> None:
    for i in range(1, len(stamps)):
        if stamps[i] <= stamps[i - 1]:
            raise at_line(
                path,
                i + 1,
                f'stamp does not increase (previous line is {stamps[i - 1]} ns, '
                f'this one {stamps[i]} ns); timestamps must be strictly increasing',
            )


def read_utc_stamps(path: str | Path, *, strict_order: bool = True) -> list[int]:
    """
    Read a raw-layout ``timestamps.txt`` into nanoseconds (one per line).

    Parameters
    ----------
    path
        The file.
    strict_order
        Require strictly increasing stamps.

    Raises
    ------
        XirvioError: on a missing file, a malformed line (file and line named) or a stamp that goes
            backwards.

    """
    p = Path(path)
    stamps = []
    for i, line in enumerate(_read_lines(p)):
        try:
            stamps.append(parse_utc_stamp(line))
        except XirvioError as exc:
            raise at_line(p, i + 1, str(exc)) from exc
    if not stamps:
        raise XirvioError(f'{p}: no timestamps in the file')
    if strict_order:
        _check_increasing(p, stamps)
    return stamps


def write_utc_stamps(path: str | Path, stamps_ns: list[int]) -> None:
    """Write a raw-layout ``timestamps.txt`` (inverse of :func:`read_utc_stamps`)."""
    Path(path).write_text(''.join(format_utc_stamp(t) + '\n' for t in stamps_ns))


def read_times_ns(path: str | Path) -> list[int]:
    """Read an odometry ``times.txt`` (seconds from the start) into nanoseconds."""
    p = Path(path)
    stamps = []
    for i, line in enumerate(_read_lines(p)):
        try:
            stamps.append(parse_seconds_ns(line))
        except XirvioError as exc:
            raise at_line(p, i + 1, str(exc)) from exc
    if not stamps:
        raise XirvioError(f'{p}: no times in the file')
    _check_increasing(p, stamps)
    return stamps


def write_times_ns(path: str | Path, stamps_ns: list[int]) -> None:
    """Write an odometry ``times.txt``; exact to the nanosecond (9 decimals, not KITTI's %e)."""
    Path(path).write_text(
        ''.join(f'{t // 1_000_000_000}.{t % 1_000_000_000:09d}\n' for t in stamps_ns)
    )
