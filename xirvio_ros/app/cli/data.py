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

from xirvio_ros.app.cli.args import parse_frame_range, parse_intrinsics, parse_size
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
    p.add_argument(
        '--motion',
        choices=('car', 'handheld'),
        default='car',
        help='the procedural path: car (a KITTI-like drive, 0-15 m/s; default) or handheld (a '
        'walk with the camera in the hand: 0.4-1.4 m/s, turns of 1.2-5 m radius and in place, '
        'the camera bobbing and swaying with the steps)',
    )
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
        motion=args.motion,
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


def add_bag2kitti(sub: argparse._SubParsersAction) -> None:
    from xirvio_ros.core.options import Number, POSE_PART, positive

    p = sub.add_parser(
        'bag2kitti',
        help='turn a rosbag2 into training data (KITTI odometry layout)',
        description="Write the frames of a rosbag2 at the model's frame interval, their camera "
        'poses from a reference pose topic or TF frame, the IMU in base_link and the '
        'calibration, in the KITTI odometry layout that xirvio train --data reads.',
    )
    p.add_argument('bag', type=Path, help='a rosbag2 folder (mcap or sqlite3)')
    p.add_argument('-o', '--out', type=Path, required=True, help='output folder to create')
    every = p.add_mutually_exclusive_group()
    every.add_argument('--model', type=Path, help='take the frame interval of this .ts model')
    every.add_argument(
        '--interval-s', type=positive(10.0),
        help='the frame interval [s] (default 0.1); > 0 and <= 10',  # groups add no range
    )  # fmt: skip
    p.add_argument(
        '--image-topic', help='sensor_msgs/Image or CompressedImage (default: the only)'
    )
    p.add_argument('--imu-topic', help='sensor_msgs/Imu (default: the only one)')
    p.add_argument(
        '--camera-info-topic', help='CameraInfo of the images (default: beside the image topic)'
    )
    p.add_argument(
        '--intrinsics', type=parse_intrinsics, metavar='FX,FY,CX,CY',
        help='the camera intrinsics in pixels of the images (instead of a CameraInfo topic)',
    )  # fmt: skip
    truth = p.add_mutually_exclusive_group()
    truth.add_argument(
        '--gt-topic', help='reference poses: nav_msgs/Odometry, geometry_msgs/PoseStamped or '
        'PoseWithCovarianceStamped (default: the only such topic)',
    )  # fmt: skip
    truth.add_argument('--gt-frame', help='reference poses: this child frame of /tf')
    p.add_argument(
        '--extrinsic', type=POSE_PART, nargs=7, metavar=('X', 'Y', 'Z', 'QX', 'QY', 'QZ', 'QW'),
        help='camera pose in base_link (default: from /tf_static)',
    )  # fmt: skip
    p.add_argument(
        '--imu-extrinsic', type=POSE_PART, nargs=7,
        metavar=('X', 'Y', 'Z', 'QX', 'QY', 'QZ', 'QW'),
        help='IMU pose in base_link; its rotation turns the samples into x forward, y left, '
        'z up (default: from /tf_static)',
    )  # fmt: skip
    p.add_argument(
        '--max-gap-s', type=Number(float, 0.0, 60.0), default=0.2,
        help='longest time between the reference poses a frame is interpolated between '
        '(default 0.2); frames in longer gaps are dropped',
    )  # fmt: skip
    p.add_argument('--overwrite', action='store_true', help='replace an earlier bag2kitti output')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_bag2kitti)


def _frame_interval_ns(args: argparse.Namespace) -> int:
    """Return the frame interval of ``--model``'s metadata, or ``--interval-s`` (0.1 s)."""
    if args.model is not None:
        from xirvio_ros.modelfile.load import read_metadata

        return int(round(float(read_metadata(args.model)[1]['frame_interval_s']) * 1e9))
    return int(round((args.interval_s or 0.1) * 1e9))


def _run_bag2kitti(args: argparse.Namespace) -> int:
    from xirvio_ros.bag.bag2kitti import Bag2KittiOptions, bag_to_kitti, KITTI_OUTPUT, TOOL
    from xirvio_ros.core.options import pose_option
    from xirvio_ros.files.checks import check_output
    from xirvio_ros.files.ownership import owned_by

    check_output(args.out, args.overwrite, [args.bag], replaceable=owned_by(TOOL, KITTI_OUTPUT))
    options = Bag2KittiOptions(
        interval_ns=_frame_interval_ns(args),
        image_topic=args.image_topic,
        imu_topic=args.imu_topic,
        camera_info_topic=args.camera_info_topic,
        intrinsics=args.intrinsics,
        gt_topic=args.gt_topic,
        gt_frame=args.gt_frame,
        t_base_cam=None if args.extrinsic is None else pose_option(args.extrinsic, '--extrinsic'),
        t_base_imu=(
            None if args.imu_extrinsic is None
            else pose_option(args.imu_extrinsic, '--imu-extrinsic')
        ),
        max_gap_ns=int(round(args.max_gap_s * 1e9)),
    )  # fmt: skip
    summary = bag_to_kitti(args.bag, args.out, options, args.overwrite, progress=not args.quiet)
    print('\n'.join(summary.lines()))
    return 0
