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
KITTI calibration files: odometry ``calib.txt`` and the raw drive's three ``calib_*.txt``.

All are ``key: numbers`` lines. :func:`read_calib_file` reads any of them into a dict; the typed
readers check that the keys they need are there with the right number of values.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import at_line, XirvioError
from xirvio_ros.core.geometry import make_pose
from xirvio_ros.files.text import read_text


Array = NDArray[np.float64]
_TEXT_KEYS = ('calib_time',)


def read_calib_file(path: str | Path) -> tuple[dict[str, Array], dict[str, int]]:
    """
    Read ``key: v1 v2 ...`` lines.

    Returns
    -------
        The values per key, and the 1-based line of each key (for error messages).

    Raises
    ------
        XirvioError: on a missing file, a line without ``key:`` or a non-numeric value.

    """
    p = Path(path)
    if not p.is_file():
        raise XirvioError(f'{p}: calibration file not found')
    values: dict[str, Array] = {}
    lines: dict[str, int] = {}
    for line_no, line in enumerate(read_text(p).splitlines(), start=1):
        if not line.strip():
            continue
        key, sep, rest = line.partition(':')
        if not sep or not key.strip():
            raise at_line(p, line_no, f"expected 'key: numbers', got {line.strip()!r}")
        key = key.strip()
        if key in _TEXT_KEYS:
            continue
        try:
            values[key] = np.array([float(v) for v in rest.split()], dtype=np.float64)
        except ValueError as exc:
            raise at_line(p, line_no, f'{key}: expected numbers, got {rest.strip()!r}') from exc
        if not np.isfinite(values[key]).all():
            raise at_line(p, line_no, f'{key}: NaN or infinite values; calibration must be finite')
        lines[key] = line_no
    return values, lines


def _take(
    path: Path, values: dict[str, Array], lines: dict[str, int], key: str, count: int
) -> Array:
    if key not in values:
        raise XirvioError(f"{path}: missing '{key}:' ({count} numbers expected)")
    if values[key].size != count:
        raise at_line(path, lines[key], f'{key}: expected {count} numbers, got {values[key].size}')
    return values[key]


@dataclass(frozen=True)
class OdometryCalib:
    """
    Odometry ``calib.txt``: rectified projections and the velodyne-to-camera-0 transform.

    Attributes
    ----------
        projections: ``[4, 3, 4]`` ``P0..P3`` (rectified; P_i = K [I | t_i] relative to camera 0).
        t_cam0_velo: ``[4, 4]`` ``Tr``, or None when the file has none.

    """

    projections: Array
    t_cam0_velo: Array | None


def read_odometry_calib(path: str | Path) -> OdometryCalib:
    """Read an odometry ``calib.txt`` (``P0``..``P3``, optional ``Tr``)."""
    p = Path(path)
    values, lines = read_calib_file(p)
    proj = np.stack([_take(p, values, lines, f'P{i}', 12).reshape(3, 4) for i in range(4)])
    t_velo = None
    if 'Tr' in values:
        t_velo = np.vstack([_take(p, values, lines, 'Tr', 12).reshape(3, 4), [0, 0, 0, 1]])
    return OdometryCalib(proj, t_velo)


def write_odometry_calib(path: str | Path, calib: OdometryCalib) -> None:
    """Write an odometry ``calib.txt`` (inverse of :func:`read_odometry_calib`)."""
    rows = [
        f'P{i}: ' + ' '.join(f'{v:.12e}' for v in calib.projections[i].ravel()) for i in range(4)
    ]
    if calib.t_cam0_velo is not None:
        rows.append('Tr: ' + ' '.join(f'{v:.12e}' for v in calib.t_cam0_velo[:3].ravel()))
    Path(path).write_text('\n'.join(rows) + '\n')


@dataclass(frozen=True)
class CameraCalib:
    """
    One camera of ``calib_cam_to_cam.txt``.

    Attributes
    ----------
        size_wh: Unrectified image size (width, height).
        k: ``[3, 3]`` unrectified intrinsics.
        distortion: ``[5]`` plumb-bob coefficients (k1, k2, p1, p2, k3).
        r_cam_cam0, t_cam_cam0: Rotation ``[3, 3]`` and translation ``[3]`` from camera 0.
        size_rect_wh: Rectified image size (width, height).
        r_rect: ``[3, 3]`` rectifying rotation.
        p_rect: ``[3, 4]`` rectified projection.

    """

    size_wh: tuple[int, int]
    k: Array
    distortion: Array
    r_cam_cam0: Array
    t_cam_cam0: Array
    size_rect_wh: tuple[int, int]
    r_rect: Array
    p_rect: Array


