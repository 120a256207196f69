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
Reference poses of a bag (its ground truth), and the reference at any stamp.

A reference is a stream of poses ``T_ref_body(t)``: a pose topic (``nav_msgs/Odometry``, whose
body is its ``child_frame_id``; ``geometry_msgs/PoseStamped`` or ``PoseWithCovarianceStamped``,
whose body is ``base_link``) or one child frame of ``/tf``. :class:`ReferenceStream` takes its
messages in the order read; it drops, and returns for the caller to count, a pose with a bad
stamp, a stamp not after the previous one, or a pose that is not finite or whose quaternion is
not of unit norm (its stamp is then a hole: :attr:`ReferenceStream.holes_ns`). It refuses, in
one line naming the bag, the topic and the stamp, a change of the frames mid-bag.

:func:`reference_poses_at` gives the reference at other stamps (the images'): between the two
reference poses around a stamp on SE(3) (:func:`~xirvio_ros.core.geometry.se3_interpolate`),
when they are at most ``max_gap_ns`` apart and no dropped pose lay between them. A stamp
within :data:`END_SLACK_NS` of a reference pose takes that pose, however far the next one is
(files that round their stamps, such as TUM's 10 us, put the first or last pose a few
microseconds off the images); any other stamp outside the poses has no reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import se3_interpolate
from xirvio_ros.core.names import BASE_FRAME
from xirvio_ros.messages import typestore as ts
from xirvio_ros.messages.convert import (
    BadMessageError,
    check_stamp,
    truth_pose,
)


#: The pose message types a reference topic may have, and each one's pose.
POSE_TYPES = {
    ts.ODOMETRY: lambda msg: msg.pose.pose,
    'geometry_msgs/msg/PoseWithCovarianceStamped': lambda msg: msg.pose.pose,
    'geometry_msgs/msg/PoseStamped': lambda msg: msg.pose,
}
#: How far [ns] from a reference pose a stamp takes that pose (not interpolated).
END_SLACK_NS = 100_000
#: Why a stamp has no reference (:func:`reference_poses_at`).
OUTSIDE = 'before the first or after the last reference pose'
#: Why a stamp between the poses around a dropped one has none.
NEXT_TO_DROPPED = 'between the reference poses around a dropped one'
#: The reason a pose is dropped for when its stamp repeats or precedes the previous one.
STAMP_NOT_AFTER = 'reference pose: stamp not after the previous'


class DroppedPose(NamedTuple):
    """A reference pose dropped: the reason it is counted under, its stamp, the full text."""

    reason: str
    t_ns: int | None
    detail: str


def gap_reason(max_gap_ns: int) -> str:
    """Return why a stamp between reference poses too far apart has none."""
    return f'between reference poses more than {max_gap_ns * 1e-9:g} s apart'


@dataclass
class ReferenceStream:
    """
    The reference poses of one topic, in the order read (module doc).

    Attributes
    ----------
        bag, topic: Named where a message is refused.
        child_frame: For ``/tf``: the child frame followed; None for a pose topic.
        t_ns: The stamps taken.
        poses: ``T_frame_body`` of each.
        frame: The poses' frame (their ``header.frame_id``).
        body: The frame they are the pose of.
        holes_ns: The stamps of poses dropped for their values (not for their stamps).

    """

    bag: Path
    topic: str
    child_frame: str | None = None
    t_ns: list[int] = field(default_factory=list)
    poses: list[NDArray[np.float64]] = field(default_factory=list)
    frame: str | None = None
    body: str | None = None
    holes_ns: list[int] = field(default_factory=list)

    def message(self, msgtype: str, msg: Any) -> list[DroppedPose]:
        """
        Take one message of the topic (a pose message, or a ``tf2_msgs/TFMessage``).

        Return the poses dropped (module doc); empty when every pose was taken.

        Raises
        ------
        XirvioError
            On a change of the frames (the bag, the topic and the stamp named).

        """
        if self.child_frame is None:
            child = str(getattr(msg, 'child_frame_id', '') or BASE_FRAME)
            dropped = self._take(msg.header, child, POSE_TYPES[msgtype](msg))
            return [] if dropped is None else [dropped]
        out = []
        for tf in msg.transforms:
            if tf.child_frame_id == self.child_frame:
                pose = SimpleNamespace(
                    position=tf.transform.translation, orientation=tf.transform.rotation
                )
                dropped = self._take(tf.header, self.child_frame, pose)
                out += [] if dropped is None else [dropped]
        return out

    def arrays(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Return the stamps ``[G]`` and poses ``[G, 4, 4]`` taken."""
        poses = np.array(self.poses) if self.poses else np.zeros((0, 4, 4))
        return np.array(self.t_ns, dtype=np.int64), poses

    def _where(self, t_ns: int) -> str:
        return f'{self.bag}: {self.topic} at stamp {t_ns} ns'

    def _take(self, header: Any, body: str, pose_msg: Any) -> DroppedPose | None:
        """Add the pose ``pose_msg`` of ``body`` stamped by ``header``; return it if dropped."""
        try:
            t_ns = check_stamp(header, 'reference pose')
        except BadMessageError as bad:
            return DroppedPose(bad.reason, None, str(bad))
        if self.t_ns and t_ns <= self.t_ns[-1]:
            return DroppedPose(
                STAMP_NOT_AFTER, t_ns, f'the previous reference pose is at {self.t_ns[-1]} ns'
            )
        try:
            pose = truth_pose(pose_msg, 'the pose')  # the caller names the bag and topic
        except BadMessageError as bad:
            self.holes_ns.append(t_ns)
            return DroppedPose(bad.reason.replace('truth:', 'reference pose:'), t_ns, str(bad))
        self._add(t_ns, str(header.frame_id), body, pose)
        return None

    def _add(self, t_ns: int, frame: str, body: str, pose: NDArray[np.float64]) -> None:
        where = self._where(t_ns)
        if self.frame is None:
            self.frame, self.body = frame, body
        elif (frame, body) != (self.frame, self.body):
            raise XirvioError(
                f'{where}: the pose of {body!r} in {frame!r}, but the earlier ones are of '
                f'{self.body!r} in {self.frame!r}; a reference keeps its frames'
            )
        self.t_ns.append(t_ns)
        self.poses.append(pose)


def reference_poses_at(
    t_ns: NDArray[np.int64],
    poses: NDArray[np.float64],
    at_ns: NDArray[np.int64],
    max_gap_ns: int,
    holes_ns: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.float64], list[str]]:
    """
    Return the reference at each stamp of ``at_ns`` ``[Q, 4, 4]`` and why one has none.

    ``t_ns`` ``[G]`` are increasing stamps of ``poses`` ``[G, 4, 4]``; ``holes_ns`` the stamps
    of poses dropped (:attr:`ReferenceStream.holes_ns`). A stamp without a reference (module
    doc) gets NaN and its reason (:data:`OUTSIDE`, :func:`gap_reason` or
    :data:`NEXT_TO_DROPPED`), the others an empty reason.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    q = np.asarray(at_ns, dtype=np.int64)
    out = np.full((q.size, 4, 4), np.nan)
    why = [OUTSIDE] * q.size
    if t.size == 0 or q.size == 0:
        return out, why
    b = np.clip(np.searchsorted(t, q, side='left'), 0, t.size - 1)  # the first at or after
    a = np.maximum(b - 1, 0)
    on_a, on_b = np.abs(q - t[a]) <= END_SLACK_NS, np.abs(t[b] - q) <= END_SLACK_NS
    out[on_a], out[on_b & ~on_a] = poses[a[on_a]], poses[b[on_b & ~on_a]]
    inside = (q > t[0]) & (q < t[-1]) & ~on_a & ~on_b
    gap = t[b] - t[a]
    near = inside & (gap <= max_gap_ns)
    holed = np.zeros(q.size, dtype=bool)
    if holes_ns is not None and len(holes_ns):
        h = np.asarray(holes_ns, dtype=np.int64)
        h_b = np.searchsorted(t, h, side='left')  # the first good pose at or after each hole
        holed = inside & ~(on_a | on_b) & np.isin(np.searchsorted(t, q, side='left'), h_b)
        near &= ~holed
    if near.any():
        s = (q[near] - t[a[near]]) / gap[near].astype(np.float64)
        out[near] = se3_interpolate(poses[a[near]], poses[b[near]], s)
    too_far = gap_reason(max_gap_ns)
    for i in range(q.size):
        if on_a[i] or on_b[i] or near[i]:
            why[i] = ''
        elif holed[i]:
            why[i] = NEXT_TO_DROPPED
        elif inside[i]:
            why[i] = too_far
    return out, why
