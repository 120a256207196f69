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
The EuRoC MAV dataset's ASL layout, read and checked: :func:`open_euroc`.

The layout (Burri et al., IJRR 2016), every path under ``mav0/``:

- ``camN/sensor.yaml``: ``T_BS`` (the camera's pose in the body frame, a row-major 4x4),
  ``resolution`` (width, height), ``camera_model: pinhole``, ``intrinsics`` (fu, fv, cu, cv),
  ``distortion_model: radial-tangential`` and its ``distortion_coefficients`` (k1, k2, p1, p2);
  ``camN/data.csv``: ``timestamp [ns],filename`` a line; the images in ``camN/data/``.
- ``imu0/sensor.yaml``: ``T_BS`` (identity in EuRoC: the IMU is the body frame), ``rate_hz``
  and the noise densities; ``imu0/data.csv``: ``timestamp [ns]``, the gyro ``w_RS_S`` x y z
  [rad/s], the accelerometer ``a_RS_S`` x y z [m/s^2, gravity included], in the IMU frame.
- ``state_groundtruth_estimate0/data.csv`` (optional): ``timestamp [ns]``, the body's position
  ``p_RS_R`` x y z [m] and orientation ``q_RS`` w x y z in the world, its velocity, the gyro and
  accelerometer biases (17 fields). A TUM file (``t x y z qx qy qz qw``, t in seconds,
  separated by spaces) holds the same pose.

Every field is checked where it is read (:mod:`~xirvio_ros.bag.euroc_yaml`,
:mod:`~xirvio_ros.bag.euroc_csv`): bad input raises :class:`XirvioError` as one line naming the
file and the line (``PATH:LINE: ...``), a missing folder or file as one line naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
import re

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.bag.euroc_csv import EurocTruth, read_camera_csv, read_imu_csv, read_truth
from xirvio_ros.bag.euroc_yaml import read_camera_yaml, read_imu_yaml
from xirvio_ros.core.camera import Intrinsics
from xirvio_ros.core.errors import listed, XirvioError


Array = NDArray[np.float64]

#: The folders of the layout.
IMU_FOLDER = 'imu0'
TRUTH_CSV = Path('state_groundtruth_estimate0') / 'data.csv'
_CAMERA = re.compile(r'^cam\d+$')


@dataclass(frozen=True)
class EurocCamera:
    """
    One camera: ``camN/``.

    Attributes
    ----------
        name: ``cam0``, ``cam1``.
        t_ns: ``[N]`` int64 stamps, increasing.
        paths: The ``N`` image files.
        intrinsics: K, the image size and the radial-tangential ``(k1, k2, p1, p2)``.
        t_body_cam: ``[4, 4]`` ``T_BS``: the camera (x right, y down, z forward) in the body.
        sensor_yaml: The file the calibration came from.

    """

    name: str
    t_ns: NDArray[np.int64]
    paths: list[Path]
    intrinsics: Intrinsics
    t_body_cam: Array
    sensor_yaml: Path


@dataclass(frozen=True)
class EurocImu:
    """
    The IMU: ``imu0/``.

    Attributes
    ----------
        t_ns: ``[M]`` int64 stamps, increasing.
        samples: ``[M, 6]`` ``[ax, ay, az, wx, wy, wz]`` (m/s^2 with gravity, rad/s), IMU frame.
        t_body_imu: ``[4, 4]`` ``T_BS``: the IMU in the body frame.
        rate_hz: ``rate_hz`` of sensor.yaml (0: not given).
        gyro_noise: ``gyroscope_noise_density`` [rad/s/sqrt(Hz)] (0: not given).
        accel_noise: ``accelerometer_noise_density`` [m/s^2/sqrt(Hz)] (0: not given).
        origin: The file the samples came from, in words.

    """

    t_ns: NDArray[np.int64]
    samples: Array
    t_body_imu: Array
    rate_hz: float
    gyro_noise: float
    accel_noise: float
    origin: str

    def median_rate_hz(self) -> float:
        """Return the median sample rate."""
        return 1e9 / float(np.median(np.diff(self.t_ns))) if self.t_ns.size > 1 else 0.0


@dataclass(frozen=True)
class EurocSource:
    """
    Everything ``euroc2bag`` writes.

    Attributes
    ----------
        description: One line naming the source, for the summary.
        camera: The chosen camera.
        imu: The IMU.
        truth: The ground truth, or None.
        inputs: The folders and files read; an output may not be, contain or sit inside them.

    """

    description: str
    camera: EurocCamera
    imu: EurocImu
    truth: EurocTruth | None
    inputs: tuple[Path, ...] = ()


# The layout ---------------------------------------------------------------------------


def mav0_folder(path: str | Path) -> Path:
    """Return the ``mav0`` folder of ``path`` (``mav0`` itself, or a folder holding it)."""
    p = Path(path)
    if not p.exists():
        raise XirvioError(f'{p}: source folder not found')
    if not p.is_dir():
        raise XirvioError(f'{p}: not a folder; expected an EuRoC ASL folder (mav0/)')
    if (p / 'mav0').is_dir():
        p = p / 'mav0'
    if not (p / IMU_FOLDER).is_dir() and not any(_CAMERA.match(c.name) for c in p.iterdir()):
        raise XirvioError(
            f'{p}: not an EuRoC ASL folder; expected mav0/ with cam0/ and imu0/ (or its parent)'
        )
    return p


def cameras_in(mav0: Path) -> list[str]:
    """Return the camera folders (``cam0``, ``cam1``, ...) of ``mav0``."""
    return sorted(c.name for c in mav0.iterdir() if c.is_dir() and _CAMERA.match(c.name))


def read_camera(mav0: Path, name: str) -> EurocCamera:
    """Read camera ``name`` of ``mav0``."""
    folder = mav0 / name
    if not folder.is_dir():
        have = cameras_in(mav0)
        choose = f'it has {listed(have)}; choose --camera {have[0]}' if have else 'it has none'
        raise XirvioError(f'{mav0}: no camera {name} ({folder} is missing; {choose})')
    intrinsics, t_body_cam = read_camera_yaml(folder / 'sensor.yaml')
    t_ns, paths = read_camera_csv(folder / 'data.csv', folder / 'data')
    return EurocCamera(name, t_ns, paths, intrinsics, t_body_cam, folder / 'sensor.yaml')


def read_imu(mav0: Path) -> EurocImu:
    """Read ``imu0`` of ``mav0``."""
    folder = mav0 / IMU_FOLDER
    if not folder.is_dir():
        raise XirvioError(f'{mav0}: no IMU ({folder} is missing)')
    t_body_imu, rate, gyro, accel = read_imu_yaml(folder / 'sensor.yaml')
    t_ns, samples = read_imu_csv(folder / 'data.csv')
    origin = f'{folder / "data.csv"}'
    return EurocImu(t_ns, samples, t_body_imu, rate, gyro, accel, origin)


def open_euroc(
    path: str | Path, camera: str = 'cam0', truth: str | Path | None = None
) -> EurocSource:
    """
    Open an EuRoC ASL folder: camera ``camera``, ``imu0`` and the ground truth.

    The ground truth is ``truth`` (EuRoC's ``data.csv`` or a TUM file) when given, else
    ``state_groundtruth_estimate0/data.csv`` when the folder has it, else none.

    Raises
    ------
    XirvioError
        On a missing folder or file, naming it, and on any bad field (file and line named).

    """
    mav0 = mav0_folder(path)
    if not _CAMERA.match(camera):
        raise XirvioError(f'camera {camera!r}: expected cam0, cam1, ...')
    cam = read_camera(mav0, camera)
    imu = read_imu(mav0)
    gt_path = Path(truth) if truth is not None else mav0 / TRUTH_CSV
    gt = read_truth(gt_path) if truth is not None or gt_path.is_file() else None
    inputs = (mav0,) + ((Path(truth),) if truth is not None else ())
    return EurocSource(f'EuRoC {mav0} ({camera})', cam, imu, gt, inputs)


def _window(t_ns: NDArray[np.int64], lo: int, hi: int) -> NDArray[np.bool_]:
    return (t_ns >= lo) & (t_ns <= hi)


def _period(t_ns: NDArray[np.int64]) -> int:
    return int(np.median(np.diff(t_ns))) if t_ns.size > 1 else 0


def select_euroc_frames(source: EurocSource, start: int | None, stop: int | None) -> EurocSource:
    """
    Keep frames ``start:stop`` (Python slice), the IMU around them and the truth over them.

    The IMU and the ground truth keep one sample period before the first image and after the
    last, so that interpolation at every image is bracketed.

    Raises
    ------
    XirvioError
        On fewer than 2 frames, an IMU that does not cover them, or a ground truth that
        does not overlap them (another sequence's?).

    """
    cam = source.camera
    idx = np.arange(cam.t_ns.size)[slice(start, stop)]
    if idx.size < 2:
        raise XirvioError(
            f'frames {start}:{stop} keep {idx.size} of {cam.t_ns.size} images; at least 2 needed'
        )
    cam = replace(cam, t_ns=cam.t_ns[idx], paths=[cam.paths[i] for i in idx])
    first, last = int(cam.t_ns[0]), int(cam.t_ns[-1])
    imu, period = source.imu, _period(source.imu.t_ns)
    if imu.t_ns.size < 2 or imu.t_ns[0] > first + period or imu.t_ns[-1] < last - period:
        raise XirvioError(
            f'{imu.origin}: the IMU covers {imu.t_ns[0]}..{imu.t_ns[-1]} ns but the images span '
            f'{first}..{last} ns; the IMU must cover every image (choose a frame range inside '
            'it with --frames)'
        )
    keep = _window(imu.t_ns, first - period, last + period)
    imu = replace(imu, t_ns=imu.t_ns[keep], samples=imu.samples[keep])
    truth = source.truth
    if truth is not None:
        gap = _period(truth.t_ns)
        keep = _window(truth.t_ns, first - gap, last + gap)
        if not keep.any():
            raise XirvioError(
                f'{truth.origin}: the ground truth spans {truth.t_ns[0]}..{truth.t_ns[-1]} ns and '
                f'the images {first}..{last} ns: they do not overlap (is it of this sequence?)'
            )
        truth = replace(truth, t_ns=truth.t_ns[keep], t_world_body=truth.t_world_body[keep])
    return replace(source, camera=cam, imu=imu, truth=truth)
