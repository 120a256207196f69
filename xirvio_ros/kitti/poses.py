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
KITTI pose files, in both formats.

A line holds either 12 numbers (a row-major 3x4 pose, one line per frame) or a frame index followed
by 12 numbers (results that skip frames). Poses are ``T_w_cam``: the camera (x right, y down,
z forward) in the first camera's frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import at_line, XirvioError
from xirvio_ros.core.geometry import kitti_row_from_matrix, matrix_from_kitti_row
from xirvio_ros.files.text import read_text


@dataclass(frozen=True)
class PoseFile:
    """
    Poses read from one KITTI pose file.

    Attributes
    ----------
        frame_index: ``[N]`` int64 frame numbers (0..N-1 for the 12-number format).
        poses_w_cam: ``[N, 4, 4]`` camera poses in the world (first camera) frame.
        indexed: True when the file used the "index + 12 numbers" format.

    """

    frame_index: NDArray[np.int64]
    poses_w_cam: NDArray[np.float64]
    indexed: bool


#: The largest frame index a pose file may hold (a KITTI drive has a few thousand frames).
MAX_FRAME_INDEX = 10**9


def _frame_index(path: Path, line_no: int, text: str, value: float) -> int:
    """Return the frame index ``value`` (field ``text``) if it is a whole number in range."""
    if not np.isfinite(value) or value != int(value) or not 0 <= value <= MAX_FRAME_INDEX:
        raise at_line(
            path,
            line_no,
            f'frame index {text!r}: expected a whole number from 0 to {MAX_FRAME_INDEX} '
            'before the 12 pose numbers',
        )
    return int(value)


def _parse_pose_line(path: Path, line_no: int, line: str) -> tuple[int | None, list[float]]:
    fields = line.split()
    try:
        values = [float(f) for f in fields]
    except ValueError as exc:
        raise at_line(
            path, line_no, f'expected 12 numbers (or an index and 12), got {line.strip()!r}'
        ) from exc
    if len(values) == 12:
        return None, values
    if len(values) == 13:
        return _frame_index(path, line_no, fields[0], values[0]), values[1:]
    raise at_line(
        path, line_no, f'expected 12 numbers (or a frame index and 12), got {len(values)} numbers'
    )


#: The largest translation [m] a pose may hold on an axis (as for transforms: 1000 km).
MAX_TRANSLATION_M = 1e6
#: How far an entry of the 3x3 part may exceed 1 (a rotation's entries lie in [-1, 1]).
ROTATION_TOLERANCE = 1e-2


def _check_pose(path: Path, line_no: int, pose: NDArray[np.float64]) -> None:
    """Refuse a pose that is not finite, moves beyond 1e6 m, or whose 3x3 is no rotation."""
    if not np.all(np.isfinite(pose)):
        raise at_line(path, line_no, 'pose has NaN or infinite values')
    offset = np.abs(pose[:3, 3])
    if offset.max() > MAX_TRANSLATION_M:
        raise at_line(
            path,
            line_no,
            f'translation {pose[0, 3]:.6g} {pose[1, 3]:.6g} {pose[2, 3]:.6g} is beyond '
            f'{MAX_TRANSLATION_M:g} m on an axis; expected metres (numbers 4, 8 and 12)',
        )
    rot = pose[:3, :3]
    # Checked before any product: entries beyond [-1, 1] are no rotation, and 1e200 squared
    # would overflow into a numpy warning.
    if np.abs(rot).max() > 1 + ROTATION_TOLERANCE or (
        np.abs(rot @ rot.T - np.eye(3)).max() > ROTATION_TOLERANCE or np.linalg.det(rot) < 0
    ):
        raise at_line(
            path,
            line_no,
            'the 3x3 part is not a rotation (expected an orthonormal, right-handed '
            'matrix in the first nine numbers of the row-major 3x4 pose)',
        )


def read_poses(path: str | Path) -> PoseFile:
    """
    Read a KITTI pose file in either format.

    Raises
    ------
        XirvioError: on a missing or empty file (or a folder), a line of the wrong length,
            mixed formats, a translation beyond 1e6 m, a matrix that is not a rotation, or
            frame indices that do not increase.

    """
    p = Path(path)
    if p.is_dir():
        raise XirvioError(f'{p}: a folder, not a pose file (expected KITTI poses, a line a frame)')
    if p.exists() and not p.is_file():
        raise XirvioError(f'{p}: not a regular file (a pipe, device or socket); expected poses')
    if not p.is_file():
        raise XirvioError(f'{p}: pose file not found')
    indices: list[int] = []
    rows: list[list[float]] = []
    indexed: bool | None = None
    for line_no, line in enumerate(read_text(p).splitlines(), start=1):
        if not line.strip():
            continue
        index, values = _parse_pose_line(p, line_no, line)
        if indexed is None:
            indexed = index is not None
        elif indexed != (index is not None):
            raise at_line(p, line_no, "mixes the 12-number and the 'index + 12 numbers' formats")
        idx = index if index is not None else len(rows)
        if indices and idx <= indices[-1]:
            raise at_line(
                p, line_no, f'frame index {idx} does not increase (previous {indices[-1]})'
            )
        pose = matrix_from_kitti_row(np.array(values))
        _check_pose(p, line_no, pose)
        indices.append(idx)
        rows.append(values)
    if not rows:
        raise XirvioError(f'{p}: no poses in the file')
    return PoseFile(
        np.array(indices, dtype=np.int64), matrix_from_kitti_row(np.array(rows)), bool(indexed)
    )


def write_poses(
    path: str | Path,
    poses_w_cam: NDArray[np.float64],
    frame_index: NDArray[np.int64] | None = None,
) -> None:
    """Write poses ``[N, 4, 4]``; with ``frame_index`` in the "index + 12 numbers" format."""
    rows = kitti_row_from_matrix(poses_w_cam)
    lines = []
    for i, row in enumerate(rows):
        text = ' '.join(f'{v:.9e}' for v in row)
        lines.append(f'{int(frame_index[i])} {text}' if frame_index is not None else text)
    Path(path).write_text('\n'.join(lines) + '\n')
