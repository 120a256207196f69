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
Where the camera and the IMU sit in the base frame: one resolver for the node and for replay.

Each of the two comes from a parameter (or a command-line option) when one is given, else from
a :data:`Lookup` of ``base_frame -> frame``: the node's looks into its TF buffer, replay's
(:func:`static_lookup`) chains through the bag's ``/tf_static``. The resolver only decides and
records; what to do while it waits is its caller's: the node holds images back until
:meth:`ExtrinsicResolver.resolve` returns True and logs :meth:`ExtrinsicResolver.wait_warning`;
replay resolves once, from the whole ``/tf_static``, and takes what stays unknown as the
identity, with a warning of its own.

Of the IMU only the rotation is used: the samples are turned by it into the model's convention
(x forward, y left, z up).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import (
    se3_inverse,
)


#: ``(parent, child) -> T_parent_child`` ``[4, 4]``, or None while it is unknown.
Lookup = Callable[[str, str], NDArray[np.float64] | None]

#: The node's parameter for the camera pose, as its messages spell it.
EXTRINSIC_HINT = 'extrinsic:=[x, y, z, qx, qy, qz, qw]'
#: The same for the IMU pose.
IMU_EXTRINSIC_HINT = 'imu_extrinsic:=[x, y, z, qx, qy, qz, qw]'
#: The sources before anything is known, and when the IMU is used as received.
WAITING = 'waiting for TF'
IMU_AS_RECEIVED = 'as received (taken as x forward, y left, z up)'


def _numbers(values: NDArray[np.float64]) -> str:
    return '(' + ', '.join(f'{v:.6g}' for v in values) + ')'


#: A pose's 3x3 part may be this far (max abs of ``R R^T - I``) from a rotation.
ROTATION_TOLERANCE = 1e-3


def check_rigid(pose: ArrayLike, where: str) -> NDArray[np.float64]:
    """
    Return ``pose`` as ``[4, 4]`` float64 if it is a finite rigid transform.

    Raises
    ------
    XirvioError
        ``WHERE: ...`` when it holds NaN or infinite values, or its 3x3 part is not a rotation.

    """
    p = np.array(pose, dtype=np.float64)
    if p.shape != (4, 4) or not np.all(np.isfinite(p)):
        raise XirvioError(f'{where}: not a finite 4x4 transform (it holds NaN or infinity)')
    rot = p[:3, :3]
    if np.abs(rot @ rot.T - np.eye(3)).max() > ROTATION_TOLERANCE or np.linalg.det(rot) < 0:
        raise XirvioError(
            f'{where}: its 3x3 part is not a rotation (rows {_numbers(rot[0])}, '
            f'{_numbers(rot[1])}, {_numbers(rot[2])})'
        )
    return p


def chain(
    transforms: dict[tuple[str, str], NDArray[np.float64]], parent: str, child: str
) -> NDArray[np.float64] | None:
    """Return ``T_parent_child`` through any chain of ``transforms`` (either way), or None."""
    if parent == child:
        return np.eye(4)
    edges: dict[str, list[tuple[str, NDArray[np.float64]]]] = {}
    for (a, b), t in transforms.items():
        edges.setdefault(a, []).append((b, t))
        edges.setdefault(b, []).append((a, se3_inverse(t)))
    todo, seen = [(parent, np.eye(4))], {parent}
    while todo:
        frame, t_parent_frame = todo.pop(0)
        for nxt, t in edges.get(frame, []):
            if nxt in seen:
                continue
            if nxt == child:
                return t_parent_frame @ t
            seen.add(nxt)
            todo.append((nxt, t_parent_frame @ t))
    return None


def static_lookup(transforms: dict[tuple[str, str], NDArray[np.float64]]) -> Lookup:
    """Return a :data:`Lookup` that chains through ``transforms`` (a ``/tf_static`` set)."""

    def lookup(parent: str, child: str) -> NDArray[np.float64] | None:
        return chain(transforms, parent, child)

    return lookup


