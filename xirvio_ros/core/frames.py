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
Frame selection at the model's trained interval, from a camera of any rate.

A model's steps are its metadata's ``frame_interval_s`` (0.1 s for KITTI). From a faster
camera, :class:`FrameSelector` keeps the frame nearest to each multiple of that interval by
stamp: every second frame at 20 Hz, every third at 30 Hz, and at 15 Hz the nearer of the two
frames around each multiple (steps of 133 and 67 ms in turn, each with its real ``dt``). The
decision is made when a frame arrives, with no look-ahead: a frame is kept when it is at most
half a camera interval before the next multiple (so the next frame would be further from it).
The multiples are counted from the first kept frame, and again from the first frame after a
:meth:`FrameSelector.reset`; a frame later than the next multiple moves the grid on to the
multiple after it, so a gap costs no burst of frames.

A camera slower than the interval keeps every frame. The runtime (node and replay) and the bag
to training data converter use this one rule, so a model is trained and run on the same frames.
"""

from __future__ import annotations

from collections import deque

import numpy as np


#: Camera intervals whose median is the camera's interval.
CAMERA_INTERVALS = 20


class FrameSelector:
    """Keep the frames nearest to multiples of ``interval_ns`` (module doc)."""

    def __init__(self, interval_ns: int) -> None:
        """Select at ``interval_ns`` [ns] (the model's trained frame interval)."""
        if interval_ns <= 0:
            raise ValueError(f'the frame interval must be positive, got {interval_ns} ns')
        self.interval_ns = int(interval_ns)
        self._camera_dt: deque[int] = deque(maxlen=CAMERA_INTERVALS)
        self._last_t_ns: int | None = None  # the last frame seen (kept or not)
        self._anchor_ns: int | None = None  # the grid's origin: the first kept frame
        self._target_ns = 0
        self.seen = 0
        self.kept = 0

    @property
    def skipped(self) -> int:
        """Return the frames not kept so far."""
        return self.seen - self.kept

    @property
    def camera_interval_ns(self) -> int:
        """Return the camera's interval (median of the last 20 seen; 0: not known yet)."""
        if not self._camera_dt:
            return 0
        return int(np.median(list(self._camera_dt)))

    def reset(self) -> None:
        """Start the grid again at the next frame (after a reset of the odometry)."""
        self._anchor_ns = None
        self._last_t_ns = None

    def keep(self, t_ns: int) -> bool:
        """Return whether the frame stamped ``t_ns`` is used (every call counts as seen)."""
        t_ns = int(t_ns)
        self.seen += 1
        if self._last_t_ns is not None and t_ns > self._last_t_ns:
            self._camera_dt.append(t_ns - self._last_t_ns)
        self._last_t_ns = t_ns
        if self._anchor_ns is None or t_ns < self._anchor_ns:
            self._anchor_ns = t_ns
            self._advance(t_ns)
            self.kept += 1
            return True
        if t_ns < self._target_ns - self.camera_interval_ns // 2:
            return False  # the next frame is nearer to the next multiple
        self._advance(t_ns)
        self.kept += 1
        return True

    def _advance(self, t_ns: int) -> None:
        """Aim at the multiple after the one ``t_ns`` stands for."""
        k = int(round((t_ns - self._anchor_ns) / self.interval_ns))  # type: ignore[operator]
        self._target_ns = self._anchor_ns + (k + 1) * self.interval_ns  # type: ignore[operator]


def select_stamps(t_ns: list[int] | np.ndarray, interval_ns: int) -> np.ndarray:
    """Return the indices of the stamps a :class:`FrameSelector` keeps, in order."""
    selector = FrameSelector(interval_ns)
    return np.array([i for i, t in enumerate(t_ns) if selector.keep(int(t))], dtype=np.int64)
