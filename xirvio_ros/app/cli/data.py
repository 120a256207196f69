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

"""Data commands: ``xirvio synth`` (synthetic KITTI-format data), ``kitti2bag``, ``euroc2bag``."""

from __future__ import annotations

import argparse
from pathlib import Path

from xirvio_ros.app.cli.args import parse_frame_range, parse_size
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.options import (
    IMAGE_SIZE,
    integers,
    non_empty,
    Number,
    SEED,
    Size,
    UniqueList,
)


def add_synth(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'synth',
        help='write a synthetic KITTI-format sequence',
        description='Render a synthetic world along a procedural or KITTI trajectory and write '
        'it in the KITTI odometry or raw layout.',
    )
    p.add_argument(
        '--frames',
        type=integers(2, 100_000),
        help='number of images at --fps (default 100)',
    )
    p.add_argument(
        '--seconds',
        type=Number(float, 0.0, 10_000.0, lo_open=True),
        help="the drive's length instead of --frames: the same --seconds and --seed give the "
        'same drive (path, world, IMU) at every --fps',
    )
    p.add_argument(
        '--fps',
        type=Number(float, 1.0, 60.0),
        default=10.0,
        help='camera rate in Hz (default 10; the IMU stays at 100 Hz); rates other than 10 Hz '
        'need --layout raw',
    )
    p.add_argument(
        '--out', type=Path, required=True, help='output folder (created whole, or not at all)'
    )
    p.add_argument(
        '--size', type=IMAGE_SIZE, default='256x512', help='image size HxW (default 256x512)'
    )
    p.add_argument(
        '--camera',
        default='square',
        metavar='CAMERA',
        help="the camera that renders the images, written to the calibration: 'square' (square "
        "pixels, KITTI's horizontal field of view: the shipped model's; default), 'kitti' (KITTI "
        "00's camera scaled to --size per axis), 'kitti:NN', 'hfov:DEG', or 'fx,fy,cx,cy'",
    )
    p.add_argument('--seed', type=SEED, default=0, help='seed of path, world, noise (default 0)')
    p.add_argument(
        '--layout',
        choices=('odometry', 'raw'),
        default='odometry',
        help='KITTI layout (default odometry)',
    )
    p.add_argument('--sequence', default='00', help='odometry sequence name (default 00)')
    p.add_argument('--date', default='2011_09_26', help='raw-layout date YYYY_MM_DD')
    p.add_argument('--drive', default='0001', help='raw-layout four-digit drive number')
    p.add_argument('--trajectory', type=Path, help='drive along this KITTI pose file')
    p.add_argument('--imu', type=Path, help='the VSVIO .mat IMU of --trajectory (else simulated)')
    p.add_argument(
        '--first-frame',
        type=integers(0, 10_000_000),
        default=0,
        help='first frame of --trajectory to use',
    )
    p.add_argument(
        '--degrade',
        action=UniqueList,
        default=[],
        metavar='KIND:START-END[:STRENGTH]',
        help='degradation by frame range (repeatable): dark, blur, blackout, frozen, occluder, '
        'imu_spike, imu_dropout',
    )
    p.add_argument(
        '--random-degradations',
        type=integers(0, 10_000),
        default=0,
        help='number of extra random degradations',
    )
    p.add_argument(
        '--randomise',
        action='store_true',
        help='draw the street (width, building sizes, open road) and the picture (exposure, '
        'noise, vignetting) from the seed, as for training data',
    )
    p.add_argument('--gray', action='store_true', help='also write the grayscale camera 0')
    p.add_argument(
        '--depth', action='store_true', help='also write depth PNGs (KITTI depth format)'
    )
    p.add_argument(
        '--start', type=non_empty, help="UTC stamp of the first frame, 'YYYY-MM-DD HH:MM:SS[.f]'"
    )
    p.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_synth)


def _run_synth(args: argparse.Namespace) -> int:
    from xirvio_ros.kitti.timestamps import DEFAULT_START_NS, parse_utc_stamp
    from xirvio_ros.synth.degrade import parse_degradation
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    height, width = parse_size(args.size)
    if args.frames is not None and args.seconds is not None:
        raise XirvioError("--frames and --seconds both give the drive's length; give one")
    cfg = SynthConfig(
        frames=100 if args.frames is None else args.frames,
        camera_hz=args.fps,
        seconds=args.seconds,
        height=height,
        width=width,
        camera=args.camera,
        randomise=args.randomise,
        seed=args.seed,
        layout=args.layout,
        sequence=args.sequence,
        date=args.date,
        drive=args.drive,
        trajectory=args.trajectory,
        imu_mat=args.imu,
        first_frame=args.first_frame,
        degradations=tuple(parse_degradation(d) for d in args.degrade),
        random_degradations=args.random_degradations,
        gray=args.gray,
        depth=args.depth,
        start_ns=parse_utc_stamp(args.start) if args.start else DEFAULT_START_NS,
    )
    summary = synthesize(cfg, args.out, overwrite=args.overwrite, progress=not args.quiet)
    print('\n'.join(summary.lines()))
    return 0