class ExtrinsicResolver:
    """
    The camera pose ``t_base_cam`` and the IMU rotation ``r_base_imu`` in ``base_frame``.

    A pose given to the constructor (from a parameter or an option) wins: it is never looked
    up. :meth:`resolve` looks up what is still unknown and returns True once everything needed
    is known; each call that returns False counts in :attr:`held_back`. The IMU is needed
    unless ``imu_from_lookup`` is False (no lookup can have it: then its samples are used as
    received and :attr:`r_base_imu` stays None).

    Attributes
    ----------
    t_base_cam
        ``[4, 4]`` camera pose in ``base_frame``, None while unknown.
    r_base_imu
        ``[3, 3]`` IMU orientation in ``base_frame``, None while unknown (or unused).
    camera_source, imu_source
        Where each came from, for diagnostics: ``parameter`` / ``imu_extrinsic parameter``,
        ``TF base -> frame``, :data:`WAITING`, or :data:`IMU_AS_RECEIVED`.
    held_back
        How many :meth:`resolve` calls returned False.
    resolved_now
        What the last :meth:`resolve` call found: ``camera`` and/or ``IMU`` (to log it once).

    """

    def __init__(
        self,
        base_frame: str,
        t_base_cam: NDArray[np.float64] | None = None,
        t_base_imu: NDArray[np.float64] | None = None,
        warn_after_s: float = 5.0,
        *,
        imu_from_lookup: bool = True,
    ) -> None:
        """Start with the poses given as parameters (None: to be looked up)."""
        self.base_frame = base_frame
        self.warn_after_s = warn_after_s
        self.t_base_cam = None if t_base_cam is None else np.array(t_base_cam, dtype=np.float64)
        self.r_base_imu = None
        if t_base_imu is not None:
            self.r_base_imu = np.array(t_base_imu, dtype=np.float64)[:3, :3].copy()
        self._imu_needed = t_base_imu is None and imu_from_lookup
        self.camera_source = 'parameter' if t_base_cam is not None else WAITING
        if t_base_imu is not None:
            self.imu_source = 'imu_extrinsic parameter'
        else:
            self.imu_source = WAITING if imu_from_lookup else IMU_AS_RECEIVED
        self.held_back = 0
        self.resolved_now: tuple[str, ...] = ()
        self._camera_frame: str | None = None
        self._imu_frame: str | None = None
        self._waiting_since_s: float | None = None
        self._warned = False

    @property
    def done(self) -> bool:
        """Return whether everything needed is known."""
        return self.t_base_cam is not None and not self._imu_needed

    def resolve(
        self, lookup: Lookup, camera_frame: str | None, imu_frame: str | None, now_s: float
    ) -> bool:
        """
        Look up what is still unknown; True once everything needed is known.

        Parameters
        ----------
        lookup
            ``(parent, child) -> T_parent_child`` or None.
        camera_frame
            The images' frame id (None: no image yet).
        imu_frame
            The IMU messages' frame id (None or empty: no IMU message yet).
        now_s
            Seconds on any steady clock (for :meth:`wait_warning`).

        """
        found = []
        if self.t_base_cam is None and camera_frame is not None:
            self._camera_frame = camera_frame
            t_base_cam = lookup(self.base_frame, camera_frame)
            if t_base_cam is not None:
                where = f'TF {self.base_frame} -> {camera_frame}'
                self.t_base_cam = check_rigid(t_base_cam, where)
                self.camera_source = f'TF {self.base_frame} -> {camera_frame}'
                found.append('camera')
        if self._imu_needed and imu_frame:
            self._imu_frame = imu_frame
            t_base_imu = lookup(self.base_frame, imu_frame)
            if t_base_imu is not None:
                checked = check_rigid(t_base_imu, f'TF {self.base_frame} -> {imu_frame}')
                self.r_base_imu = checked[:3, :3].copy()
                self._imu_needed = False
                self.imu_source = f'TF {self.base_frame} -> {imu_frame}'
                found.append('IMU')
        self.resolved_now = tuple(found)
        if self.done:
            return True
        self.held_back += 1
        if self._waiting_since_s is None:
            self._waiting_since_s = now_s
        return False

    def waiting_for(self) -> list[str]:
        """Return what is still unknown: ``camera`` and/or ``IMU``."""
        return (['camera'] if self.t_base_cam is None else []) + (
            ['IMU'] if self._imu_needed else []
        )

    def missing(self) -> list[str]:
        """Return the frames still unknown (a placeholder where no message named one yet)."""
        names = [] if self.t_base_cam is not None else [self._camera_frame or 'the camera frame']
        if self._imu_needed:
            names.append(self._imu_frame or 'the IMU frame')
        return names

    def waited_s(self, now_s: float) -> float:
        """Return how long :meth:`resolve` has been returning False (0 before it has)."""
        return 0.0 if self._waiting_since_s is None else now_s - self._waiting_since_s

    def wait_warning(self, now_s: float) -> str | None:
        """Return the WARN text once, when resolving has waited longer than ``warn_after_s``."""
        waited = self.waited_s(now_s)
        if self.done or self._warned or waited <= self.warn_after_s:
            return None
        self._warned = True
        return (
            f'no TF {self.base_frame} -> {", ".join(self.missing())} after {waited:.0f} s: '
            f'{self.held_back} images held back; publish it, or pass -p "{EXTRINSIC_HINT}" '
            f'and -p "{IMU_EXTRINSIC_HINT}"'
        )
