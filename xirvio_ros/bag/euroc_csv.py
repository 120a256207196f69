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
EuRoC's ``data.csv`` files and TUM trajectories, read and checked.

Every line is checked where it is read: its number of fields, an integer nanosecond stamp
(strictly increasing, within a ROS 2 stamp's range), finite numbers, unit quaternions (the one
rule of :func:`~xirvio_ros.core.geometry.rigid_pose`); bad input raises :class:`XirvioError` as
one line naming the file and the line (``PATH:LINE: ...``). Blank lines and ``#`` comments
(EuRoC's header line) are skipped.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import math
from pathlib import Path
import re

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import at_line, XirvioError
from xirvio_ros.core.geometry import rigid_pose
from xirvio_ros.files.text import read_text
from xirvio_ros.kitti.timestamps import parse_seconds_ns, ROS_MAX_S


Array = NDArray[np.float64]

#: The last stamp a ROS 2 ``builtin_interfaces/Time`` holds (int32 seconds) [ns].
LAST_STAMP_NS = (ROS_MAX_S + 1) * 1_000_000_000 - 1
_STAMP = re.compile(r'^\d{1,19}$')


@dataclass(frozen=True)
class EurocTruth:
    """``t_world_body[k]`` at ``t_ns[k]``: the body (IMU) pose in the world (from ``origin``)."""

    t_ns: NDArray[np.int64]
    t_world_body: Array
    origin: Path


def _rows(
    path: Path, fields: int, layout: str, sep: str | None
) -> Iterator[tuple[int, list[str]]]:
    """Yield ``(line number, fields)`` of every line that is not blank or a ``#`` comment."""
    if not path.is_file():
        raise XirvioError(f'{path}: file not found')
    for i, raw in enumerate(read_text(path).splitlines()):
        line = raw.strip()
        if not line or line.startswith('#'):
            continue
        parts = [p.strip() for p in line.split(sep)]
        if len(parts) != fields:
            raise at_line(path, i + 1, f'expected {fields} fields ({layout}), got {len(parts)}')
        yield i + 1, parts


def _stamp(path: Path, line: int, text: str) -> int:
    """Return the integer nanoseconds ``text``, within a ROS 2 stamp's range."""
    if not _STAMP.match(text):
        raise at_line(path, line, f'timestamp {text!r}: expected integer nanoseconds (>= 0)')
    return _in_range(path, line, int(text))


def _in_range(path: Path, line: int, t_ns: int) -> int:
    if not 0 <= t_ns <= LAST_STAMP_NS:
        raise at_line(
            path,
            line,
            f'timestamp {t_ns} ns lies outside 1970-01-01 .. 2038-01-19 03:14:07 UTC, the range '
            'of a ROS 2 stamp (int32 seconds)',
        )
    return t_ns


def _floats(path: Path, line: int, texts: list[str], names: tuple[str, ...]) -> list[float]:
    """Return ``texts`` as finite numbers; a bad one is named by its column."""
    out = []
    for text, name in zip(texts, names, strict=True):
        try:
            value = float(text)
        except ValueError:
            raise at_line(path, line, f'{name} {text!r} is not a number') from None
        if not math.isfinite(value):
            raise at_line(path, line, f'{name} is {text}; expected a finite number')
        out.append(value)
    return out


def _increasing(path: Path, stamps: list[tuple[int, int]]) -> NDArray[np.int64]:
    """Return the stamps (``(line, t_ns)`` pairs) if they increase strictly."""
    for (line0, t0), (line1, t1) in zip(stamps, stamps[1:], strict=False):
        if t1 <= t0:
            raise at_line(
                path,
                line1,
                f'timestamp {t1} ns does not increase (line {line0} has {t0} ns); stamps must '
                'be strictly increasing',
            )
    if not stamps:
        raise XirvioError(f'{path}: no data lines')
    return np.array([t for _, t in stamps], dtype=np.int64)


def read_camera_csv(path: str | Path, images: str | Path) -> tuple[NDArray[np.int64], list[Path]]:
    """Return the stamps and image files of a camera's ``data.csv`` (images in ``images``)."""
    p, folder = Path(path), Path(images)
    stamps, paths = [], []
    for line, (stamp, name) in _rows(p, 2, 'timestamp [ns], filename', ','):
        stamps.append((line, _stamp(p, line, stamp)))
        if not name or '/' in name or name in ('.', '..'):
            raise at_line(p, line, f'filename {name!r}: expected a file name in {folder}')
        if not (folder / name).is_file():
            raise at_line(p, line, f'{name}: no such image in {folder}')
        paths.append(folder / name)
    return _increasing(p, stamps), paths


IMU_FIELDS = ('w_RS_S_x', 'w_RS_S_y', 'w_RS_S_z', 'a_RS_S_x', 'a_RS_S_y', 'a_RS_S_z')


def read_imu_csv(path: str | Path) -> tuple[NDArray[np.int64], Array]:
    """Return the stamps and ``[M, 6]`` ``[ax, ay, az, wx, wy, wz]`` of ``imu0/data.csv``."""
    p = Path(path)
    stamps, rows = [], []
    layout = 'timestamp [ns], gyro x y z [rad/s], accelerometer x y z [m/s^2]'
    for line, parts in _rows(p, 7, layout, ','):
        stamps.append((line, _stamp(p, line, parts[0])))
        gyro_accel = _floats(p, line, parts[1:], IMU_FIELDS)
        rows.append(gyro_accel[3:] + gyro_accel[:3])
    t_ns = _increasing(p, stamps)
    return t_ns, np.array(rows, dtype=np.float64).reshape(-1, 6)


TRUTH_FIELDS = (
    'p_RS_R_x', 'p_RS_R_y', 'p_RS_R_z', 'q_RS_w', 'q_RS_x', 'q_RS_y', 'q_RS_z',
    'v_RS_R_x', 'v_RS_R_y', 'v_RS_R_z', 'b_w_RS_S_x', 'b_w_RS_S_y', 'b_w_RS_S_z',
    'b_a_RS_S_x', 'b_a_RS_S_y', 'b_a_RS_S_z',
)  # fmt: skip
TUM_FIELDS = ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw')


def read_truth_csv(path: str | Path) -> EurocTruth:
    """Read ``state_groundtruth_estimate0/data.csv``: the body's pose in the world."""
    p = Path(path)
    stamps, poses = [], []
    layout = 'timestamp [ns], p x y z, q w x y z, v x y z, gyro bias x y z, accel bias x y z'
    for line, parts in _rows(p, 17, layout, ','):
        stamps.append((line, _stamp(p, line, parts[0])))
        v = _floats(p, line, parts[1:], TRUTH_FIELDS)
        poses.append(rigid_pose(v[0:3], [v[4], v[5], v[6], v[3]], f'{p}:{line}'))
    return EurocTruth(_increasing(p, stamps), np.array(poses).reshape(-1, 4, 4), p)


def read_tum(path: str | Path) -> EurocTruth:
    """Read a TUM trajectory (``t x y z qx qy qz qw``, t in seconds): the body in the world."""
    p = Path(path)
    stamps, poses = [], []
    for line, parts in _rows(p, 8, 't [s] x y z qx qy qz qw, separated by spaces', None):
        try:
            t_ns = parse_seconds_ns(parts[0])
        except XirvioError as exc:
            raise at_line(p, line, f'timestamp: {exc}') from None
        stamps.append((line, _in_range(p, line, t_ns)))
        v = _floats(p, line, parts[1:], TUM_FIELDS)
        poses.append(rigid_pose(v[0:3], v[3:7], f'{p}:{line}'))
    return EurocTruth(_increasing(p, stamps), np.array(poses).reshape(-1, 4, 4), p)


def read_truth(path: str | Path) -> EurocTruth:
    """Read ground truth: EuRoC's ``data.csv`` when its first data line has commas, else TUM."""
    p = Path(path)
    if not p.is_file():
        raise XirvioError(f'{p}: ground-truth file not found')
    for raw in read_text(p).splitlines():
        line = raw.strip()
        if line and not line.startswith('#'):
            return read_truth_csv(p) if ',' in line else read_tum(p)
    raise XirvioError(f'{p}: no data lines (expected EuRoC data.csv or TUM poses)')
