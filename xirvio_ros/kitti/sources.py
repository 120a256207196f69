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
What ``kitti2bag`` converts, whatever the layout it came in.

:func:`open_source` turns a KITTI raw drive, a KITTI odometry sequence, or anything
``xirvio synth`` writes, into one :class:`KittiSource`: the image stream of one camera with its
rectified projection, an IMU stream, a ground-truth stream and the static extrinsics.

Frames (REP-103/105):

- ``base_link`` is the OXTS/IMU unit of the car (x forward, y left, z up); ``imu_link`` coincides
  with it (KITTI's inertial data is the OXTS unit's).
- The camera frame is the rectified optical frame of the chosen camera (x right, y down, z
  forward), ``T_base_cam = inv(T_cam_imu)`` from the calibration chain.
- Ground truth is the pose of ``base_link`` in an ``odom`` frame fixed by the source:
  ``inv(G_0) G_k`` of the OXTS poses (``odom`` is ``base_link`` at the drive's first packet), or
  ``T_base_cam0 P_k inv(T_base_cam0)`` of the odometry camera-0 poses ``P_k`` (``odom`` is the
  pose file's origin, moved to the base; for KITTI that is the first frame).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
import re

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import matrix_from_euler_zyx, se3_inverse
from xirvio_ros.kitti.calib import read_rigid
from xirvio_ros.kitti.drive_map import raw_drive_for
from xirvio_ros.kitti.imu_mat import read_vsvio_imu, row_times_ns
from xirvio_ros.kitti.odometry import IMU_CALIB_NAME, OdometrySequence, read_odometry_sequence
from xirvio_ros.kitti.oxts import oxts_poses_enu, OxtsData
from xirvio_ros.kitti.raw import RawDrive, read_raw_drive
from xirvio_ros.kitti.timestamps import DEFAULT_START_NS


Array = NDArray[np.float64]

#: Names of KITTI's four cameras, as the topics and frames use them.
CAMERA_NAMES = ('camera_gray_left', 'camera_gray_right', 'camera_color_left', 'camera_color_right')
_DRIVE = re.compile(r'^\d{4}_\d{2}_\d{2}_drive_\d{4}_(sync|extract)$')
_PREFERRED_CAMERAS = (2, 0, 3, 1)
_CALIB_FILES = ('calib_cam_to_cam.txt', 'calib_imu_to_velo.txt', 'calib_velo_to_cam.txt')


@dataclass(frozen=True)
class Frames:
    """
    The images of one camera.

    Attributes
    ----------
        camera: KITTI camera index 0..3 (0, 1 grayscale; 2, 3 colour).
        t_ns: ``[N]`` int64 UTC stamps.
        paths: ``N`` image files.
        projection: ``[3, 4]`` rectified projection of this camera.

    """

    camera: int
    t_ns: NDArray[np.int64]
    paths: list[Path]
    projection: Array

    @property
    def channels(self) -> int:
        """1 for the grayscale cameras, 3 for the colour ones."""
        return 1 if self.camera in (0, 1) else 3


@dataclass(frozen=True)
class ImuStream:
    """
    IMU samples in the IMU frame.

    Attributes
    ----------
        t_ns: ``[M]`` int64 UTC stamps, increasing.
        samples: ``[M, 6]`` ``[ax, ay, az, wx, wy, wz]`` (m/s^2 with gravity, rad/s).
        rot_enu_imu: ``[M, 3, 3]`` orientation in east-north-up, or None when the source has none.
        origin: Where the samples came from, for the summary.

    """

    t_ns: NDArray[np.int64]
    samples: Array
    rot_enu_imu: Array | None
    origin: str

    def rate_hz(self) -> float:
        """Median sample rate."""
        return 1e9 / float(np.median(np.diff(self.t_ns))) if self.t_ns.size > 1 else 0.0


@dataclass(frozen=True)
class GroundTruth:
    """``t_odom_base[k]`` at ``t_ns[k]``: the base pose in the first frame's base frame."""

    t_ns: NDArray[np.int64]
    t_odom_base: Array
    origin: str


@dataclass(frozen=True)
class KittiSource:
    """
    Everything ``kitti2bag`` writes, from any layout.

    Attributes
    ----------
        description: One line naming the source, for the summary.
        frames: The chosen camera's images.
        imu: The IMU stream.
        truth: Ground truth, or None when the source has none.
        t_base_cam: ``[4, 4]`` pose of the camera optical frame in ``base_link``.
        t_base_imu: ``[4, 4]`` pose of ``imu_link`` in ``base_link`` (identity: see module doc).
        inputs: The files and folders read; an output may not be, contain or sit inside them.

    """

    description: str
    frames: Frames
    imu: ImuStream
    truth: GroundTruth | None
    t_base_cam: Array
    t_base_imu: Array
    inputs: tuple[Path, ...] = ()


def _oxts_imu(oxts: OxtsData, origin: str) -> ImuStream:
    rpy = np.stack([oxts.field('roll'), oxts.field('pitch'), oxts.field('yaw')], axis=-1)
    return ImuStream(oxts.t_ns, oxts.imu_samples(), matrix_from_euler_zyx(rpy), origin)


def _oxts_truth(oxts: OxtsData) -> GroundTruth:
    g = oxts_poses_enu(oxts)
    return GroundTruth(oxts.t_ns, se3_inverse(g[0]) @ g, 'OXTS GPS/INS poses')


def _choose_camera(present: list[int], camera: int | None, where: Path) -> int:
    if not present:
        raise XirvioError(f'{where}: no camera images (expected image_00 .. image_03 folders)')
    if camera is None:
        for cam in _PREFERRED_CAMERAS:
            if cam in present:
                return cam
    if camera not in present:
        have = ', '.join(str(c) for c in sorted(present)) or 'none'
        raise XirvioError(f'{where}: camera {camera} not found (cameras present: {have})')
    return camera


def _from_raw(drive: RawDrive, camera: int | None) -> KittiSource:
    cam = _choose_camera(list(drive.cameras), camera, drive.drive_dir)
    stream = drive.cameras[cam]
    if drive.oxts_100hz is not None:
        oxts, origin = drive.oxts_100hz, 'OXTS of the extract drive'
    else:
        oxts, origin = drive.oxts, f'OXTS of the {drive.kind} drive'
    frames = Frames(cam, stream.t_ns, stream.paths, drive.cam_calib[cam].p_rect)
    return KittiSource(
        f'KITTI raw drive {drive.drive_dir.name}',
        frames,
        _oxts_imu(oxts, origin),
        _oxts_truth(oxts),
        se3_inverse(drive.t_cam_imu(cam)),
        np.eye(4),
        _raw_inputs(drive),
    )


def _raw_inputs(drive: RawDrive) -> tuple[Path, ...]:
    """Return the drive folder, the day's calibration files and the sibling extract drive."""
    day = drive.drive_dir.parent
    found = [drive.drive_dir, *(day / name for name in _CALIB_FILES)]
    if drive.kind == 'sync' and drive.oxts_100hz is not None:
        found.append(day / f'{drive.date}_drive_{drive.drive}_extract')
    return tuple(found)


def _mat_imu(seq: OdometrySequence, frame_t_ns: NDArray[np.int64]) -> ImuStream:
    assert seq.imu_mat is not None
    imu = read_vsvio_imu(seq.imu_mat, seq.frames)
    t_ns = row_times_ns(frame_t_ns, imu.shape[0])
    ok = np.isfinite(imu).all(axis=1)
    return ImuStream(t_ns[ok], imu[ok], None, f'imus/{seq.imu_mat.name} (VSVIO .mat)')


def _find_raw_drive(raw_root: Path, seq_name: str) -> tuple[RawDrive, int, int]:
    span = raw_drive_for(seq_name)
    tried = []
    for kind in ('sync', 'extract'):
        folder = raw_root / span.date / f'{span.drive_name}_{kind}'
        tried.append(str(folder))
        if folder.is_dir():
            return read_raw_drive(folder), span.start, span.end
    raise XirvioError(
        f'sequence {seq_name} comes from raw drive {span.drive_name}, but none of '
        f'{", ".join(tried)} exists; pass the KITTI raw root as --raw-root'
    )


def _odometry_extrinsic(seq: OdometrySequence, cam: int, t_velo_imu: Array | None) -> Array:
    """``T_cam_imu`` of rectified camera ``cam`` from ``calib.txt`` and an IMU-to-velodyne."""
    calib = seq.root / 'sequences' / seq.name / 'calib.txt'
    if seq.calib.t_cam0_velo is None:
        raise XirvioError(f"{calib}: no 'Tr:' line; the camera-to-IMU chain needs it")
    if t_velo_imu is None:
        raise XirvioError(
            f'{calib.parent}: no IMU-to-velodyne calibration; pass --imu-calib with the raw '
            f"day's calib_imu_to_velo.txt, or --raw-root, or put it beside calib.txt as "
            f'{IMU_CALIB_NAME}'
        )
    p = seq.calib.projections[cam]
    t_cam_cam0 = np.eye(4)
    t_cam_cam0[:3, 3] = np.linalg.solve(p[:, :3], p[:, 3])
    return t_cam_cam0 @ seq.calib.t_cam0_velo @ t_velo_imu


def _odometry_truth(
    seq: OdometrySequence, frame_t_ns: NDArray[np.int64], t_base_cam0: Array
) -> GroundTruth | None:
    if seq.poses is None:
        return None
    idx = seq.poses.frame_index
    if idx.size and (idx.min() < 0 or idx.max() >= frame_t_ns.size):
        raise XirvioError(
            f'{seq.root / "poses" / (seq.name + ".txt")}: frame index {int(idx.max())} is '
            f'beyond the {frame_t_ns.size} frames of the sequence'
        )
    poses = t_base_cam0 @ seq.poses.poses_w_cam @ se3_inverse(t_base_cam0)
    return GroundTruth(frame_t_ns[idx], poses, f'poses/{seq.name}.txt')


def _from_odometry(
    seq: OdometrySequence,
    camera: int | None,
    raw_root: Path | None,
    imu_calib: Path | None,
    start_ns: int | None,
) -> KittiSource:
    seq_dir = seq.root / 'sequences' / seq.name
    cam = _choose_camera(list(seq.images), camera, seq_dir)
    t_velo_imu = read_rigid(imu_calib) if imu_calib is not None else seq.t_velo_imu
    drive = None
    if raw_root is not None:
        drive, first, last = _find_raw_drive(raw_root, seq.name)
        frame_t_ns = drive.cameras[min(drive.cameras)].t_ns[slice(first, last + 1)]
        if frame_t_ns.size != seq.frames:
            raise XirvioError(
                f'{drive.drive_dir}: frames {first}-{last} give {frame_t_ns.size} stamps for the '
                f'{seq.frames} frames of sequence {seq.name}'
            )
        imu = _from_raw(drive, None).imu
        stamps = f'raw drive {drive.drive_dir.name}'
    else:
        frame_t_ns = (DEFAULT_START_NS if start_ns is None else start_ns) + seq.t_ns
        if seq.imu_mat is None:
            raise XirvioError(
                f'{seq.root / "imus" / (seq.name + ".mat")}: no IMU for sequence {seq.name}; '
                'provide the VSVIO .mat there, or the raw drive with --raw-root'
            )
        imu = _mat_imu(seq, frame_t_ns)
        stamps = 'times.txt'

    def t_cam_imu(c: int) -> Array:
        if drive is not None and imu_calib is None:
            return drive.t_cam_imu(c)
        return _odometry_extrinsic(seq, c, t_velo_imu)

    frames = Frames(cam, frame_t_ns, seq.images[cam], seq.calib.projections[cam])
    inputs = [seq_dir, seq.root / 'poses' / f'{seq.name}.txt']
    inputs += [p for p in (seq.imu_mat, imu_calib) if p is not None]
    inputs += list(_raw_inputs(drive)) if drive is not None else []
    return KittiSource(
        f'KITTI odometry sequence {seq.name} of {seq.root} (stamps from {stamps})',
        frames,
        imu,
        _odometry_truth(seq, frame_t_ns, se3_inverse(t_cam_imu(0))),
        se3_inverse(t_cam_imu(cam)),
        np.eye(4),
        tuple(inputs),
    )


def _odometry_root(path: Path, sequence: str | None) -> tuple[Path, str]:
    if path.parent.name == 'sequences':
        return path.parent.parent, path.name
    names = sorted(p.name for p in (path / 'sequences').iterdir() if p.is_dir())
    if sequence is not None:
        return path, sequence
    if len(names) == 1:
        return path, names[0]
    raise XirvioError(
        f'{path}: {len(names)} sequences ({", ".join(names) or "none"}); choose one with '
        '--sequence'
    )


def _raw_drives(path: Path) -> list[Path]:
    drives = [p for p in path.glob('*_drive_*') if _DRIVE.match(p.name) and p.is_dir()]
    drives += [p for p in path.glob('*/*_drive_*') if _DRIVE.match(p.name) and p.is_dir()]
    synced = [p for p in drives if p.name.endswith('_sync')]
    return sorted(synced or drives)


def open_source(
    path: str | Path,
    *,
    camera: int | None = None,
    sequence: str | None = None,
    raw_root: str | Path | None = None,
    imu_calib: str | Path | None = None,
    start_ns: int | None = None,
) -> KittiSource:
    """
    Read any supported KITTI layout at ``path``.

    ``path`` may be a raw drive folder (``DATE_drive_NNNN_sync`` or ``_extract``), a raw day or
    root holding exactly one drive, an odometry sequence folder (``ROOT/sequences/XX``) or an
    odometry root (``ROOT`` with ``sequences/``; ``sequence`` picks one when there are several).

    Parameters
    ----------
    path
        The source.
    camera
        KITTI camera 0..3; None takes colour camera 2 when present, else 0, 3, 1.
    sequence
        Odometry sequence name under an odometry root.
    raw_root
        KITTI raw root: an odometry sequence then takes its stamps and 100 Hz OXTS from
        the raw drive of the sequence-to-drive map.
    imu_calib
        A ``calib_imu_to_velo.txt`` for an odometry sequence.
    start_ns
        UTC start of an odometry sequence's relative ``times.txt`` (default
        :data:`~xirvio_ros.kitti.timestamps.DEFAULT_START_NS`; unused with ``raw_root``).

    Raises
    ------
        XirvioError: on a path that is none of these, or any bad file below it.

    """
    src = Path(path)
    if sequence is not None and (sequence in ('', '.', '..') or Path(sequence).name != sequence):
        raise XirvioError(
            f'--sequence {sequence!r}: expected the name of a folder in sequences/, such as 05'
        )
    if camera is not None and camera not in range(4):
        raise XirvioError(f'camera {camera}: KITTI cameras are 0, 1 (gray), 2, 3 (colour)')
    if not src.is_dir():
        raise XirvioError(f'{src}: source folder not found')
    if _DRIVE.match(src.name):
        return _from_raw(read_raw_drive(src), camera)
    if (src / 'sequences').is_dir() or src.parent.name == 'sequences':
        root, name = _odometry_root(src, sequence)
        seq = read_odometry_sequence(root, name)
        raw = Path(raw_root) if raw_root is not None else None
        calib = Path(imu_calib) if imu_calib is not None else None
        return _from_odometry(seq, camera, raw, calib, start_ns)
    drives = _raw_drives(src)
    if len(drives) == 1:
        return _from_raw(read_raw_drive(drives[0]), camera)
    if drives:
        listed = ', '.join(p.name for p in drives)
        raise XirvioError(f'{src}: several raw drives ({listed}); pass one drive folder')
    raise XirvioError(
        f'{src}: not a KITTI source; expected a raw drive folder (DATE_drive_NNNN_sync), '
        'an odometry root with sequences/, or a sequences/XX folder'
    )


def _window(t_ns: NDArray[np.int64], lo: int, hi: int) -> NDArray[np.bool_]:
    return (t_ns >= lo) & (t_ns <= hi)


def select_frames(source: KittiSource, start: int | None, stop: int | None) -> KittiSource:
    """
    Keep frames ``start:stop`` (Python slice), the IMU that brackets them and their truth.

    The ground truth keeps its frame (that of the whole source, not of the first kept frame).
    The IMU keeps one sample period before the first image and after the last, so that
    interpolation at every image is bracketed.

    Raises
    ------
        XirvioError: on an empty range, or an IMU that does not cover the kept images.

    """
    f = source.frames
    idx = np.arange(f.t_ns.size)[slice(start, stop)]
    if idx.size < 2:
        raise XirvioError(
            f'frames {start}:{stop} keep {idx.size} of {f.t_ns.size} images; at least 2 needed'
        )
    frames = replace(f, t_ns=f.t_ns[idx], paths=[f.paths[i] for i in idx])
    imu = source.imu
    period = int(np.median(np.diff(imu.t_ns))) if imu.t_ns.size > 1 else 0
    first, last = int(frames.t_ns[0]), int(frames.t_ns[-1])
    if imu.t_ns.size < 2 or imu.t_ns[0] > first + period or imu.t_ns[-1] < last - period:
        span = f'{imu.t_ns[0]}..{imu.t_ns[-1]} ns' if imu.t_ns.size else 'no samples'
        raise XirvioError(
            f'IMU ({imu.origin}) covers {span} but the images span {first}..{last} ns; '
            'the IMU must cover every image (choose a frame range inside it with --frames)'
        )
    keep = _window(imu.t_ns, first - period, last + period)
    imu = replace(
        imu,
        t_ns=imu.t_ns[keep],
        samples=imu.samples[keep],
        rot_enu_imu=None if imu.rot_enu_imu is None else imu.rot_enu_imu[keep],
    )
    truth = source.truth
    if truth is not None:
        keep = _window(truth.t_ns, first - period, last + period)
        truth = replace(truth, t_ns=truth.t_ns[keep], t_odom_base=truth.t_odom_base[keep])
    return replace(source, frames=frames, imu=imu, truth=truth)
