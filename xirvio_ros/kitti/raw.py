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
The KITTI raw layout.

``DATE/DATE_drive_NNNN_{sync,extract}/`` with ``image_0X/data`` + ``timestamps.txt`` per
camera and ``oxts/``, and the day's three calibration files in ``DATE/``.

The camera-to-IMU extrinsic is the devkit's chain
``T_rectcam_imu = T_rectcam_cam0unrect @ T_cam0unrect_velo @ T_velo_imu``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import re

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.calib import CameraCalib, read_cam_to_cam, read_rigid, t_rectcam_cam0unrect
from xirvio_ros.kitti.odometry import list_images
from xirvio_ros.kitti.oxts import OxtsData, read_oxts
from xirvio_ros.kitti.timestamps import read_utc_stamps


_DRIVE = re.compile(r'^(\d{4}_\d{2}_\d{2})_drive_(\d{4})_(sync|extract)$')


@dataclass(frozen=True)
class CameraStream:
    """Images of one camera: ``paths[i]`` was taken at ``t_ns[i]`` (UTC, ns)."""

    paths: list[Path]
    t_ns: NDArray[np.int64]


@dataclass(frozen=True)
class RawDrive:
    """
    One validated raw drive.

    Attributes
    ----------
        drive_dir: The ``DATE_drive_NNNN_sync`` (or ``_extract``) folder.
        date: ``YYYY_MM_DD``.
        drive: Four-digit drive number.
        kind: ``"sync"`` or ``"extract"``.
        cameras: Image streams per camera index present (0..3).
        oxts: This drive's OXTS packets (10 Hz when synced, about 100 Hz when extract).
        oxts_100hz: 100 Hz packets: the extract drive's own, or the sibling ``_extract`` drive's
            when it sits beside a synced one; None when there is none.
        cam_calib: The four cameras of ``calib_cam_to_cam.txt``.
        t_velo_imu: ``[4, 4]`` from ``calib_imu_to_velo.txt``.
        t_cam0unrect_velo: ``[4, 4]`` from ``calib_velo_to_cam.txt``.

    """

    drive_dir: Path
    date: str
    drive: str
    kind: str
    cameras: dict[int, CameraStream]
    oxts: OxtsData
    oxts_100hz: OxtsData | None
    cam_calib: list[CameraCalib]
    t_velo_imu: NDArray[np.float64]
    t_cam0unrect_velo: NDArray[np.float64]

    def t_cam_imu(self, camera: int) -> NDArray[np.float64]:
        """``[4, 4]`` IMU pose in the rectified frame of ``camera`` (maps IMU points to camera)."""
        return (
            t_rectcam_cam0unrect(self.cam_calib, camera) @ self.t_cam0unrect_velo @ self.t_velo_imu
        )


def _read_camera(folder: Path) -> CameraStream:
    data = folder / 'data'
    if not data.is_dir():
        raise XirvioError(f'{data}: image folder not found')
    paths = list_images(data)
    stamps = read_utc_stamps(folder / 'timestamps.txt')
    if len(paths) != len(stamps):
        raise XirvioError(
            f'{folder}: {len(paths)} images in data/ but {len(stamps)} lines in timestamps.txt; '
            'each image needs one timestamp'
        )
    return CameraStream(paths, np.array(stamps, dtype=np.int64))


def read_raw_drive(drive_dir: str | Path) -> RawDrive:
    """
    Read and validate a raw drive folder (``.../DATE/DATE_drive_NNNN_sync``).

    Raises
    ------
        XirvioError: on a folder that is not named like a KITTI drive, missing calibration or OXTS,
            or any malformed file (file and line named).

    """
    folder = Path(drive_dir)
    if not folder.is_dir():
        raise XirvioError(f'{folder}: drive folder not found')
    match = _DRIVE.match(folder.name)
    if match is None:
        raise XirvioError(
            f'{folder}: expected a folder named like 2011_09_26_drive_0001_sync (or _extract)'
        )
    date, drive, kind = match.groups()
    day = folder.parent
    cameras = {
        cam: _read_camera(folder / f'image_{cam:02d}')
        for cam in range(4)
        if (folder / f'image_{cam:02d}').is_dir()
    }
    oxts = read_oxts(folder / 'oxts')
    sibling = day / f'{date}_drive_{drive}_extract' / 'oxts'
    oxts_100 = oxts if kind == 'extract' else (read_oxts(sibling) if sibling.is_dir() else None)
    return RawDrive(
        folder,
        date,
        drive,
        kind,
        cameras,
        oxts,
        oxts_100,
        read_cam_to_cam(day / 'calib_cam_to_cam.txt'),
        read_rigid(day / 'calib_imu_to_velo.txt'),
        read_rigid(day / 'calib_velo_to_cam.txt'),
    )
