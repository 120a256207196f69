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
Argument checks and the one error path of the ``xirvio`` command.

- :data:`LIMITS` states the accepted range of every numeric and size option, by subcommand.
  :func:`apply_limits` installs them as the options' argparse types and appends each range to
  the option's ``--help`` text, so a value outside is refused before any work starts.
- :class:`Parser` reports a bad argument as one line and exit status 1, like every other error
  (``--help`` and ``--version`` still exit 0).
- :func:`check_outputs` is the fail-fast output check of the tools that take ``--overwrite``.
- :func:`run` runs a subcommand: a :class:`~xirvio_ros.errors.XirvioError`, an ``OSError``
  (permission, disk full, a parent that is a file) or any other failure becomes one line on
  stderr and exit status 1; Ctrl-C, SIGTERM and SIGHUP clean up and exit ``128 + signal``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import os
import sqlite3
import sys
from typing import Any, NoReturn

from xirvio_ros.errors import XirvioError
from xirvio_ros.fsutil import (
    check_folder,
    check_not_input,
    check_output,
    describe_os_error,
    signals_interrupt,
    Terminated,
)


#: Set to 1 to see the traceback of an unexpected error instead of its one-line summary.
TRACEBACK_ENV = 'XIRVIO_TRACEBACK'
_SEED_MAX = 2**32 - 1


class UsageError(Exception):
    """A bad command line, as the one line to print."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors become :class:`UsageError` (one line, exit status 1)."""

    def error(self, message: str) -> NoReturn:
        """Raise :class:`UsageError` with ``PROG: error: MESSAGE``."""
        raise UsageError(f'{self.prog}: error: {message} (see {self.prog} --help)')


@dataclass(frozen=True)
class Number:
    """
    An int or float option accepted in ``[lo, hi]`` (or an open end, with ``lo_open``).

    Used as the option's argparse ``type``: returns the parsed number, or raises
    :class:`argparse.ArgumentTypeError` naming the range.
    """

    kind: type
    lo: float
    hi: float
    lo_open: bool = False

    def describe(self) -> str:
        """Return the range as text, e.g. ``1..4096`` or ``> 0 and <= 1``."""
        if self.kind is int:
            return f'{self.lo:d}..{self.hi:d}'
        low = f'> {self.lo:g}' if self.lo_open else f'>= {self.lo:g}'
        return f'{low} and <= {self.hi:g}'

    def __call__(self, text: str) -> int | float:
        """Parse and check ``text``."""
        try:
            value = self.kind(text)
        except ValueError:
            kind = 'an integer' if self.kind is int else 'a number'
            message = f'expected {kind} {self.describe()}, got {text!r}'
            raise argparse.ArgumentTypeError(message) from None
        too_low = value <= self.lo if self.lo_open else value < self.lo
        if not math.isfinite(value) or too_low or value > self.hi:
            raise argparse.ArgumentTypeError(f'must be {self.describe()}, got {text}')
        return value


@dataclass(frozen=True)
class Size:
    """An ``HxW`` option with each side in ``[lo, hi]``; returns the text unchanged."""

    lo: int
    hi: int

    def describe(self) -> str:
        """Return the range as text."""
        return f'each side {self.lo}..{self.hi}'

    def __call__(self, text: str) -> str:
        """Check ``text``."""
        parts = text.lower().split('x')
        if len(parts) != 2 or not all(p.isdigit() for p in parts):
            raise argparse.ArgumentTypeError(
                f'expected HEIGHTxWIDTH such as 256x512, got {text!r}'
            )
        if not all(self.lo <= int(p) <= self.hi for p in parts):
            raise argparse.ArgumentTypeError(f'{text}: {self.describe()}')
        return text


def _int(lo: int, hi: int) -> Number:
    return Number(int, lo, hi)


def _float(lo: float, hi: float, lo_open: bool = True) -> Number:
    return Number(float, lo, hi, lo_open)


_SEED = _int(0, _SEED_MAX)
_ITERATIONS = _int(1, 64)  # the node's range (runtime.ros_messages.RUNTIME_RANGES)
_IMAGE = Size(16, 4096)
_POSE = Number(float, -1e6, 1e6, lo_open=False)  # metres and quaternion parts: finite

#: Accepted ranges by subcommand and option (argparse ``dest``).
LIMITS: dict[str, dict[str, Callable[[str], Any]]] = {
    'synth': {
        'frames': _int(2, 100_000),
        'size': _IMAGE,
        'seed': _SEED,
        'first_frame': _int(0, 10_000_000),
        'random_degradations': _int(0, 10_000),
    },
    'kitti2bag': {'resize': Size(8, 4096)},
    'train': {
        'flow_size': Size(8, 1024),
        'iterations': _ITERATIONS,
        'batch': _int(1, 4096),
        'lr': _float(0.0, 1.0),
        'dropout': Number(float, 0.0, 0.95),
        'epochs': _int(1, 1_000_000),
        'max_steps': _int(1, 1_000_000_000),
        'minutes': _float(0.0, 1_000_000.0),
        'seed': _SEED,
        'checkpoint_every': _int(1, 1_000_000_000),
        'critic_rank': _float(0.0, 1e6, lo_open=False),
        'pose_bias': _float(0.0, 1e6, lo_open=False),
        'critic_stage': _int(0, 1_000_000),
        'critic_stage_lr': _float(0.0, 1.0),
    },
    'eval': {'iterations': _ITERATIONS, 'repeats': _int(1, 100)},
    'replay': {
        'iterations': _ITERATIONS,
        'samples': _int(1, 64),
        'seed': _int(-1, _SEED_MAX),
        'extrinsic': _POSE,
        'imu_extrinsic': _POSE,
    },
    'play': {
        'rate': Number(float, 0.01, 1000.0),
        'wait_for_subscribers': _int(0, 10_000),
        'wait_timeout': Number(float, 0.0, 86_400.0),
    },
    'demo': {'minutes': _float(0.0, 10_000.0)},
    'bench': {
        'frames': _int(2, 1000),  # runtime: this many images at the model's size, in memory
        'size': _IMAGE,
        'repeats': _int(1, 100),
        'minutes': _float(0.0, 100_000.0),
        'lr': _float(0.0, 1.0),
    },
}


