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

"""Running commands: ``xirvio replay`` (a bag through the runtime), ``play`` and ``demo``."""

from __future__ import annotations

import argparse
from pathlib import Path

from xirvio_ros.app.cli.args import parse_intrinsics
from xirvio_ros.core.names import KITTI_TRUTH_TOPIC, ODOM_TOPIC, TF_TOPIC, WEIGHTS_TOPIC
from xirvio_ros.core.options import (
    Adaptive,
    ADAPTIVE_PATIENCE,
    ADAPTIVE_THRESHOLD,
    ITERATIONS,
    MC_SAMPLES,
    NOISE_SEED,
    PLAY_RATE,
    pose_option,
    POSE_PART,
    positive,
    UniqueList,
    WAIT_FOR_SUBSCRIBERS,
    WAIT_TIMEOUT_S,
)


def add_replay(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'replay',
        help='replay a bag through the node runtime (no ROS) and score it',
        description='Read BAG in stamp order through the same runtime as vio_node, write '
        f'{ODOM_TOPIC}, {WEIGHTS_TOPIC} and {TF_TOPIC} to a new bag, and print t_rel/r_rel '
        "against the bag's ground truth.",
    )
    p.add_argument('bag', type=Path, help='a rosbag2 folder (e.g. from xirvio kitti2bag)')
    p.add_argument('--model', type=Path, required=True, help='an exported .ts model')
    p.add_argument('-o', '--out', type=Path, help='output bag folder')
    p.add_argument('--iterations', type=ITERATIONS, help='I (default: as trained)')
    p.add_argument('--samples', type=MC_SAMPLES, default=1, help='Monte-Carlo samples per frame')
    p.add_argument(
        '--adaptive',
        action='store_true',
        help="stop each window's iterations once the critic has converged (--iterations is "
        'the cap), as vio_node -p adaptive_iterations:=true',
    )
    p.add_argument(
        '--adaptive-threshold', type=ADAPTIVE_THRESHOLD, default=Adaptive.threshold,
        help=f'--adaptive: a critic-score rise above this counts as an improvement '
        f'(default {Adaptive.threshold:g})',
    )  # fmt: skip
    p.add_argument(
        '--adaptive-patience', type=ADAPTIVE_PATIENCE, default=Adaptive.patience,
        help=f'--adaptive: iterations without an improvement before it stops (default '
        f'{Adaptive.patience})',
    )  # fmt: skip
    p.add_argument('--device', default='auto', help='auto, cpu or cuda')
    p.add_argument(
        '--torchscript-iterations', action='store_true',
        help="run G_T's iterations in the model file's TorchScript instead of the compiled kernel",
    )  # fmt: skip
    p.add_argument(
        '--no-rest-detection', action='store_true',
        help='do not hold the pose at rest nor learn the gyro bias there (the model alone)',
    )  # fmt: skip
    p.add_argument('--image-topic', help='default: the one sensor_msgs/Image topic')
    p.add_argument('--imu-topic', help='default: the one sensor_msgs/Imu topic')
    p.add_argument(
        '--camera-info-topic',
        help='sensor_msgs/CameraInfo of the images (default: camera_info beside the image topic)',
    )
    p.add_argument(
        '--intrinsics',
        type=parse_intrinsics,
        metavar='FX,FY,CX,CY',
        help='the camera intrinsics in pixels of the images (instead of a CameraInfo topic)',
    )
    p.add_argument(
        '--gt-topic',
        default=KITTI_TRUTH_TOPIC,
        help="ground truth (nav_msgs/Odometry or a pose topic; default: kitti2bag's)",
    )
    p.add_argument(
        '--extrinsic', type=POSE_PART, nargs=7, metavar=('X', 'Y', 'Z', 'QX', 'QY', 'QZ', 'QW'),
        help='camera pose in base_link (default: from /tf_static, else identity)',
    )  # fmt: skip
    p.add_argument(
        '--imu-extrinsic', type=POSE_PART, nargs=7,
        metavar=('X', 'Y', 'Z', 'QX', 'QY', 'QZ', 'QW'),
        help='IMU pose in base_link; its rotation turns the samples into x forward, y left, '
        'z up (default: from /tf_static, else identity)',
    )  # fmt: skip
    p.add_argument(
        '--plots', type=Path, default=Path('replay_plots'), help='plots folder (replay_plots)'
    )
    p.add_argument(
        '--overwrite',
        action='store_true',
        help='replace an existing --out (and --plots) written by replay',
    )
    p.add_argument(
        '--seed',
        type=NOISE_SEED,
        default=0,
        help='noise seed, as vio_node -p seed:=N (default 0; -1: random), so both agree',
    )
    p.add_argument(
        '--allow-empty', action='store_true',
        help='exit 0 when the bag gives no estimate (without it: exit 1, with the reasons)',
    )  # fmt: skip
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_replay)


