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
Option ranges, each declared once and used wherever the option is taken.

A :class:`Number` or :class:`Size` is the ``type=`` of its ``xirvio`` option (the CLI's parser
appends :meth:`Number.describe` to the option's ``--help``), :meth:`Number.check` checks the same
range in library options such as :class:`xirvio_ros.ros.play.PlayOptions`, and the node builds its
parameter descriptors from :attr:`Number.lo` and :attr:`Number.hi`. The ranges that more than
one of these share are the named constants below; options of one command only declare theirs at
the option.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass, replace
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import MAX_TRANSLATION_M, pose_from_xyz_quat_xyzw


@dataclass(frozen=True)
class Number:
    """
    An int or float accepted in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``).

    As an argparse ``type`` it returns the parsed number or raises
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

    def contains(self, value: Any) -> bool:
        """Return whether ``value`` is a number of this kind inside the range."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.kind is int and not isinstance(value, int):
            return False
        too_low = value <= self.lo if self.lo_open else value < self.lo
        return math.isfinite(value) and not too_low and value <= self.hi

    def reason(self, value: Any, name: str) -> str | None:
        """Return None when ``value`` is in range, else why not (naming ``name``)."""
        if self.contains(value):
            return None
        kind = 'an integer' if self.kind is int else 'a number'
        return f'{name} must be {kind} {self.describe()}, got {value!r}'

    def check(self, value: Any, name: str) -> None:
        """Raise :class:`XirvioError` when ``value`` is out of range."""
        reason = self.reason(value, name)
        if reason is not None:
            raise XirvioError(reason)

    def __call__(self, text: str) -> int | float:
        """Parse and check ``text`` (argparse ``type``)."""
        try:
            value = self.kind(text)
        except ValueError:
            kind = 'an integer' if self.kind is int else 'a number'
            message = f'expected {kind} {self.describe()}, got {text!r}'
            raise argparse.ArgumentTypeError(message) from None
        if not self.contains(value):
            raise argparse.ArgumentTypeError(f'must be {self.describe()}, got {text}')
        return value


@dataclass(frozen=True)
class Size:
    """An ``HxW`` text with each side in ``[lo, hi]``; as an argparse type it returns the text."""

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


def non_empty(text: str) -> str:
    """Return ``text``, refusing an empty one (argparse ``type`` of text options)."""
    if not text.strip():
        raise argparse.ArgumentTypeError('must not be empty; leave the option out for its default')
    return text


def sequence_reason(text: str) -> str | None:
    """
    Return None when ``text`` is a sequence name (``00``, ``my_drive``), else why it is not.

    A name is one folder name under ``sequences/`` and the stem of ``poses/NAME.txt``: never
    empty, ``.``, ``..`` or holding a ``/``, so that no path built from it leaves its folder.
    """
    if not text.strip():
        return 'a sequence name may not be empty'
    if text in ('.', '..') or '/' in text or '\\' in text or '\0' in text:
        return (
            f'{text!r} is a path, not a sequence name; give the name of a folder under '
            'sequences/, e.g. 00'
        )
    return None


def sequence_name(text: str) -> str:
    """Return ``text`` when it is a sequence name (argparse ``type`` of ``--seqs``)."""
    reason = sequence_reason(text)
    if reason is not None:
        raise argparse.ArgumentTypeError(reason)
    return text


def check_sequence_names(names: Sequence[str], option: str = '--seqs') -> None:
    """Raise :class:`XirvioError` naming ``option`` when one of ``names`` is no name."""
    for name in names:
        reason = sequence_reason(name)
        if reason is not None:
            raise XirvioError(f'{option}: {reason}')


def _identity(value: Any) -> Any:
    """Return what makes two entries of a list option the same: a path's resolved folder."""
    if not isinstance(value, Path):
        return value
    try:
        return value.expanduser().resolve()
    except (OSError, RuntimeError):  # a symlink loop: compare the absolute spelling
        return Path(os.path.abspath(value))


def repeated(values: Sequence[Any]) -> tuple[Any, Any] | None:
    """
    Return the first entry of ``values`` that repeats an earlier one, with that earlier one.

    Paths are the same when they resolve to the same file or folder (``D``, ``D/``, ``./D`` and
    a symlink to ``D``); other entries when they are equal. None when every entry is new.
    """
    seen: dict[Any, Any] = {}
    for value in values:
        key = _identity(value)
        if key in seen:
            return seen[key], value
        seen[key] = value
    return None


def _repeated_text(first: Any, again: Any) -> str:
    if str(first) == str(again):
        return f'{again} is given twice; give each once'
    return f'{first} and {again} are the same path; give each once'


def check_unique(values: Sequence[Any], option: str) -> None:
    """
    Raise :class:`XirvioError` when ``values`` (of the list option ``option``) repeat an entry.

    A list option that names a set (sequences, data roots, topics) would otherwise count a
    repeated entry twice: a sequence pooled twice into a score, a root trained on twice.
    """
    found = repeated(values)
    if found is not None:
        raise XirvioError(f'{option}: {_repeated_text(*found)}')


class UniqueList(argparse.Action):
    """
    The argparse ``action`` of list options that mean sets: a repeated entry is refused.

    With ``nargs`` (``+``, ``*``) the option stores its list, as argparse's ``store``; without,
    each use appends one entry, as ``append``. Either way the whole list is checked with
    :func:`repeated`, and a repeat is a usage error naming the option and the entry.
    """

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        """Store (or append) ``values`` after checking that no entry repeats."""
        if self.nargs is None:
            items = [*(getattr(namespace, self.dest, None) or []), values]
        else:
            items = list(values)
        found = repeated(items)
        if found is not None:
            raise argparse.ArgumentError(self, _repeated_text(*found))
        setattr(namespace, self.dest, items)


def integers(lo: int, hi: int) -> Number:
    """Return the integers ``lo..hi``."""
    return Number(int, lo, hi)


def positive(hi: float) -> Number:
    """Return the numbers ``> 0 and <= hi``."""
    return Number(float, 0.0, hi, lo_open=True)


#: Refinement iterations at inference (the CLI, replay, the node, eval).
ITERATIONS = integers(1, 64)
#: The node's ``iterations`` parameter: 0 stands for "as trained".
NODE_ITERATIONS = replace(ITERATIONS, lo=0)
#: Monte-Carlo noise samples per window.
MC_SAMPLES = integers(1, 64)
#: Adaptive iterations: the critic-score rise that counts as an improvement, and the iterations
#: without one before the refinement stops (the node and replay).
ADAPTIVE_THRESHOLD = Number(float, 0.0, 1e6)
ADAPTIVE_PATIENCE = integers(1, 64)


@dataclass(frozen=True)
class Adaptive:
    """
    Adaptive iterations: stop refining once the critic's best score has converged.

    The refinement stops when, for ``patience`` iterations in a row, no critic score has risen
    above the best one before them by more than ``threshold`` (critic score units); the
    iteration count is the cap (:mod:`xirvio_ros.modelfile.infer`). The defaults were chosen on the
    shipped model (``experiments/perf/iterations_table.py``: the fewest iterations, 8.5 of 16 on
    average, whose mean t_rel and r_rel over 05, 07 and 10 stay within 3 % of I = 16); the
    threshold is in the units of a model's critic scores, so another model wants its own.
    """

    #: A score must beat the best before it by more than this to count as an improvement.
    threshold: float = 1.0
    #: Iterations without an improvement before the refinement stops.
    patience: int = 5

    def describe(self) -> str:
        """Return the settings in words, e.g. ``threshold 1, patience 5``."""
        return f'threshold {self.threshold:g}, patience {self.patience}'


#: Seed of training and of the synthetic world.
SEED = integers(0, 2**32 - 1)
#: Seed of the inference noise; -1: a random seed each run (node and replay).
NOISE_SEED = integers(-1, 2**31 - 1)
#: An IMU gap (s) longer than this marks a step degraded.
MAX_IMU_GAP_S = Number(float, 0.001, 1.0)
#: One number of an ``[x, y, z, qx, qy, qz, qw]`` pose: metres and quaternion parts, finite.
POSE_PART = Number(float, -MAX_TRANSLATION_M, MAX_TRANSLATION_M)
#: ``xirvio play``: speed factor, subscribers to wait for, and how long (s).
PLAY_RATE = Number(float, 0.01, 1000.0)
WAIT_FOR_SUBSCRIBERS = integers(0, 10_000)
WAIT_TIMEOUT_S = positive(3600.0)
#: Image sizes written or read by the tools.
IMAGE_SIZE = Size(16, 4096)
#: Monte-Carlo repeats of an evaluation (noise seeds 0, 1, ...), and the best-of count of
#: ``xirvio bench convert``.
REPEATS = integers(1, 100)
#: The held-out last part of each sequence that ``xirvio calibrate`` fits to.
HELD_OUT = Number(float, 0.0, 1.0, lo_open=True)
#: Learning rate of training (``xirvio train``, ``xirvio bench learn``).
LEARNING_RATE = positive(1.0)

#: The node's parameters that can change at run time, with their ranges.
RUNTIME_PARAMETERS = {
    'iterations': NODE_ITERATIONS,
    'mc_samples': MC_SAMPLES,
    'adaptive_threshold': ADAPTIVE_THRESHOLD,
    'adaptive_patience': ADAPTIVE_PATIENCE,
}


def validate_parameter(name: str, value: Any) -> str | None:
    """Return None when ``value`` is acceptable for the node's parameter ``name``, else why not."""
    if name in RUNTIME_PARAMETERS:
        return RUNTIME_PARAMETERS[name].reason(value, name)
    if name == 'device':
        return None if value in ('auto', 'cpu', 'cuda') else 'device must be auto, cpu or cuda'
    if name == 'image_transport':
        return None if value in ('raw', 'compressed') else 'image_transport: raw or compressed'
    if name == 'max_imu_gap':
        return MAX_IMU_GAP_S.reason(value, 'max_imu_gap (s)')
    if name in ('extrinsic', 'imu_extrinsic'):
        return _pose_reason(name, value)
    if name in FRAME_PARAMETERS:
        return frame_reason(name, value)
    return None


#: The names of the seven numbers of a pose parameter or option.
POSE_FIELDS = ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw')
#: The node's frame-id parameters.
FRAME_PARAMETERS = ('odom_frame', 'base_frame')


def _pose_reason(name: str, value: Any) -> str | None:
    """Return why ``value`` is not ``[0.0]`` or seven finite pose numbers (None: it is)."""
    shape = f'{name} must be [0.0] (from TF) or [x, y, z, qx, qy, qz, qw]'
    if not isinstance(value, list | tuple) or len(value) not in (1, 7):
        count = len(value) if isinstance(value, list | tuple) else 'no list of'
        return f'{shape}, got {count} numbers'
    labels = [f'{name} {field}' for field in POSE_FIELDS] if len(value) == 7 else [name]
    for label, v in zip(labels, value, strict=True):
        if not POSE_PART.contains(v):
            return (
                f'{label} is {v!r}; expected a finite number from {POSE_PART.lo:g} to '
                f'{POSE_PART.hi:g} (metres, or a quaternion part)'
            )
    return None


def frame_reason(name: str, value: Any) -> str | None:
    """Return None when ``value`` can be the frame id ``name`` in TF, else why not."""
    if not isinstance(value, str) or not value.strip():
        return f'{name} must be a frame id such as odom or base_link, got {value!r}'
    if value != value.strip() or value.startswith('/'):
        return f'{name} {value!r}: a tf2 frame id has no leading slash or spaces'
    return None


def frame_parameters(odom_frame: str, base_frame: str) -> tuple[str, str]:
    """
    Return the node's ``(odom_frame, base_frame)`` after checking each and that they differ.

    Raises
    ------
    XirvioError
        Naming the parameter: an empty frame id, or the same frame twice (TF would publish
        ``base_link -> base_link``, which tf2 refuses).

    """
    for name, value in zip(FRAME_PARAMETERS, (odom_frame, base_frame), strict=True):
        reason = frame_reason(name, value)
        if reason is not None:
            raise XirvioError(f'{reason}; pass -p "{name}:=NAME"')
    if odom_frame == base_frame:
        raise XirvioError(
            f'odom_frame and base_frame are both {odom_frame!r}; the published pose is base_frame '
            'in odom_frame, so they must differ (defaults: odom and base_link)'
        )
    return odom_frame, base_frame


def pose_option(values: Sequence[float], option: str) -> NDArray[np.float64]:
    """
    Return the ``[4, 4]`` pose of a CLI option's ``X Y Z QX QY QZ QW``.

    Raises
    ------
    XirvioError
        Naming ``option`` for a quaternion that is not of unit norm
        (:func:`~xirvio_ros.core.geometry.rigid_pose`'s rule).

    """
    return pose_from_xyz_quat_xyzw(values, option)


def pose_parameter(name: str, values: Sequence[float]) -> NDArray[np.float64] | None:
    """
    Return the ``[4, 4]`` pose the node's parameter ``name`` gives; None for ``[0.0]`` (TF).

    ``values`` is ``[x, y, z, qx, qy, qz, qw]`` (a unit quaternion, by
    :func:`~xirvio_ros.core.geometry.rigid_pose`'s rule) or ``[0.0]``.

    Raises
    ------
    XirvioError
        For anything else, naming ``name`` and how to pass it.

    """
    values = list(values)
    hint = f'pass -p "{name}:=[x, y, z, qx, qy, qz, qw]"'
    reason = _pose_reason(name, values)
    if reason is None and len(values) == 1 and values[0] != 0.0:
        reason = f'{name}: a single number must be 0.0 (from TF), got {values[0]}'
    if reason is not None:
        raise XirvioError(f'{reason}; {hint}')
    if len(values) == 1:
        return None
    try:
        return pose_from_xyz_quat_xyzw(values, name)
    except XirvioError as exc:
        raise XirvioError(f'{exc}; {hint}') from None
