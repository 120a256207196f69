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
Which KITTI raw drive, and which of its frames, each odometry sequence was cut from.

From the KITTI odometry devkit's readme; end frames are inclusive.
"""

from __future__ import annotations

from dataclasses import dataclass

from xirvio_ros.core.errors import XirvioError


@dataclass(frozen=True)
class DriveSpan:
    """Frames ``start..end`` (inclusive) of raw drive ``date/date_drive_NNNN``."""

    date: str
    drive: str
    start: int
    end: int

    @property
    def drive_name(self) -> str:
        """Return the drive folder stem, e.g. ``2011_10_03_drive_0027``."""
        return f'{self.date}_drive_{self.drive}'

    @property
    def frames(self) -> int:
        """Return the number of frames in the span."""
        return self.end - self.start + 1


ODOMETRY_TO_RAW: dict[str, DriveSpan] = {
    '00': DriveSpan('2011_10_03', '0027', 0, 4540),
    '01': DriveSpan('2011_10_03', '0042', 0, 1100),
    '02': DriveSpan('2011_10_03', '0034', 0, 4660),
    '03': DriveSpan('2011_09_26', '0067', 0, 800),
    '04': DriveSpan('2011_09_30', '0016', 0, 270),
    '05': DriveSpan('2011_09_30', '0018', 0, 2760),
    '06': DriveSpan('2011_09_30', '0020', 0, 1100),
    '07': DriveSpan('2011_09_30', '0027', 0, 1100),
    '08': DriveSpan('2011_09_30', '0028', 1100, 5170),
    '09': DriveSpan('2011_09_30', '0033', 0, 1590),
    '10': DriveSpan('2011_09_30', '0034', 0, 1200),
}


def raw_drive_for(sequence: str) -> DriveSpan:
    """Return the raw drive span of odometry sequence ``sequence`` (``"00"``..``"10"``)."""
    key = f'{int(sequence):02d}' if sequence.isdigit() else sequence
    if key not in ODOMETRY_TO_RAW:
        raise XirvioError(f'odometry sequence {sequence!r} has no raw drive; known: 00-10')
    return ODOMETRY_TO_RAW[key]