def _run_replay(args: argparse.Namespace) -> int:
    from xirvio_ros.bag.plots import write_plots
    from xirvio_ros.bag.replay import replay

    imu_pose = (
        None if args.imu_extrinsic is None else pose_option(args.imu_extrinsic, '--imu-extrinsic')
    )
    summary = replay(
        args.bag,
        args.model,
        args.out,
        iterations=args.iterations,
        samples=args.samples,
        device=args.device,
        native_iterations=not args.torchscript_iterations,
        rest_detection=not args.no_rest_detection,
        image_topic=args.image_topic,
        imu_topic=args.imu_topic,
        truth_topic=args.gt_topic,
        t_base_cam=None if args.extrinsic is None else pose_option(args.extrinsic, '--extrinsic'),
        r_base_imu=None if imu_pose is None else imu_pose[:3, :3],
        overwrite=args.overwrite,
        progress=not args.quiet,
        seed=None if args.seed < 0 else args.seed,
        camera_info_topic=args.camera_info_topic,
        intrinsics=args.intrinsics,
        adaptive=(
            Adaptive(args.adaptive_threshold, args.adaptive_patience) if args.adaptive else None
        ),
    )
    print('\n'.join(summary.lines()))
    if not summary.estimates and not args.allow_empty:
        from xirvio_ros.core.errors import XirvioError

        raise XirvioError(
            f'{args.bag}: {summary.empty_line()}; pass --allow-empty to accept an empty result'
        )
    if args.plots is not None and summary.estimates and summary.truth:
        write_plots(args.plots, summary, args.overwrite, (args.bag, args.model))
        print(f'  plots in {args.plots}')
    return 0


def add_play(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'play',
        help='publish a bag through rclpy (for machines without ros2 bag play)',
        description="Publish BAG over DDS as the recorded CDR bytes, with each topic's recorded "
        'QoS and timing. Needs rclpy (a Jazzy install or pip install -r requirements-ros.txt).',
    )
    p.add_argument('bag', type=Path, help='a rosbag2 folder (mcap or sqlite3)')
    p.add_argument(
        '--rate', type=PLAY_RATE, default=1.0, help='speed factor in [0.01, 1000] (1.0)'
    )
    p.add_argument('--clock', action='store_true', help='publish /clock (for use_sim_time)')
    p.add_argument('--loop', action='store_true', help='play again from the start until stopped')
    p.add_argument(
        '--topics', nargs='+', action=UniqueList, default=[], help='play only these topics'
    )
    p.add_argument(
        '--wait-for-subscribers',
        type=WAIT_FOR_SUBSCRIBERS,
        default=0,
        metavar='N',
        help='start once the played topics together have N matched subscriptions '
        '(vio_node counts 2: image and imu)',
    )
    p.add_argument(
        '--wait-timeout', type=WAIT_TIMEOUT_S, default=30.0, help='seconds to wait for them (30)'
    )
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=_run_play)


def _run_play(args: argparse.Namespace) -> int:
    from xirvio_ros.ros.play import PlayOptions, require_rclpy, run_play

    options = PlayOptions(
        rate=args.rate,
        clock=args.clock,
        loop=args.loop,
        topics=tuple(args.topics),
        wait_for_subscribers=args.wait_for_subscribers,
        wait_timeout_s=args.wait_timeout,
        progress=not args.quiet,
    )
    require_rclpy('xirvio play')
    return run_play(args.bag, options)


def add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'demo',
        help='synthesise, convert, train, export and replay, end to end (a few minutes)',
    )
    p.add_argument('--out', type=Path, default=Path('demo_out'), help='data, run and plots')
    p.add_argument(
        '--minutes', type=positive(10_000.0), default=3.0, help='training wall time (default 3)'
    )
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.set_defaults(func=_run_demo)


def _run_demo(args: argparse.Namespace) -> int:
    from xirvio_ros.app.demo import DemoConfig, run_demo

    cfg = DemoConfig(out=args.out, train_minutes=args.minutes, progress=not args.quiet)
    print('\n'.join(run_demo(cfg)))
    return 0
