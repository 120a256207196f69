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
EuRoC's ``sensor.yaml``, read and checked: :func:`read_camera_yaml`, :func:`read_imu_yaml`.

Each field is checked where it is read (``T_BS`` a rigid transform, the camera model, its
intrinsics, resolution and distortion model) and bad input raises :class:`XirvioError` as one
line naming the file and the line (``PATH:LINE: ...``). The file starts with OpenCV's
``%YAML:1.0``, which is no YAML directive: it is read past, and the rest is read with
ruamel.yaml (a dependency already, through rosbags), which keeps each field's line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.camera import Intrinsics
from xirvio_ros.core.errors import at_line, XirvioError
from xirvio_ros.core.geometry import MAX_TRANSLATION_M, quat_xyzw_from_matrix, rigid_pose
from xirvio_ros.files.text import read_text


Array = NDArray[np.float64]

#: The one distortion model of EuRoC's cameras (written as CameraInfo's ``plumb_bob``).
RADTAN = 'radial-tangential'
#: How far ``T_BS``'s 3x3 part may be from orthonormal (KITTI's calibration files: the same).
ROTATION_TOLERANCE = 1e-3


class SensorYaml:
    """The top-level fields of one ``sensor.yaml``, each with its line, read as checked values."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise XirvioError(f'{self.path}: file not found')
        lines = read_text(self.path).splitlines()
        if lines and lines[0].startswith('%YAML:'):  # OpenCV's header: no YAML directive
            lines[0] = ''
        from ruamel.yaml import YAML, YAMLError

        try:
            data = YAML(typ='rt', pure=True).load('\n'.join(lines))
        except YAMLError as exc:
            mark = getattr(exc, 'problem_mark', None) or getattr(exc, 'context_mark', None)
            problem = getattr(exc, 'problem', None) or 'malformed'
            raise at_line(
                self.path, mark.line + 1 if mark else 1, f'not YAML ({problem})'
            ) from exc
        if not hasattr(data, 'lc') or not isinstance(data, dict):
            raise XirvioError(f'{self.path}: expected a mapping of fields such as T_BS: ...')
        self.data = data

    def line(self, key: str, inside: Any = None) -> int:
        """Return the 1-based line of ``key`` (in the mapping ``inside``, default the top)."""
        where: Any = self.data if inside is None else inside
        try:
            return int(where.lc.key(key)[0]) + 1
        except (AttributeError, KeyError, TypeError):
            return 1

    def _get(self, key: str, what: str) -> Any:
        if key not in self.data:
            raise XirvioError(f'{self.path}: no {key} field; expected {key}: {what}')
        return self.data[key]

    def text(self, key: str, what: str) -> str:
        """Return the text of ``key``."""
        value = self._get(key, what)
        if not isinstance(value, str):
            raise at_line(self.path, self.line(key), f'{key}: expected {what}, got {value!r}')
        return value

    def numbers(self, key: str, count: int, what: str, inside: Any = None) -> list[float]:
        """Return the ``count`` finite numbers of the list ``key``."""
        where = self.data if inside is None else inside
        if key not in where:
            raise XirvioError(f'{self.path}: no {key} field; expected {key}: {what}')
        return _numbers(self.path, self.line(key, inside), key, where[key], count, what)

    def number(self, key: str, what: str, default: float | None = None) -> float:
        """Return the finite positive number ``key`` (``default`` when absent, if given)."""
        if key not in self.data and default is not None:
            return default
        value = self._get(key, what)
        ok = _is_number(value) and math.isfinite(value) and value > 0
        if not ok:
            raise at_line(self.path, self.line(key), f'{key}: expected {what}, got {value!r}')
        return float(value)

    def check_type(self, expected: str) -> None:
        """Refuse a ``sensor_type`` other than ``expected`` (an absent one is fine)."""
        if 'sensor_type' in self.data and self.data['sensor_type'] != expected:
            got = self.data['sensor_type']
            raise at_line(
                self.path,
                self.line('sensor_type'),
                f'sensor_type {got!r}: expected {expected} (is this the right folder?)',
            )

    def t_bs(self) -> Array:
        """Return ``T_BS``, the sensor's pose in the body frame, checked to be rigid."""
        what = '{rows: 4, cols: 4, data: [16 numbers, row-major]}'
        block = self._get('T_BS', what)
        if not isinstance(block, dict):
            raise at_line(self.path, self.line('T_BS'), f'T_BS: expected {what}')
        for key in ('rows', 'cols'):
            if key in block and block[key] != 4:
                line = self.line(key, block)
                raise at_line(self.path, line, f'T_BS {key}: {block[key]!r}; expected 4 (a 4x4)')
        data = self.numbers('data', 16, '16 numbers (a row-major 4x4)', block)
        return _rigid(self.path, self.line('data', block), np.array(data).reshape(4, 4))


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _numbers(path: Path, line: int, key: str, value: Any, count: int, what: str) -> list[float]:
    if not isinstance(value, list) or len(value) != count:
        size = f'{len(value)} entries' if isinstance(value, list) else repr(value)
        raise at_line(path, line, f'{key}: expected {what}, got {size}')
    for i, v in enumerate(value):
        if not _is_number(v) or not math.isfinite(v):
            raise at_line(path, line, f'{key}: entry {i + 1} is {v!r}; expected a finite number')
    return [float(v) for v in value]


