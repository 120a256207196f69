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
OXTS RT3003 packets of a KITTI raw drive, synced (10 Hz) or extract (100 Hz).

A drive's ``oxts/`` holds ``data/*.txt``, ``timestamps.txt`` and ``dataformat.txt``.

Each packet has the 30 fields of :data:`OXTS_FIELDS`, in that order, with the units given there.
Body axes are x forward, y left, z up; accelerations include gravity (specific force).
KITTI's own ``dataformat.txt`` labels the z acceleration ``ay`` a second time; the reader accepts
that known typo.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import at_line, XirvioError
from xirvio_ros.core.geometry import make_pose, matrix_from_euler_zyx
from xirvio_ros.files.text import read_text
from xirvio_ros.kitti.timestamps import read_utc_stamps, write_utc_stamps


#: The 30 OXTS fields in file order, with their units and meaning.
OXTS_FIELDS: tuple[tuple[str, str, str], ...] = (
    ('lat', 'deg', 'latitude of the oxts-unit'),
    ('lon', 'deg', 'longitude of the oxts-unit'),
    ('alt', 'm', 'altitude of the oxts-unit'),
    ('roll', 'rad', 'roll angle, 0 = level, positive = left side up'),
    ('pitch', 'rad', 'pitch angle, 0 = level, positive = front down'),
    ('yaw', 'rad', 'heading, 0 = east, positive = counter clockwise'),
    ('vn', 'm/s', 'velocity towards north'),
    ('ve', 'm/s', 'velocity towards east'),
    ('vf', 'm/s', 'forward velocity, parallel to earth-surface'),
    ('vl', 'm/s', 'leftward velocity, parallel to earth-surface'),
    ('vu', 'm/s', 'upward velocity, perpendicular to earth-surface'),
    ('ax', 'm/s^2', 'acceleration in x, vehicle front'),
    ('ay', 'm/s^2', 'acceleration in y, vehicle left'),
    ('az', 'm/s^2', 'acceleration in z, vehicle top'),
    ('af', 'm/s^2', 'forward acceleration'),
    ('al', 'm/s^2', 'leftward acceleration'),
    ('au', 'm/s^2', 'upward acceleration'),
    ('wx', 'rad/s', 'angular rate around x'),
    ('wy', 'rad/s', 'angular rate around y'),
    ('wz', 'rad/s', 'angular rate around z'),
    ('wf', 'rad/s', 'angular rate around forward axis'),
    ('wl', 'rad/s', 'angular rate around leftward axis'),
    ('wu', 'rad/s', 'angular rate around upward axis'),
    ('pos_accuracy', 'm', 'position accuracy, north/east'),
    ('vel_accuracy', 'm/s', 'velocity accuracy, north/east'),
    ('navstat', '-', 'navigation status'),
    ('numsats', '-', 'number of satellites tracked by the primary GPS receiver'),
    ('posmode', '-', 'position mode of the primary GPS receiver'),
    ('velmode', '-', 'velocity mode of the primary GPS receiver'),
    ('orimode', '-', 'orientation mode of the primary GPS receiver'),
)
FIELD_NAMES: tuple[str, ...] = tuple(f[0] for f in OXTS_FIELDS)
FIELD_INDEX: dict[str, int] = {name: i for i, name in enumerate(FIELD_NAMES)}
_KNOWN_TYPOS = {13: 'ay'}


@dataclass(frozen=True)
class OxtsData:
    """
    OXTS packets of one drive.

    Attributes
    ----------
        t_ns: ``[N]`` int64 UTC stamps in nanoseconds.
        values: ``[N, 30]`` float64, columns as :data:`OXTS_FIELDS`.

    """

    t_ns: NDArray[np.int64]
    values: NDArray[np.float64]

    def field(self, name: str) -> NDArray[np.float64]:
        """Column ``name`` (one of :data:`FIELD_NAMES`) as ``[N]``."""
        if name not in FIELD_INDEX:
            raise XirvioError(
                f'unknown OXTS field {name!r}; expected one of {", ".join(FIELD_NAMES)}'
            )
        return self.values[:, FIELD_INDEX[name]]

    def imu_samples(self) -> NDArray[np.float64]:
        """``[N, 6]`` IMU samples ``[ax, ay, az, wx, wy, wz]`` (m/s^2 with gravity, rad/s)."""
        return self.values[:, [FIELD_INDEX[n] for n in ('ax', 'ay', 'az', 'wx', 'wy', 'wz')]]


def check_dataformat(path: str | Path) -> None:
    """
    Check that ``dataformat.txt`` lists the 30 OXTS fields in order.

    Raises
    ------
        XirvioError: naming the line whose field differs from the expected one.

    """
    p = Path(path)
    if not p.is_file():
        raise XirvioError(f'{p}: file not found (expected the OXTS dataformat.txt)')
    names = [line.split(':')[0].strip() for line in read_text(p).splitlines() if line.strip()]
    if len(names) != len(FIELD_NAMES):
        raise XirvioError(f'{p}: expected {len(FIELD_NAMES)} OXTS fields, found {len(names)}')
    for i, name in enumerate(names):
        if name != FIELD_NAMES[i] and _KNOWN_TYPOS.get(i) != name:
            raise at_line(p, i + 1, f'expected field {FIELD_NAMES[i]!r}, got {name!r}')