def add_kitti2bag(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'kitti2bag',
        help='convert KITTI (raw, odometry or synth) to a ROS 2 Jazzy bag',
        description='Convert a KITTI raw drive, an odometry sequence or a synthetic sequence to '
        'a rosbag2 (Jazzy) with images, camera info, IMU, ground truth and static TF.',
    )
    p.add_argument(
        'source',
        type=Path,
        help='raw drive folder (DATE_drive_NNNN_sync), odometry root or sequences/XX folder',
    )
    p.add_argument('-o', '--out', type=Path, required=True, help='bag folder to create')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='default mcap')
    p.add_argument('--compress', action='store_true', help='zstd chunk compression (mcap)')
    p.add_argument(
        '--compressed', choices=('jpeg', 'png'),
        help='images as sensor_msgs/CompressedImage on IMAGE/compressed (image_transport)',
    )  # fmt: skip
    p.add_argument(
        '--jpeg-quality', type=integers(1, 100), default=95, help='with --compressed jpeg'
    )
    p.add_argument(
        '--camera',
        type=int,
        choices=range(4),
        help='KITTI camera: 0, 1 gray; 2, 3 colour (default 2 if present, else 0)',
    )
    p.add_argument(
        '--resize',
        type=Size(8, 4096),
        metavar='HxW',
        help="downscale images, e.g. 256x512 (each side at most the source image's)",
    )
    p.add_argument(
        '--frames',
        type=non_empty,
        metavar='START:STOP',
        help='frame range, Python slice (e.g. 0:100)',
    )
    p.add_argument('--sequence', help='odometry sequence when the root holds several')
    p.add_argument(
        '--raw-root', type=Path, help='KITTI raw root: odometry stamps and OXTS from the raw drive'
    )
    p.add_argument('--imu-calib', type=Path, help="an odometry sequence's calib_imu_to_velo.txt")
    p.add_argument(
        '--start',
        type=non_empty,
        help="UTC start of an odometry times.txt, 'YYYY-MM-DD HH:MM:SS[.f]' "
        '(default 2011-09-26 12:00:00)',
    )
    p.add_argument('--overwrite', action='store_true', help='replace an existing bag')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_kitti2bag)


def _run_kitti2bag(args: argparse.Namespace) -> int:
    from xirvio_ros.bag.kitti2bag import BagOptions, convert
    from xirvio_ros.kitti.sources import open_source, select_frames
    from xirvio_ros.kitti.timestamps import parse_utc_stamp

    options = BagOptions(
        storage=args.storage,
        compress=args.compress,
        resize_hw=parse_size(args.resize) if args.resize else None,
        image_format=args.compressed,
        jpeg_quality=args.jpeg_quality,
    )
    options.check()
    first, stop = parse_frame_range(args.frames) if args.frames else (None, None)
    source = open_source(
        args.source,
        camera=args.camera,
        sequence=args.sequence,
        raw_root=args.raw_root,
        imu_calib=args.imu_calib,
        start_ns=parse_utc_stamp(args.start) if args.start else None,
    )
    source = select_frames(source, first, stop)
    summary = convert(source, args.out, options, args.overwrite, progress=not args.quiet)
    print('\n'.join(summary.lines()))
    return 0


def add_euroc2bag(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'euroc2bag',
        help='convert EuRoC MAV (ASL layout) to a ROS 2 Jazzy bag',
        description='Convert an EuRoC MAV sequence in the ASL layout (mav0/) to a rosbag2 '
        '(Jazzy) with one camera, its camera info, the IMU, ground truth and static TF.',
    )
    p.add_argument('source', type=Path, help='the mav0 folder, or the sequence folder holding it')
    p.add_argument('-o', '--out', type=Path, required=True, help='bag folder to create')
    p.add_argument('--camera', choices=('cam0', 'cam1'), default='cam0', help='default cam0')
    p.add_argument(
        '--gt',
        type=Path,
        metavar='FILE',
        help='ground truth: an EuRoC state_groundtruth_estimate0/data.csv or a TUM file '
        "(t x y z qx qy qz qw, t in seconds); default: the folder's own data.csv, if any",
    )
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='default mcap')
    p.add_argument('--compress', action='store_true', help='zstd chunk compression (mcap)')
    p.add_argument(
        '--resize',
        type=Size(8, 4096),
        metavar='HxW',
        help="downscale images, e.g. 240x376 (each side at most the source image's)",
    )
    p.add_argument(
        '--frames',
        type=non_empty,
        metavar='START:STOP',
        help='frame range, Python slice (e.g. 0:100)',
    )
    p.add_argument('--overwrite', action='store_true', help='replace an earlier euroc2bag bag')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_euroc2bag)


def _run_euroc2bag(args: argparse.Namespace) -> int:
    from xirvio_ros.bag.conversion import BAG_OUTPUT, BagOptions
    from xirvio_ros.bag.euroc import open_euroc, select_euroc_frames
    from xirvio_ros.bag.euroc2bag import convert_euroc, TOOL
    from xirvio_ros.files.checks import check_output
    from xirvio_ros.files.ownership import owned_by

    options = BagOptions(
        storage=args.storage,
        compress=args.compress,
        resize_hw=parse_size(args.resize) if args.resize else None,
    )
    options.check()
    inputs = [p for p in (args.source, args.gt) if p is not None]
    check_output(args.out, args.overwrite, inputs, replaceable=owned_by(TOOL, BAG_OUTPUT))
    first, stop = parse_frame_range(args.frames) if args.frames else (None, None)
    source = select_euroc_frames(open_euroc(args.source, args.camera, args.gt), first, stop)
    summary = convert_euroc(source, args.out, options, args.overwrite, progress=not args.quiet)
    print('\n'.join(summary.lines()))
    return 0
