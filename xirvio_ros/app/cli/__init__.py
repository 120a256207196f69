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
The ``xirvio`` command: a thin parser over library functions.

Each subcommand calls one library function. Every numeric option is range-checked and every
error (a :class:`XirvioError`, an ``OSError``, a bad argument) becomes one line on stderr and exit
status 1, without a traceback; see :mod:`xirvio_ros.app.cli.args`.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from xirvio_ros import __version__
from xirvio_ros.app.cli import args as cliargs
from xirvio_ros.app.cli import bench, data, learn, run
from xirvio_ros.app.cli.args import (
    parse_frame_range,
    parse_intrinsics,
    parse_size,
    Parser,
    run_command,
    subcommand_options,
    TRACEBACK_ENV,
    UsageError,
)


__all__ = [
    'build_parser',
    'main',
    'parse_frame_range',
    'parse_intrinsics',
    'parse_size',
    'Parser',
    'run_command',
    'subcommand_options',
    'TRACEBACK_ENV',
    'UsageError',
]


def build_parser() -> argparse.ArgumentParser:
    """Return the ``xirvio`` argument parser."""
    parser = cliargs.Parser(prog='xirvio', description='XIRVIO visual-inertial odometry tools')
    parser.add_argument('--version', action='version', version=f'xirvio {__version__}')
    sub = parser.add_subparsers(dest='command', required=True)
    data.add_synth(sub)
    data.add_kitti2bag(sub)
    data.add_euroc2bag(sub)
    data.add_bag2kitti(sub)
    learn.add_model_info(sub)
    learn.add_train(sub)
    learn.add_export(sub)
    learn.add_calibrate(sub)
    learn.add_eval(sub)
    run.add_replay(sub)
    run.add_play(sub)
    run.add_demo(sub)
    bench.add_bench(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``xirvio``; returns the exit status (:func:`~xirvio_ros.app.cli.args.run_command`)."""
    return cliargs.main(build_parser(), argv)
