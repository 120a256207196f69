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
The KITTI odometry layout.

``sequences/XX/{image_0..3, times.txt, calib.txt}``, ``poses/XX.txt`` and, as VSVIO distributes
it, ``imus/XX.mat``.

``read_odometry_sequence(root, "05")`` returns a validated :class:`OdometrySequence`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.kitti.calib import OdometryCalib, read_odometry_calib, read_rigid
from xirvio_ros.kitti.poses import PoseFile, read_poses
from xirvio_ros.kitti.timestamps import read_times_ns


IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg')
#: This project's addition to the layout: the raw day's IMU-to-velodyne transform beside
#: ``calib.txt`` (odometry ``calib.txt`` stops at the velodyne), in the raw rigid format.
IMU_CALIB_NAME = 'calib_imu_to_velo.txt'


def list_images(folder: Path) -> list[Path]:
    """Image files of ``folder`` sorted by name (KITTI names are zero-padded frame numbers)."""
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)


@dataclass(frozen=True)
class OdometrySequence:
    """
    One validated odometry sequence.

    Attributes
    ----------
        root: Dataset root (holds ``sequences/`` and ``poses/``).
        name: Sequence name, e.g. ``"05"``.
        t_ns: ``[N]`` int64 image times from the sequence start (``times.txt``), nanoseconds.
        images: Image paths per camera index present (0..3), each of length N.
        calib: The sequence's ``calib.txt``.
        poses: Ground truth from ``poses/XX.txt`` when present (N poses).
        imu_mat: ``imus/XX.mat`` when present (read it with ``read_vsvio_imu``).
        t_velo_imu: ``[4, 4]`` from ``sequences/XX/calib_imu_to_velo.txt`` when present.

    """

    root: Path
    name: str
    t_ns: NDArray[np.int64]
    images: dict[int, list[Path]]
    calib: OdometryCalib
    poses: PoseFile | None
    imu_mat: Path | None
    t_velo_imu: NDArray[np.float64] | None = None

    @property
    def frames(self) -> int:
        """Return the number of frames."""
        return int(self.t_ns.size)


def _read_cameras(seq_dir: Path, frames: int) -> dict[int, list[Path]]:
    images = {}
    for cam in range(4):
        folder = seq_dir / f'image_{cam}'
        if not folder.is_dir():
            continue
        paths = list_images(folder)
        if len(paths) != frames:
            raise XirvioError(
                f'{folder}: {len(paths)} images but {frames} lines in times.txt; '
                'each image needs one time'
            )
        images[cam] = paths
    if not images:
        raise XirvioError(f'{seq_dir}: no image_0 .. image_3 folder')
    return images


def read_odometry_sequence(root: str | Path, name: str) -> OdometrySequence:
    """
    Read and validate sequence ``name`` under the odometry dataset ``root``.

    Raises
    ------
        XirvioError: on missing folders or files, counts that differ between images, times and
            poses, or malformed files (file and line named).

    """
    base = Path(root)
    seq_dir = base / 'sequences' / name
    if not seq_dir.is_dir():
        raise XirvioError(
            f'{seq_dir}: sequence folder not found (expected ROOT/sequences/{name}/)'
        )
    t_ns = np.array(read_times_ns(seq_dir / 'times.txt'), dtype=np.int64)
    images = _read_cameras(seq_dir, t_ns.size)
    calib = read_odometry_calib(seq_dir / 'calib.txt')
    pose_path = base / 'poses' / f'{name}.txt'
    poses = read_poses(pose_path) if pose_path.is_file() else None
    if poses is not None and not poses.indexed and poses.frame_index.size != t_ns.size:
        raise XirvioError(
            f'{pose_path}: {poses.frame_index.size} poses for {t_ns.size} frames; expected one '
            'pose per line of times.txt'
        )
    imu_path = base / 'imus' / f'{name}.mat'
    imu_calib = seq_dir / IMU_CALIB_NAME
    return OdometrySequence(
        base,
        name,
        t_ns,
        images,
        calib,
        poses,
        imu_path if imu_path.is_file() else None,
        read_rigid(imu_calib) if imu_calib.is_file() else None,
    )


def _sequence_gap(root: Path, name: str) -> str | None:
    """Return what ``root`` lacks of the sequence ``name`` for scoring (None: nothing)."""
    files = {
        'its ground-truth poses': root / 'poses' / f'{name}.txt',
        'its IMU (VSVIO .mat)': root / 'imus' / f'{name}.mat',
    }
    for what, path in files.items():
        if not path.is_file():
            return f'{path} ({what}) is missing'
    return None


def require_sequences(roots: list[Path], names: list[str], option: str = '--seqs') -> None:
    """
    Refuse a name of ``names`` that is a complete sequence under none of ``roots``.

    A complete sequence has ``sequences/NAME/``, ``poses/NAME.txt`` and ``imus/NAME.mat`` (what
    evaluation and calibration read). With several roots a name needs to be complete under one
    of them. Every name asked for is scored, so none is dropped without a word.

    Raises
    ------
    XirvioError
        Naming the first such name and what each root lacks (the file, or the sequence).

    """
    for root in roots:
        if not (root / 'sequences').is_dir():
            raise XirvioError(f'{root}: not an odometry-layout root (no sequences/ folder)')
    for name in names:
        gaps = []
        for root in roots:
            if not (root / 'sequences' / name).is_dir():
                have = sorted(p.name for p in (root / 'sequences').iterdir() if p.is_dir())
                listed = ' '.join(have[:8]) + (' ...' if len(have) > 8 else '') or 'none'
                gaps.append(f'{root} has no sequences/{name} (it has {listed})')
                continue
            gap = _sequence_gap(root, name)
            if gap is None:
                break
            gaps.append(gap)
        else:
            raise XirvioError(
                f'{option}: sequence {name} is not complete under --data: {"; ".join(gaps)}'
            )
