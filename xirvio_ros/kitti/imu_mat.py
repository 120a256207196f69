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
The VSVIO/VIFT ``.mat`` IMU of a KITTI odometry sequence.

A MATLAB 5 file with variable ``imu_data_interp``: float64 ``[N, 6]``, columns
``[ax, ay, az, wx, wy, wz]`` (m/s^2 with gravity, rad/s) in the vehicle frame (x forward, y left,
z up), resampled to exactly 100 Hz on the odometry frames: ``N = (frames - 1) * 10 + 1`` and frame
i is row ``10 * i``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
import scipy.io
from scipy.io.matlab import MatReadError
from xirvio_ros.core.errors import XirvioError


VARIABLE = 'imu_data_interp'
SAMPLES_PER_FRAME = 10


def expected_rows(frames: int) -> int:
    """Rows of a VSVIO IMU for a sequence of ``frames`` images."""
    return (frames - 1) * SAMPLES_PER_FRAME + 1


def row_times_ns(frame_t_ns: NDArray[np.int64], rows: int) -> NDArray[np.int64]:
    """Stamps of ``rows`` .mat rows: row ``10 i + j`` is ``j / 10`` of the way from frame i."""
    k, j = np.divmod(np.arange(rows), SAMPLES_PER_FRAME)
    nxt = np.minimum(k + 1, frame_t_ns.size - 1)
    return frame_t_ns[k] + (frame_t_ns[nxt] - frame_t_ns[k]) * j // SAMPLES_PER_FRAME


def read_vsvio_imu(path: str | Path, frames: int | None = None) -> NDArray[np.float64]:
    """
    Read ``imu_data_interp`` ``[N, 6]``; with ``frames`` also check ``N`` against it.

    Raises
    ------
        XirvioError: on a missing or unreadable file, a missing variable, a wrong shape, infinite
            values or a partly NaN row (row named), or a row count that does not match the
            frames.

    """
    p = Path(path)
    if not p.is_file():
        raise XirvioError(f'{p}: IMU .mat file not found')
    try:
        content = scipy.io.loadmat(p)
    except (ValueError, OSError, TypeError, IndexError, NotImplementedError, MatReadError) as exc:
        raise XirvioError(f'{p}: not a readable MATLAB file ({exc})') from exc
    if VARIABLE not in content:
        found = ', '.join(k for k in content if not k.startswith('__')) or 'none'
        raise XirvioError(f'{p}: variable {VARIABLE!r} not found (variables: {found})')
    value = content[VARIABLE]
    kind = getattr(value, 'dtype', np.dtype(object)).kind
    if kind not in 'iuf':  # a string (U), a cell or struct (O), complex, logical...
        what = {'U': 'text', 'S': 'text', 'O': 'a cell', 'V': 'a struct', 'c': 'complex numbers'}
        raise XirvioError(
            f'{p}: {VARIABLE} holds {what.get(kind, repr(str(value.dtype)))}, expected real '
            'numbers (float64 [N, 6]: ax, ay, az, wx, wy, wz)'
        )
    imu = np.asarray(value, dtype=np.float64)
    if imu.ndim != 2 or imu.shape[1] != 6:
        raise XirvioError(f'{p}: {VARIABLE} has shape {imu.shape}, expected (N, 6)')
    _check_values(p, imu)
    if frames is not None and imu.shape[0] != expected_rows(frames):
        raise XirvioError(
            f'{p}: {imu.shape[0]} IMU rows for {frames} frames; expected '
            f'(frames - 1) * 10 + 1 = {expected_rows(frames)}'
        )
    return imu


def _check_values(path: Path, imu: NDArray[np.float64]) -> None:
    """Refuse infinite values, and rows that are NaN in some columns only (a damaged file)."""
    nan = np.isnan(imu)
    bad = np.isinf(imu).any(axis=1) | (nan.any(axis=1) & ~nan.all(axis=1))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise XirvioError(
            f'{path}: row {row + 1} of {VARIABLE} is {imu[row].tolist()}; values must be finite '
            '(a dropped sample is a row of six NaN)'
        )


def write_vsvio_imu(path: str | Path, imu: NDArray[np.float64]) -> None:
    """Write ``[N, 6]`` as ``imu_data_interp`` (inverse of :func:`read_vsvio_imu`)."""
    scipy.io.savemat(Path(path), {VARIABLE: np.asarray(imu, dtype=np.float64)})
