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
``xirvio synth``: render a synthetic sequence and write it in a KITTI layout.

The result reads back through :mod:`xirvio_ros.kitti` like real KITTI. The same config and seed
give the same bytes. Output goes to a temporary folder renamed when complete (see
:func:`xirvio_ros.files.folders.atomic_dir`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
import re
import time

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm
from xirvio_ros.core.camera import parse_camera
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.checks import check_output
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.ownership import not_owned
from xirvio_ros.kitti.calib import write_cam_to_cam, write_odometry_calib, write_rigid
from xirvio_ros.kitti.imu_mat import read_vsvio_imu, write_vsvio_imu
from xirvio_ros.kitti.odometry import IMU_CALIB_NAME
from xirvio_ros.kitti.oxts import OxtsData, write_oxts
from xirvio_ros.kitti.poses import read_poses, write_poses
from xirvio_ros.kitti.timestamps import (
    DEFAULT_START_NS,
    ROS_MAX_S,
    write_times_ns,
    write_utc_stamps,
)
from xirvio_ros.synth import writer
from xirvio_ros.synth.degrade import (
    Degradation,
    degrade_image,
    degrade_imu,
    random_degradations,
    SIDECAR,
    write_sidecar,
)
from xirvio_ros.synth.imu import (
    imu_motion,
    ImuMotion,
    ImuNoise,
    simulate_imu,
    T_CAM_IMU,
    T_VELO_IMU,
)
from xirvio_ros.synth.oxts_synth import oxts_from_motion
from xirvio_ros.synth.render import Camera, Renderer
from xirvio_ros.synth.trajectory import (
    CAMERA_HZ,
    CAMERA_HZ_RANGE,
    camera_t_ns,
    FRAME_EVERY,
    frames_in,
    IMU_RATE_HZ,
    MOTIONS,
    poses_covering,
    procedural_trajectory,
    Trajectory,
    trajectory_from_poses,
)
from xirvio_ros.synth.world import build_world, WorldStyle


#: Start of a synthetic drive when none is given: the UTC date and hour of KITTI's first raw drive.
LAYOUTS = ('odometry', 'raw')
#: KITTI's names: they become folder and file names, so nothing else may reach the paths.
NAME_PATTERNS = {
    'sequence': (re.compile(r'^\d{2}$'), 'two digits, such as 05'),
    'date': (re.compile(r'^\d{4}_\d{2}_\d{2}$'), 'a date YYYY_MM_DD, such as 2011_09_26'),
    'drive': (re.compile(r'^\d{4}$'), 'four digits, such as 0001'),
}
#: Random degradations last at least this many frames (and none starts on frame 0).
MIN_DEGRADATION_FRAMES = 3


@dataclass(frozen=True)
class SynthConfig:
    """
    What to synthesise.

    Attributes
    ----------
        frames: Number of images (at ``camera_hz``).
        camera_hz: Camera rate in Hz, 1-60 (default 10; the IMU stays at 100 Hz). Image ``k`` is
            stamped ``round(k * 1e9 / camera_hz)`` ns after the start; the path depends on the
            seed and the drive's length only, so one drive renders at any rate. Rates other
            than 10 Hz need the raw layout (the odometry layout's ``.mat`` IMU is 10 samples
            per 10 Hz frame).
        seconds: The drive's length instead of ``frames``: the path lasts exactly this long
            (rounded up to the 10 ms grid) and the images are every camera stamp inside it, so
            the same ``seconds`` and seed give the same drive at every rate.
        height, width: Image size in pixels.
        camera: The camera that renders them (:func:`xirvio_ros.core.camera.parse_camera`; default
            ``square``, the shipped model's): ``kitti`` (KITTI 00's camera scaled to the size
            per axis; at 256x512 the canonical view),
            ``kitti:NN``, ``square`` (square pixels, KITTI's horizontal field of view: the
            camera of this project's data before the canonical camera), ``hfov:DEG`` or
            ``fx,fy,cx,cy``. Its ``K`` goes into the calibration files.
        randomise: Draw the street and the picture from the seed
            (:meth:`xirvio_ros.synth.world.WorldStyle.draw`: street width, building sizes, open
            road, exposure, noise, vignetting) instead of the fixed style.
        style: This world style instead (over ``randomise``; the randomisation study of
            ``experiments/randomisation.py`` changes one of its factors at a time).
        seed: Seed of the path, the world, the noise and the degradations.
        layout: ``"odometry"`` or ``"raw"``.
        sequence: Odometry sequence name.
        date, drive: Raw-layout date (``YYYY_MM_DD``) and four-digit drive number.
        motion: The procedural path: ``car`` (a KITTI-like drive) or ``handheld`` (a walk with
            the camera in the hand: 0.4-1.4 m/s, turns of 1.2-5 m radius and in place, the
            camera bobbing and swaying; :func:`xirvio_ros.synth.trajectory.handheld_path`).
        trajectory: A KITTI pose file to drive along instead of a procedural path.
        imu_mat: The VSVIO ``.mat`` IMU of that trajectory (else the IMU is simulated).
        first_frame: First frame of ``trajectory`` (and of ``imu_mat``) to use.
        degradations: Degradations by frame range.
        random_degradations: Number of extra random degradations.
        gray: Also write the grayscale camera 0.
        depth: Also write per-pixel depth (odometry layout).
        start_ns: UTC stamp of the first frame.
        noise: IMU noise model of the simulated IMU.

    """

    frames: int = 100
    camera_hz: float = CAMERA_HZ
    seconds: float | None = None
    height: int = 256
    width: int = 512
    camera: str = 'square'
    randomise: bool = False
    style: WorldStyle | None = None
    seed: int = 0
    layout: str = 'odometry'
    sequence: str = '00'
    date: str = '2011_09_26'
    drive: str = '0001'
    motion: str = 'car'
    trajectory: Path | None = None
    imu_mat: Path | None = None
    first_frame: int = 0
    degradations: tuple[Degradation, ...] = ()
    random_degradations: int = 0
    gray: bool = False
    depth: bool = False
    start_ns: int = DEFAULT_START_NS
    noise: ImuNoise = field(default_factory=ImuNoise)


@dataclass(frozen=True)
class SynthSummary:
    """What :func:`synthesize` wrote, for the printed summary."""

    out: Path
    layout: str
    frames: int
    size_hw: tuple[int, int]
    duration_s: float
    distance_m: float
    max_speed_mps: float
    imu_source: str
    degradations: int
    walls: int
    seconds: float
    camera_hz: float = CAMERA_HZ

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        return [
            f'wrote {self.layout} layout to {self.out}',
            f'  frames      {self.frames} at {self.size_hw[0]}x{self.size_hw[1]}, '
            f'{self.duration_s:.1f} s at {self.camera_hz:g} Hz',
            f'  path        {self.distance_m:.1f} m, top speed {self.max_speed_mps:.1f} m/s',
            f'  imu         {IMU_RATE_HZ} Hz, {self.imu_source}',
            f'  world       {self.walls} building walls, {self.degradations} degradations',
            f'  took        {self.seconds:.1f} s '
            f'({self.frames / max(self.seconds, 1e-9):.1f} frames/s)',
        ]


#: The mark of synth's outputs (:func:`xirvio_ros.files.ownership.not_owned`).
TOOL = 'synth'


def earlier_output(path: Path) -> str | None:
    """Return why ``path`` is not an output that ``--overwrite`` may replace (None: it is one)."""
    return not_owned(path, TOOL, 'a KITTI layout')


def _check_names(cfg: SynthConfig) -> None:
    for name, (pattern, what) in NAME_PATTERNS.items():
        value = getattr(cfg, name)
        if not pattern.match(value):
            raise XirvioError(f'--{name} {value!r}: expected {what}')
    try:
        datetime.strptime(cfg.date, '%Y_%m_%d')
    except ValueError as exc:
        raise XirvioError(f'--date {cfg.date!r}: expected a date YYYY_MM_DD ({exc})') from exc


def _span_ns(cfg: SynthConfig) -> int:
    """Return the drive's length: ``seconds``, or up to the last image."""
    if cfg.seconds is not None:
        return round(cfg.seconds * 1e9)
    return int(camera_t_ns(cfg.frames, cfg.camera_hz)[-1])


def _resolved(cfg: SynthConfig) -> SynthConfig:
    """Check the camera rate and the length; with ``seconds``, count the images inside it."""
    lo, hi = CAMERA_HZ_RANGE
    if not lo <= cfg.camera_hz <= hi:
        raise XirvioError(f'--fps {cfg.camera_hz:g}: expected a camera rate of {lo:g}-{hi:g} Hz')
    if cfg.camera_hz != CAMERA_HZ and cfg.layout == 'odometry':
        raise XirvioError(
            f'--fps {cfg.camera_hz:g}: the odometry layout holds 10 Hz images only (its '
            'imus/NN.mat has 10 IMU samples per frame); use --layout raw for other camera rates'
        )
    if cfg.seconds is None:
        return cfg
    if not cfg.seconds > 0 or cfg.seconds * cfg.camera_hz < 1:
        raise XirvioError(
            f'--seconds {cfg.seconds:g} at {cfg.camera_hz:g} Hz holds fewer than 2 frames; '
            'drive longer'
        )
    return replace(cfg, frames=frames_in(_span_ns(cfg), cfg.camera_hz))


def _validate(cfg: SynthConfig) -> None:
    if cfg.frames < 2:
        raise XirvioError(f'--frames must be at least 2, got {cfg.frames}')
    _check_names(cfg)
    most = (cfg.frames - 1) // MIN_DEGRADATION_FRAMES
    if not 0 <= cfg.random_degradations <= most:
        raise XirvioError(
            f'--random-degradations {cfg.random_degradations}: {cfg.frames} frames hold at most '
            f'{most} (each lasts {MIN_DEGRADATION_FRAMES} frames or more, none on frame 0)'
        )
    end_s = (cfg.start_ns + _span_ns(cfg)) // 1_000_000_000 + 1
    if cfg.start_ns < 0 or end_s > ROS_MAX_S:
        raise XirvioError(
            '--start: the frames would end past 2038-01-19 03:14:07 UTC, the last ROS 2 stamp; '
            'start earlier'
        )
    if cfg.height < 16 or cfg.width < 16:
        raise XirvioError(f'--size must be at least 16x16, got {cfg.height}x{cfg.width}')
    parse_camera(cfg.camera, (cfg.height, cfg.width))  # raises on a bad --camera
    if cfg.layout not in LAYOUTS:
        raise XirvioError(f'layout {cfg.layout!r}: expected one of {", ".join(LAYOUTS)}')
    if cfg.motion not in MOTIONS:
        raise XirvioError(f'--motion {cfg.motion!r}: expected one of {", ".join(MOTIONS)}')
    if cfg.motion != 'car' and cfg.trajectory is not None:
        raise XirvioError(
            f'--motion {cfg.motion} shapes the procedural path; --trajectory gives its own'
        )
    if cfg.imu_mat is not None and cfg.trajectory is None:
        raise XirvioError('--imu needs --trajectory: a real IMU only fits its own trajectory')
    for deg in cfg.degradations:
        if deg.end_frame >= cfg.frames:
            raise XirvioError(
                f'degradation {deg.kind}:{deg.start_frame}-{deg.end_frame} ends past the last '
                f'frame '
                f'({cfg.frames - 1})'
            )


def _trajectory(cfg: SynthConfig) -> tuple[Trajectory, NDArray[np.float64] | None]:
    frame_t = camera_t_ns(cfg.frames, cfg.camera_hz)
    span = None if cfg.seconds is None else _span_ns(cfg)
    if cfg.trajectory is None:
        return procedural_trajectory(cfg.frames, cfg.seed, cfg.camera_hz, span, cfg.motion), None
    poses = read_poses(cfg.trajectory)
    last = cfg.first_frame + poses_covering(cfg.frames, cfg.camera_hz, span)
    if poses.indexed or poses.poses_w_cam.shape[0] < last:
        raise XirvioError(
            f'{cfg.trajectory}: need frames {cfg.first_frame}..{last - 1} as 12-number lines, '
            f'the file has {poses.poses_w_cam.shape[0]}'
            f'{" (indexed format)" if poses.indexed else ""}'
        )
    sel = poses.poses_w_cam[slice(cfg.first_frame, last)]
    sel = np.linalg.inv(sel[0]) @ sel  # the first frame defines the world
    imu = None
    if cfg.imu_mat is not None:
        full = read_vsvio_imu(cfg.imu_mat, poses.poses_w_cam.shape[0])
        imu = full[slice(cfg.first_frame * FRAME_EVERY, (last - 1) * FRAME_EVERY + 1)]
    return trajectory_from_poses(sel, frame_t), imu


class _Layout:
    """Paths and per-layout files of one output."""

    def __init__(self, cfg: SynthConfig, root: Path) -> None:
        self.cfg = cfg
        if cfg.layout == 'odometry':
            self.seq_dir = root / 'sequences' / cfg.sequence
            cams = {2: self.seq_dir / 'image_2'} | (
                {0: self.seq_dir / 'image_0'} if cfg.gray else {}
            )
            self.name_fmt = '{:06d}.png'
        else:
            self.day = root / cfg.date
            self.seq_dir = self.day / f'{cfg.date}_drive_{cfg.drive}_sync'
            cams = {2: self.seq_dir / 'image_02' / 'data'} | (
                {0: self.seq_dir / 'image_00' / 'data'} if cfg.gray else {}
            )
            self.name_fmt = '{:010d}.png'
        self.cams = cams
        self.depth_dir = self.seq_dir / 'depth' if cfg.depth else None
        folders = [*cams.values(), *([self.depth_dir] if self.depth_dir else [])]
        inside = root.resolve()
        for path in [*folders, self.seq_dir]:
            if not path.resolve().is_relative_to(inside):  # the names are checked; so is this
                raise XirvioError(f'{path} is not inside the output {root}')
        for folder in folders:
            folder.mkdir(parents=True)

    def write_frame(self, index: int, rgb: NDArray[np.uint8], depth: NDArray[np.float32]) -> None:
        name = self.name_fmt.format(index)
        writer.write_png(self.cams[2] / name, rgb)
        if 0 in self.cams:
            writer.write_png(self.cams[0] / name, writer.gray(rgb))
        if self.depth_dir is not None:
            writer.write_depth_png(self.depth_dir / name, depth)


def _write_odometry(
    lay: _Layout,
    root: Path,
    traj: Trajectory,
    k: NDArray[np.float64],
    imu: NDArray[np.float64],
    keep: NDArray[np.bool_],
) -> None:
    cfg = lay.cfg
    write_times_ns(lay.seq_dir / 'times.txt', [int(t) for t in traj.frame_t_ns])
    write_odometry_calib(
        lay.seq_dir / 'calib.txt', writer.odometry_calib(k, T_CAM_IMU, T_VELO_IMU)
    )
    write_rigid(lay.seq_dir / IMU_CALIB_NAME, T_VELO_IMU)
    (root / 'poses').mkdir()
    write_poses(root / 'poses' / f'{cfg.sequence}.txt', traj.frame_poses)
    (root / 'imus').mkdir()
    write_vsvio_imu(root / 'imus' / f'{cfg.sequence}.mat', np.where(keep[:, None], imu, np.nan))


def _write_raw(
    lay: _Layout,
    traj: Trajectory,
    motion: ImuMotion,
    k: NDArray[np.float64],
    imu: NDArray[np.float64],
    keep: NDArray[np.bool_],
) -> None:
    cfg = lay.cfg
    stamps = cfg.start_ns + traj.t_ns
    frame_stamps = [int(t) for t in cfg.start_ns + traj.frame_t_ns]
    for cam_dir in lay.cams.values():
        write_utc_stamps(cam_dir.parent / 'timestamps.txt', frame_stamps)
    write_cam_to_cam(lay.day / 'calib_cam_to_cam.txt', writer.cam_to_cam(k, cfg.width, cfg.height))
    write_rigid(lay.day / 'calib_imu_to_velo.txt', T_VELO_IMU)
    write_rigid(lay.day / 'calib_velo_to_cam.txt', T_CAM_IMU @ np.linalg.inv(T_VELO_IMU))
    oxts = oxts_from_motion(stamps, motion, imu)
    write_oxts(lay.seq_dir / 'oxts', _frame_oxts(traj, oxts, imu, cfg.start_ns))
    write_oxts(
        lay.day / f'{cfg.date}_drive_{cfg.drive}_extract' / 'oxts',
        type(oxts)(oxts.t_ns[keep], oxts.values[keep]),
    )


def _frame_oxts(
    traj: Trajectory, oxts: OxtsData, imu: NDArray[np.float64], start_ns: int
) -> OxtsData:
    """
    Return the sync drive's packets, one at each image stamp.

    An image on an IMU sample takes that sample's packet; one between samples takes the exact
    motion at its stamp and the IMU readings interpolated there (image 0 sits on sample 0, so
    both sets of packets share their origin).
    """
    idx = np.searchsorted(traj.t_ns, traj.frame_t_ns)
    if np.array_equal(traj.t_ns[np.minimum(idx, traj.t_ns.size - 1)], traj.frame_t_ns):
        return OxtsData(oxts.t_ns[idx], oxts.values[idx])
    at = traj.frame_t_ns
    readings = np.stack([np.interp(at, traj.t_ns, imu[:, c]) for c in range(imu.shape[1])], -1)
    return oxts_from_motion(start_ns + at, imu_motion(traj, at_t_ns=at), readings)


def synthesize(
    cfg: SynthConfig, out: str | Path, overwrite: bool = False, progress: bool = True
) -> SynthSummary:
    """
    Render ``cfg`` and write it under ``out``.

    Raises
    ------
        XirvioError: on a bad config (names that are not KITTI's included), unreadable trajectory
            or IMU, an existing ``out`` without ``overwrite``, or an ``out`` that is, contains
            or sits inside the trajectory or IMU file.

    """
    cfg = _resolved(cfg)
    _validate(cfg)
    inputs = [p for p in (cfg.trajectory, cfg.imu_mat) if p is not None]
    check_output(out, overwrite, inputs, replaceable=earlier_output)  # before any rendering
    began = time.perf_counter()
    traj, real_imu = _trajectory(cfg)
    style = cfg.style
    if style is None and cfg.randomise:
        style = WorldStyle.draw(np.random.default_rng([cfg.seed, 7]))
    world = build_world(traj.poses_w_cam[:, :3, 3], cfg.seed, style)
    cam = parse_camera(cfg.camera, (cfg.height, cfg.width))
    camera = Camera(cam.k, cam.height, cam.width)
    renderer = Renderer(world, camera)
    degs = list(cfg.degradations) + random_degradations(
        np.random.default_rng([cfg.seed, 99]), cfg.frames, cfg.random_degradations
    )
    with atomic_dir(out, overwrite, inputs=inputs, replaceable=earlier_output, tool=TOOL) as root:
        lay = _Layout(cfg, root)
        last_clean = None
        for i in tqdm(range(cfg.frames), desc='synth', unit='frame', disable=not progress):
            rgb, depth = renderer.render(traj.frame_poses[i])
            if style is not None:
                rgb = style.photometric(rgb, np.random.default_rng([cfg.seed, 8, i]))
            shown = degrade_image(degs, i, rgb, last_clean, cfg.seed)
            if shown is rgb:
                last_clean = rgb
            lay.write_frame(i, shown, depth)
        motion = imu_motion(traj)  # one spline fit serves the IMU and the OXTS packets
        imu = real_imu if real_imu is not None else simulate_imu(motion, cfg.noise, cfg.seed)
        imu, keep = degrade_imu(degs, imu, cfg.seed, IMU_RATE_HZ / cfg.camera_hz)
        if cfg.layout == 'odometry':
            _write_odometry(lay, root, traj, camera.k, imu, keep)
        else:
            _write_raw(lay, traj, motion, camera.k, imu, keep)
        write_sidecar(lay.seq_dir / SIDECAR, degs, cfg.frames)
    pos = traj.poses_w_cam[:, :3, 3]
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / 0.01
    return SynthSummary(
        Path(out),
        cfg.layout,
        cfg.frames,
        (cfg.height, cfg.width),
        int(traj.frame_t_ns[-1]) * 1e-9,
        float(speed.sum() * 0.01),
        float(speed.max()),
        f'real ({cfg.imu_mat})' if real_imu is not None else 'simulated',
        len(degs),
        world.walls.count,
        time.perf_counter() - began,
        cfg.camera_hz,
    )