def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Return the subcommand parsers of ``parser`` by name."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def apply_limits(parser: argparse.ArgumentParser) -> None:
    """Install :data:`LIMITS` as option types and state each range in its ``--help``."""
    for name, sub in subparsers(parser).items():
        limits = LIMITS.get(name, {})
        for action in sub._actions:
            check = limits.get(action.dest)
            if check is None:
                continue
            action.type = check
            text = check.describe()  # type: ignore[attr-defined]
            action.help = f'{action.help}; {text}' if action.help else text


#: The input arguments of each tool that takes ``--overwrite``: its output may not touch them.
INPUTS = {
    'synth': ('trajectory', 'imu'),
    'kitti2bag': ('source', 'raw_root', 'imu_calib'),
    'replay': ('bag', 'model'),
    'export': ('checkpoint',),
}


#: Folders that other tools write into (they may exist): their parent must be a writable folder.
WRITTEN = {
    'train': ('out',),
    'eval': ('out',),
    'replay': ('plots',),
    'demo': ('out',),
}


def check_outputs(args: argparse.Namespace) -> None:
    """
    Fail fast: check every output of the chosen subcommand before it does any work.

    The output of a tool with ``--overwrite`` may not exist without it, may replace only an
    earlier output of the same tool, and may not be, contain or sit inside one of the tool's
    inputs (:data:`INPUTS`), nor may the plots of replay or the report of eval; every output
    needs a writable folder.
    """
    scoring = args.command == 'eval' and getattr(args, 'model', None) is None  # writes nothing
    for name in () if scoring else WRITTEN.get(args.command, ()):
        if getattr(args, name, None) is not None:
            check_folder(getattr(args, name))
    if args.command == 'bench' and args.what == 'learn':  # the other benchmarks write to /tmp
        check_folder(args.out)
    names = INPUTS.get(args.command, ())
    inputs = [getattr(args, n) for n in names if getattr(args, n, None) is not None]
    if args.command == 'replay' and getattr(args, 'plots', None) is not None:
        check_not_input(args.plots, inputs)
    if args.command == 'eval' and not scoring:
        check_not_input(args.out, [*args.data, args.model], only_same=True)  # adds files only
    out = getattr(args, 'out', None)
    if not names or out is None or not hasattr(args, 'overwrite'):
        return
    if args.command == 'export':
        from xirvio_ros.export import check_model_output

        check_model_output(out, args.overwrite, tuple(inputs))
        return
    if args.command == 'synth':
        from xirvio_ros.synth.sequence import earlier_output as replaceable
    else:
        from xirvio_ros.bag.kitti2bag import earlier_bag as replaceable
    check_output(out, args.overwrite, inputs, replaceable=replaceable)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout replaced by an object without a descriptor
        pass


def _one_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__


def main(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` with ``parser`` and :func:`run` the subcommand; return the exit status."""
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 1
    return run(args)


def run(args: argparse.Namespace) -> int:
    """Run the chosen subcommand; return its exit status (see the module doc)."""
    where = f'xirvio {args.command}'
    try:
        with signals_interrupt():
            check_outputs(args)
            return int(args.func(args))
    except XirvioError as exc:
        message = _one_line(exc)
    except BrokenPipeError:  # stdout went to `head` or a closed pager: stop quietly, as cat does
        _silence_stdout()
        return 128 + 13  # SIGPIPE
    except (OSError, sqlite3.Error) as exc:
        message = describe_os_error(exc)
    except MemoryError:
        message = 'out of memory; try smaller sizes or fewer frames'
    except Terminated as exc:
        print(f'{where}: stopped by {exc}; nothing half-written was left', file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print(f'{where}: interrupted; nothing half-written was left', file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line for the user, the traceback on request
        if os.environ.get(TRACEBACK_ENV):
            raise
        message = (
            f'internal error {type(exc).__name__}: {_one_line(exc)} (please report it; '
            f'{TRACEBACK_ENV}=1 shows the traceback)'
        )
    print(f'{where}: error: {message}', file=sys.stderr)
    return 1


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``HxW`` (e.g. ``256x512``) into ``(height, width)``."""
    parts = text.lower().split('x')
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise XirvioError(f'size {text!r}: expected HEIGHTxWIDTH such as 256x512')
    return int(parts[0]), int(parts[1])


def parse_frame_range(text: str) -> tuple[int | None, int | None]:
    """Parse ``START:STOP`` (Python slice; either may be empty, STOP exclusive)."""
    start, sep, stop = text.partition(':')
    try:
        if not sep:
            raise ValueError(text)
        return (int(start) if start else None, int(stop) if stop else None)
    except ValueError as exc:
        raise XirvioError(
            f'frame range {text!r}: expected START:STOP such as 0:100 or 50: (STOP exclusive)'
        ) from exc
