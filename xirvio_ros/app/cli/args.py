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

- Every numeric and size option declares its range at the option, as its argparse ``type``
  (a :class:`~xirvio_ros.core.options.Number` or :class:`~xirvio_ros.core.options.Size`): a value
  outside is refused before any work starts. :class:`Parser` appends each range to the option's
  ``--help`` text.
- :class:`Parser` reports a bad argument as one line and exit status 1, like every other error
  (``--help`` and ``--version`` still exit 0).
- :func:`check_outputs` is the fail-fast output check of the tools that take ``--overwrite``.
- :func:`run` runs a subcommand: a :class:`~xirvio_ros.core.errors.XirvioError`, an ``OSError``
  (permission, disk full, a parent that is a file) or any other failure becomes one line on
  stderr and exit status 1; Ctrl-C, SIGTERM and SIGHUP clean up and exit ``128 + signal``.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
import os
import sqlite3
import sys
from typing import Any, NoReturn

from xirvio_ros.app.signals import signals_interrupt, Terminated
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.checks import check_apart, check_folder, check_not_input, check_output
from xirvio_ros.files.ownership import owned_by
from xirvio_ros.files.text import describe_os_error


#: Set to 1 to see the traceback of an unexpected error instead of its one-line summary.
TRACEBACK_ENV = 'XIRVIO_TRACEBACK'


class UsageError(Exception):
    """A bad command line, as the one line to print."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors become :class:`UsageError` (one line, exit status 1)."""

    def add_argument(self, *args: Any, **kwargs: Any) -> argparse.Action:
        """Add an option; a ranged ``type`` states its range at the end of the ``--help`` text."""
        describe = getattr(kwargs.get('type'), 'describe', None)
        if describe is not None:
            help_text = kwargs.get('help')
            kwargs['help'] = f'{help_text}; {describe()}' if help_text else describe()
        return super().add_argument(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        """Raise :class:`UsageError` with ``PROG: error: MESSAGE``."""
        raise UsageError(f'{self.prog}: error: {message} (see {self.prog} --help)')


def subcommand_options(
    parser: argparse.ArgumentParser,
) -> Iterator[tuple[str, tuple[str, ...], argparse.Action]]:
    """
    Yield ``(command, option strings, action)`` for every option of every subcommand of ``parser``.

    In the order ``--help`` lists them, ``-h`` included; a positional argument comes with no
    option strings. argparse keeps the list in a private attribute: this is the one place that
    reads it.
    """
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command, sub in action.choices.items():
                for option in sub._actions:
                    yield command, tuple(option.option_strings), option


#: The input arguments of each tool that writes: its outputs may not be, contain or sit inside
#: any of them (a list argument, such as ``--data``, counts each entry).
INPUTS = {
    'synth': ('trajectory', 'imu'),
    'kitti2bag': ('source', 'raw_root', 'imu_calib'),
    'replay': ('bag', 'model'),
    'export': ('checkpoint',),
    'calibrate': ('model', 'data', 'cache'),
    'train': ('data', 'cache'),
    'eval': ('data', 'model', 'cache'),
}


#: Folders that other tools write into (they may exist): their parent must be a writable folder.
WRITTEN = {
    'train': ('out',),
    'eval': ('out',),
    'replay': ('plots',),
    'demo': ('out',),
}


#: The outputs of each command that writes more than one: none may hold another.
OUTPUTS = {'replay': ('out', 'plots')}


#: What the folder output of each tool under the ownership rule is (see files.ownership.not_owned).
OWNED = {
    'synth': 'a KITTI layout',
    'kitti2bag': 'a rosbag2 folder',
    'replay': 'a rosbag2 folder',
    'eval': 'an evaluation folder',
}


def _inputs(args: argparse.Namespace) -> list[str | os.PathLike[str]]:
    found: list[str | os.PathLike[str]] = []
    for name in INPUTS.get(args.command, ()):
        value = getattr(args, name, None)
        if isinstance(value, (list, tuple)):
            found += [v for v in value if v is not None]
        elif value is not None:
            found.append(value)
    return found


def check_outputs(args: argparse.Namespace) -> None:
    """
    Fail fast: check every output of the chosen subcommand before it does any work.

    No output may be, contain or sit inside one of the tool's inputs (:data:`INPUTS`), nor
    another output of the same command (:data:`OUTPUTS`). The output of a tool with
    ``--overwrite`` may not exist without it and may replace only an earlier output of the
    same tool, marked as such (:func:`~xirvio_ros.files.ownership.not_owned`); every output needs a
    writable folder.
    """
    scoring = args.command == 'eval' and getattr(args, 'model', None) is None  # writes nothing
    if scoring:
        return
    for name in WRITTEN.get(args.command, ()):
        if getattr(args, name, None) is not None:
            check_folder(getattr(args, name))
    if args.command == 'bench' and args.what == 'learn':  # the other benchmarks write to /tmp
        check_folder(args.out)
    inputs = _inputs(args)
    written = {f'--{n}': getattr(args, n, None) for n in OUTPUTS.get(args.command, ())}
    check_apart(written)
    if args.command == 'replay' and getattr(args, 'plots', None) is not None:
        from xirvio_ros.bag.plots import check_plots

        check_plots(args.plots, args.overwrite, inputs)
    out = getattr(args, 'out', None)
    if out is None or not INPUTS.get(args.command):
        return
    check_not_input(out, inputs)
    if args.command in ('export', 'calibrate'):
        from xirvio_ros.learning.export import check_model_output

        check_model_output(out, args.overwrite, tuple(inputs))
    elif args.command in OWNED:
        check_output(
            out, args.overwrite, inputs, replaceable=owned_by(args.command, OWNED[args.command]),
            empty_ok=args.command == 'eval',
        )  # fmt: skip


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
    return run_command(args)


def run_command(args: argparse.Namespace) -> int:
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


def parse_intrinsics(text: str) -> tuple[float, float, float, float]:
    """Parse ``fx,fy,cx,cy``: four finite numbers, the focal lengths > 0 (``--intrinsics``)."""
    from xirvio_ros.core.camera import pinhole_k

    try:
        return pinhole_k(text.split(','), 'intrinsics')
    except XirvioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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