def _read_packet(path: Path) -> NDArray[np.float64]:
    lines = [ln for ln in read_text(path).splitlines() if ln.strip()]
    if len(lines) != 1:
        raise XirvioError(f'{path}: expected one line of 30 numbers, found {len(lines)} lines')
    try:
        values = np.array([float(v) for v in lines[0].split()], dtype=np.float64)
    except ValueError as exc:
        raise at_line(path, 1, f'expected 30 numbers, got a non-number ({exc})') from exc
    if values.size != len(FIELD_NAMES):
        raise at_line(path, 1, f'expected {len(FIELD_NAMES)} numbers, got {values.size}')
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise at_line(
            path, 1, f'field {i + 1} ({FIELD_NAMES[i]}) is {values[i]}; OXTS values must be finite'
        )
    return values


def read_oxts(folder: str | Path) -> OxtsData:
    """
    Read an ``oxts/`` folder: ``timestamps.txt``, ``dataformat.txt`` and ``data/*.txt``.

    Raises
    ------
        XirvioError: on missing files, a packet count that differs from the stamp count, a
            malformed packet (file named) or stamps that go backwards.

    """
    root = Path(folder)
    if not root.is_dir():
        raise XirvioError(f'{root}: OXTS folder not found')
    stamps = read_utc_stamps(root / 'timestamps.txt')
    check_dataformat(root / 'dataformat.txt')
    files = sorted((root / 'data').glob('*.txt'))
    if len(files) != len(stamps):
        raise XirvioError(
            f'{root}: {len(files)} packets in data/ but {len(stamps)} lines in timestamps.txt; '
            'each packet needs one timestamp'
        )
    values = np.stack([_read_packet(f) for f in files])
    return OxtsData(np.array(stamps, dtype=np.int64), values)


def write_oxts(folder: str | Path, data: OxtsData) -> None:
    """Write an ``oxts/`` folder in KITTI's layout (inverse of :func:`read_oxts`)."""
    root = Path(folder)
    (root / 'data').mkdir(parents=True, exist_ok=True)
    write_utc_stamps(root / 'timestamps.txt', [int(t) for t in data.t_ns])
    fmt = ''.join(f'{name}: {desc} ({unit})\n' for name, unit, desc in OXTS_FIELDS)
    (root / 'dataformat.txt').write_text(fmt)
    int_cols = {FIELD_INDEX[n] for n in ('navstat', 'numsats', 'posmode', 'velmode', 'orimode')}
    for i, row in enumerate(data.values):
        text = ' '.join(
            str(int(v)) if j in int_cols else repr(float(v)) for j, v in enumerate(row)
        )
        (root / 'data' / f'{i:010d}.txt').write_text(text + '\n')


EARTH_RADIUS_M = 6378137.0


def mercator_scale(lat0_deg: float) -> float:
    """Return KITTI's Mercator scale for a drive whose first latitude is ``lat0_deg``."""
    return float(np.cos(np.deg2rad(lat0_deg)))


def latlon_to_mercator(
    lat_deg: NDArray[np.float64], lon_deg: NDArray[np.float64], scale: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mercator metres (east, north) as the KITTI devkit computes them."""
    mx = scale * np.deg2rad(lon_deg) * EARTH_RADIUS_M
    my = scale * EARTH_RADIUS_M * np.log(np.tan(np.deg2rad(90.0 + lat_deg) / 2.0))
    return mx, my


def mercator_to_latlon(
    mx: NDArray[np.float64], my: NDArray[np.float64], scale: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Inverse of :func:`latlon_to_mercator`."""
    lon = np.rad2deg(mx / (scale * EARTH_RADIUS_M))
    lat = np.rad2deg(2.0 * np.arctan(np.exp(my / (scale * EARTH_RADIUS_M)))) - 90.0
    return lat, lon


def oxts_poses_enu(data: OxtsData) -> NDArray[np.float64]:
    """
    ``[N, 4, 4]`` IMU poses in a local east-north-up frame at the first packet (devkit method).

    Position from Mercator-projected lat/lon and altitude; orientation
    ``Rz(yaw) Ry(pitch) Rx(roll)``.
    """
    lat, lon, alt = data.field('lat'), data.field('lon'), data.field('alt')
    scale = mercator_scale(float(lat[0]))
    mx, my = latlon_to_mercator(lat, lon, scale)
    pos = np.stack([mx - mx[0], my - my[0], alt - alt[0]], axis=-1)
    rot = matrix_from_euler_zyx(
        np.stack([data.field('roll'), data.field('pitch'), data.field('yaw')], axis=-1)
    )
    return make_pose(rot, pos)
