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
Writers of synthetic sequences in the KITTI odometry and raw layouts.

Odometry layout (``ROOT`` = the output folder)::

    ROOT/sequences/SS/image_2/000000.png   colour camera (rgb), image_0/ too with gray=True
    ROOT/sequences/SS/times.txt            seconds from the start, 9 decimals (10 Hz only)
    ROOT/sequences/SS/calib.txt            P0..P3, Tr
    ROOT/sequences/SS/degradations.json    the sidecar
    ROOT/sequences/SS/depth/000000.png     optional, KITTI depth (uint16, metres * 256, 0 = sky)
    ROOT/poses/SS.txt                      ground truth, 12 numbers a line
    ROOT/imus/SS.mat                       100 Hz IMU, VSVIO format (dropped samples are NaN rows)

Raw layout::

    ROOT/DATE/calib_cam_to_cam.txt, calib_imu_to_velo.txt, calib_velo_to_cam.txt
    ROOT/DATE/DATE_drive_NNNN_sync/image_02/{data/0000000000.png, timestamps.txt} (+ image_00)
    ROOT/DATE/DATE_drive_NNNN_sync/oxts/   one packet at each image stamp (10 Hz, or --fps)
    ROOT/DATE/DATE_drive_NNNN_sync/degradations.json
    ROOT/DATE/DATE_drive_NNNN_extract/oxts/  100 Hz packets (dropped samples are missing packets)

All left cameras sit at camera 0's place (rectified, no distortion); cameras 1 and 3 are listed
with KITTI's 0.54 m baseline for completeness but not rendered.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import se3_inverse
from xirvio_ros.files.images import read_image_file, write_image_file
from xirvio_ros.kitti.calib import CameraCalib, OdometryCalib


STEREO_BASELINE_M = 0.54
DEPTH_SCALE = 256.0


def projections(k: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[4, 3, 4]`` rectified ``P0..P3`` for intrinsics ``k`` (cameras 1, 3 at the baseline)."""
    out = np.zeros((4, 3, 4))
    for cam in range(4):
        out[cam, :, :3] = k
        out[cam, 0, 3] = -STEREO_BASELINE_M * k[0, 0] if cam in (1, 3) else 0.0
    return out


def odometry_calib(
    k: NDArray[np.float64], t_cam_imu: NDArray[np.float64], t_velo_imu: NDArray[np.float64]
) -> OdometryCalib:
    """``calib.txt`` content for the synthetic rig."""
    return OdometryCalib(projections(k), t_cam_imu @ se3_inverse(t_velo_imu))


def cam_to_cam(k: NDArray[np.float64], width: int, height: int) -> list[CameraCalib]:
    """``calib_cam_to_cam.txt`` content: four rectified, undistorted cameras."""
    p = projections(k)
    return [
        CameraCalib(
            (width, height),
            k.copy(),
            np.zeros(5),
            np.eye(3),
            np.array([p[c, 0, 3] / k[0, 0], 0.0, 0.0]),
            (width, height),
            np.eye(3),
            p[c],
        )
        for c in range(4)
    ]


def write_png(path: Path, rgb: NDArray[np.uint8]) -> None:
    """Write an RGB ``[H, W, 3]`` or gray ``[H, W]`` image as PNG."""
    img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR) if rgb.ndim == 3 else rgb
    write_image_file(path, img)


def write_depth_png(path: Path, depth_m: NDArray[np.float32]) -> None:
    """Write depth in KITTI's format: uint16 PNG of metres * 256, 0 where there is no depth."""
    valid = np.isfinite(depth_m) & (depth_m * DEPTH_SCALE < 65535)
    value = np.where(valid, np.round(np.where(valid, depth_m, 0) * DEPTH_SCALE), 0).astype(
        np.uint16
    )
    write_image_file(path, value)


def read_depth_png(path: str | Path) -> NDArray[np.float32]:
    """Read a KITTI-format depth PNG into metres (``inf`` where the file stores 0)."""
    value = read_image_file(path)
    if value is None or value.dtype != np.uint16 or value.ndim != 2:
        raise XirvioError(f'{path}: expected a 16-bit single-channel depth PNG')
    return np.where(value > 0, value.astype(np.float32) / DEPTH_SCALE, np.inf).astype(np.float32)


def gray(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Luminance of an RGB image."""
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