def _rigid(path: Path, line: int, pose: Array) -> Array:
    """Return ``pose`` as an exact rigid transform (its rotation through a quaternion)."""
    rot = pose[:3, :3]
    if not np.allclose(pose[3], [0.0, 0.0, 0.0, 1.0], rtol=0.0, atol=1e-9):
        row = ' '.join(f'{v:.6g}' for v in pose[3])
        raise at_line(path, line, f'T_BS: last row {row}; a rigid transform has 0 0 0 1')
    if np.abs(rot).max() > 1 + ROTATION_TOLERANCE or (
        np.abs(rot @ rot.T - np.eye(3)).max() > ROTATION_TOLERANCE or np.linalg.det(rot) < 0
    ):
        raise at_line(
            path,
            line,
            'T_BS: the 3x3 part is not a rotation (expected an orthonormal, right-handed '
            'matrix in the first three rows, row-major)',
        )
    if np.abs(pose[:3, 3]).max() > MAX_TRANSLATION_M:
        raise at_line(path, line, f'T_BS: translation beyond {MAX_TRANSLATION_M:g} m')
    return rigid_pose(pose[:3, 3], quat_xyzw_from_matrix(rot), f'{path}:{line}: T_BS')


def read_camera_yaml(path: str | Path) -> tuple[Intrinsics, Array]:
    """
    Return a camera's intrinsics (radial-tangential distortion) and ``T_BS`` from sensor.yaml.

    Raises
    ------
    XirvioError
        ``PATH:LINE: ...`` on a field that is missing, malformed or not a camera's.

    """
    y = SensorYaml(path)
    y.check_type('camera')
    model = y.text('camera_model', 'pinhole')
    if model != 'pinhole':
        raise at_line(y.path, y.line('camera_model'), f'camera_model {model!r}: expected pinhole')
    fu, fv, cu, cv = y.numbers('intrinsics', 4, '[fu, fv, cu, cv] in pixels')
    width, height = y.numbers('resolution', 2, '[width, height] in pixels')
    if width != int(width) or height != int(height):
        raise at_line(
            y.path, y.line('resolution'), f'resolution {width:g} x {height:g}: expected integers'
        )
    distortion = y.text('distortion_model', RADTAN)
    if distortion != RADTAN:
        raise at_line(
            y.path,
            y.line('distortion_model'),
            f'distortion_model {distortion!r} is not supported: expected {RADTAN} '
            '(written as plumb_bob)',
        )
    coeffs = y.numbers('distortion_coefficients', 4, '[k1, k2, p1, p2]')
    camera = Intrinsics(fu, fv, cu, cv, int(width), int(height), tuple(coeffs))
    camera.check(f'{y.path}:{y.line("intrinsics")}')
    if 'rate_hz' in y.data:
        y.number('rate_hz', 'a rate in Hz above 0')
    return camera, y.t_bs()


def read_imu_yaml(path: str | Path) -> tuple[Array, float, float, float]:
    """
    Return the IMU's ``T_BS``, ``rate_hz`` and gyro and accelerometer noise densities.

    The rate and the densities are 0 when sensor.yaml does not give them.
    """
    y = SensorYaml(path)
    y.check_type('imu')
    positive = 'a number above 0'
    rate = y.number('rate_hz', 'a rate in Hz above 0', default=0.0)
    gyro = y.number('gyroscope_noise_density', positive, default=0.0)
    accel = y.number('accelerometer_noise_density', positive, default=0.0)
    return y.t_bs(), rate, gyro, accel