def read_cam_to_cam(path: str | Path) -> list[CameraCalib]:
    """Read a raw drive's ``calib_cam_to_cam.txt`` into four :class:`CameraCalib`."""
    p = Path(path)
    values, lines = read_calib_file(p)
    cams = []
    for i in range(4):

        def take(name: str, count: int, i: int = i) -> Array:
            return _take(p, values, lines, f'{name}_{i:02d}', count)

        size, size_rect = take('S', 2), take('S_rect', 2)
        cams.append(
            CameraCalib(
                size_wh=(int(size[0]), int(size[1])),
                k=take('K', 9).reshape(3, 3),
                distortion=take('D', 5),
                r_cam_cam0=take('R', 9).reshape(3, 3),
                t_cam_cam0=take('T', 3),
                size_rect_wh=(int(size_rect[0]), int(size_rect[1])),
                r_rect=take('R_rect', 9).reshape(3, 3),
                p_rect=take('P_rect', 12).reshape(3, 4),
            )
        )
    return cams


def write_cam_to_cam(path: str | Path, cams: list[CameraCalib]) -> None:
    """Write a ``calib_cam_to_cam.txt`` (inverse of :func:`read_cam_to_cam`)."""

    def fmt(a: Array | tuple[int, int]) -> str:
        return ' '.join(f'{v:.12e}' for v in np.asarray(a, dtype=np.float64).ravel())

    rows = ['calib_time: synthetic', 'corner_dist: 0.000000e+00']
    for i, c in enumerate(cams):
        rows += [
            f'S_{i:02d}: {fmt(c.size_wh)}',
            f'K_{i:02d}: {fmt(c.k)}',
            f'D_{i:02d}: {fmt(c.distortion)}',
            f'R_{i:02d}: {fmt(c.r_cam_cam0)}',
            f'T_{i:02d}: {fmt(c.t_cam_cam0)}',
            f'S_rect_{i:02d}: {fmt(c.size_rect_wh)}',
            f'R_rect_{i:02d}: {fmt(c.r_rect)}',
            f'P_rect_{i:02d}: {fmt(c.p_rect)}',
        ]
    Path(path).write_text('\n'.join(rows) + '\n')


def read_rigid(path: str | Path) -> Array:
    """
    Read ``R:`` (9) and ``T:`` (3) of ``calib_imu_to_velo.txt`` / ``calib_velo_to_cam.txt``.

    Returns
    -------
        ``[4, 4]``: for ``calib_imu_to_velo.txt`` this is ``T_velo_imu``; for
        ``calib_velo_to_cam.txt`` it is ``T_cam0unrect_velo``.

    """
    p = Path(path)
    values, lines = read_calib_file(p)
    rot = _take(p, values, lines, 'R', 9).reshape(3, 3)
    if np.abs(rot @ rot.T - np.eye(3)).max() > 1e-3:
        raise at_line(p, lines['R'], 'R: the nine numbers are not a rotation matrix (row-major)')
    return make_pose(rot, _take(p, values, lines, 'T', 3))


def write_rigid(path: str | Path, pose: Array) -> None:
    """Write ``R:``/``T:`` (inverse of :func:`read_rigid`)."""
    rot = ' '.join(f'{v:.12e}' for v in pose[:3, :3].ravel())
    trans = ' '.join(f'{v:.12e}' for v in pose[:3, 3])
    Path(path).write_text(f'calib_time: synthetic\nR: {rot}\nT: {trans}\n')


def t_rectcam_cam0unrect(cams: list[CameraCalib], camera: int) -> Array:
    """
    ``[4, 4]`` from unrectified camera 0 to rectified camera ``camera`` (devkit chain).

    The rectified cameras share ``R_rect_00``; camera i is displaced along x by
    ``P_rect_0i[0, 3] / P_rect_0i[0, 0]``.
    """
    p_rect = cams[camera].p_rect
    shift = np.eye(4)
    shift[0, 3] = p_rect[0, 3] / p_rect[0, 0]
    rect = np.eye(4)
    rect[:3, :3] = cams[0].r_rect
    return shift @ rect
