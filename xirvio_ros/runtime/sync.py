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
Synchronisation of images and IMU that arrive in any interleaving.

:class:`Synchronizer` buffers both streams, sorts them by ``header.stamp`` and releases a frame
(a :class:`FrameItem`) once the IMU covers it, with the IMU samples since the previous frame
(including one bracketing sample on each side, so interpolation at both ends is exact).

- A duplicate stamp, or a stamp older than what was already released, is dropped and counted.
- A non-physical IMU sample (not finite, or beyond :data:`MAX_ACCEL_MPS2` or
  :data:`MAX_GYRO_RPS`, the synchroniser's default limits) is dropped and counted as invalid
  (the gap it leaves is then measured).
- A backward jump of more than ``reset_jump_ns`` (1 s; a bag that loops) resets everything and is
  counted; the caller resets its estimator too.
- A message more than ``reset_jump_ns`` ahead of its stream is held until the next message of
  that stream: if that one follows it (the stream did jump: a camera paused), both are taken;
  if it comes back to the old time (one stamp far ahead: a clock glitch), the held one is
  dropped and counted (``ahead_imu``, ``ahead_images``), and nothing resets.
- When the IMU stops, a frame waits at most ``imu_wait_ns`` (1 s) behind the newest image, and
  at most :data:`MAX_BUFFERED_IMAGES` images wait (stamps packed closer than a camera's cannot
  fill memory within that second), then the oldest is released flagged ``imu_missing``.
- The IMU history never reaches further back than ``IMU_KEEP_NS`` (5 s) behind the newest
  sample, also when images stop after a release, so memory stays bounded.

:class:`Drops` counts the messages dropped where they entered, by reason (a bad image, a stamp
not after the previous, a bad CameraInfo, ...), and gives a warning at most once a second
(:data:`DROP_WARN_PERIOD_S`), naming the topic, the stamp and the reason.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
import math
import time

import numpy as np
from numpy.typing import NDArray


RESET_JUMP_NS = 1_000_000_000
IMU_WAIT_NS = 1_000_000_000
#: IMU history kept behind the newest sample (memory stays bounded whatever the images do).
IMU_KEEP_NS = 5_000_000_000
#: Images waiting for IMU at most (about a second of a 120 Hz camera); beyond, the oldest is
#: released without waiting longer.
MAX_BUFFERED_IMAGES = 120
#: The largest acceleration [m/s^2] and angular rate [rad/s] on one axis taken as real (about
#: 1000 g and 160 turns a second: beyond any vehicle's IMU range).
MAX_ACCEL_MPS2 = 1e4
MAX_GYRO_RPS = 1e3


def physical_imu(
    sample: NDArray[np.float64],
    max_accel_mps2: float = MAX_ACCEL_MPS2,
    max_gyro_rps: float = MAX_GYRO_RPS,
) -> bool:
    """
    Return whether ``[ax, ay, az, wx, wy, wz]`` can be a real IMU sample.

    Finite, acceleration within ``max_accel_mps2`` (:data:`MAX_ACCEL_MPS2`) and rates within
    ``max_gyro_rps`` (:data:`MAX_GYRO_RPS`) on every axis (anything beyond is a damaged or
    mis-scaled message, not motion). Infinite limits leave the finite check alone.
    """
    s = np.asarray(sample, dtype=np.float64).reshape(-1)
    return (
        s.shape == (6,)
        and bool(np.all(np.isfinite(s)))
        and bool(np.all(np.abs(s[:3]) <= max_accel_mps2))
        and bool(np.all(np.abs(s[3:]) <= max_gyro_rps))
    )


#: At most one warning for dropped messages in this many seconds.
DROP_WARN_PERIOD_S = 1.0
#: Reasons counted apart; any further one is counted under :data:`OTHER_REASONS` (a stream of
#: messages, each bad in its own way, cannot grow the counters without bound).
MAX_DROP_REASONS = 32
OTHER_REASONS = 'other reasons'
#: The reason an image is counted under when its stamp repeats or precedes one already taken.
STAMP_NOT_AFTER = 'image: stamp not after the previous'


class Drops:
    """
    Messages dropped where they entered, counted by reason (see the module doc).

    :meth:`add` returns the warning to log, at most one each ``period_s`` (the drops in
    between are counted, and the next warning says how many); :attr:`counts` holds every
    reason's count, :attr:`last` the last drop in words.
    """

    def __init__(self, period_s: float = DROP_WARN_PERIOD_S) -> None:
        """Start with nothing dropped."""
        self.period_s = period_s
        self.counts: dict[str, int] = {}
        self.last = ''
        #: ``time.monotonic()`` of the last drop (None: none yet).
        self.last_at: float | None = None
        self._warned_at: float | None = None
        self._unwarned = 0

    @property
    def total(self) -> int:
        """Return the number of messages dropped."""
        return sum(self.counts.values())

    def add(
        self, reason: str, source: str, t_ns: int | None, detail: str = '',
        now_s: float | None = None,
    ) -> str | None:  # fmt: skip
        """
        Count one message stamped ``t_ns`` dropped for ``reason``.

        ``source`` names where it came from (its topic, or ``BAG: TOPIC: the image``),
        ``detail`` says more (sizes, what was expected). Returns the warning to log now, or
        None while one was given less than ``period_s`` ago.
        """
        now = time.monotonic() if now_s is None else now_s
        key = reason
        if key not in self.counts and len(self.counts) >= MAX_DROP_REASONS:
            key = OTHER_REASONS
        self.counts[key] = self.counts.get(key, 0) + 1
        stamp = 'unknown' if t_ns is None else f'{t_ns} ns'
        self.last = f'{source} stamped {stamp}: {reason}' + (f' ({detail})' if detail else '')
        self.last_at = now
        if self._warned_at is not None and now - self._warned_at < self.period_s:
            self._unwarned += 1
            return None
        more = f'; {self._unwarned} more dropped since the last warning' if self._unwarned else ''
        self._warned_at, self._unwarned = now, 0
        return f'dropped {self.last}{more} ({self.total} dropped in all)'

    def since_s(self, now_s: float | None = None) -> float:
        """Return the seconds since the last drop (infinite: none yet)."""
        if self.last_at is None:
            return math.inf
        return (time.monotonic() if now_s is None else now_s) - self.last_at

    def merged(self, other: dict[str, int]) -> dict[str, int]:
        """Return :attr:`counts` with ``other``'s counts added."""
        out = dict(self.counts)
        for reason, count in other.items():
            out[reason] = out.get(reason, 0) + count
        return out


@dataclass
class FrameItem:
    """One released frame and the IMU from the previous frame up to it."""

    t_ns: int
    image: NDArray[np.uint8]
    imu_t_ns: NDArray[np.int64]
    imu: NDArray[np.float64]
    imu_missing: bool = False
    reset: bool = False
    dropped_before: int = 0


@dataclass
class SyncStats:
    """Counters since start."""

    images: int = 0
    imu: int = 0
    duplicate_images: int = 0
    late_images: int = 0
    duplicate_imu: int = 0
    late_imu: int = 0
    invalid_imu: int = 0
    resets: int = 0
    released: int = 0
    imu_missing: int = 0
    ahead_imu: int = 0  # lone samples stamped more than reset_jump_ns ahead (module doc)
    ahead_images: int = 0


@dataclass
class Synchronizer:
    """
    Image and IMU buffers (see the module doc).

    ``max_accel_mps2`` and ``max_gyro_rps``: the limits of a physical sample
    (:func:`physical_imu`).
    """

    reset_jump_ns: int = RESET_JUMP_NS
    imu_wait_ns: int = IMU_WAIT_NS
    stats: SyncStats = field(default_factory=SyncStats)
    max_accel_mps2: float = MAX_ACCEL_MPS2
    max_gyro_rps: float = MAX_GYRO_RPS

    def __post_init__(self) -> None:
        """Start empty."""
        self._clear()

    def _clear(self) -> None:
        self._img_t: list[int] = []
        self._img: list[NDArray[np.uint8]] = []
        self._imu_t: list[int] = []
        self._imu: list[NDArray[np.float64]] = []
        self._released_t: int | None = None
        self._newest_img: int | None = None
        self._newest_imu: int | None = None
        self._pending_reset = False
        #: A message far ahead of its stream, held until the next one (module doc).
        self._ahead_imu: tuple[int, NDArray[np.float64]] | None = None
        self._ahead_img: tuple[int, NDArray[np.uint8]] | None = None

    @property
    def buffered_imu(self) -> int:
        """Return the number of IMU samples held now (bounded: see the module doc)."""
        return len(self._imu_t)

    def reset(self) -> None:
        """Forget everything (a backward jump, or the caller's request)."""
        self._clear()
        self.stats.resets += 1
        self._pending_reset = True

    def _jumped_back(self, t_ns: int, newest: int | None) -> bool:
        return newest is not None and t_ns < newest - self.reset_jump_ns

    def _far_ahead(self, t_ns: int, newest: int | None) -> bool:
        return newest is not None and t_ns > newest + self.reset_jump_ns

    def add_imu(self, t_ns: int, sample: NDArray[np.float64]) -> None:
        """Buffer one IMU sample ``[ax, ay, az, wx, wy, wz]``."""
        self.stats.imu += 1
        if not physical_imu(sample, self.max_accel_mps2, self.max_gyro_rps):
            self.stats.invalid_imu += 1
            return
        held, self._ahead_imu = self._ahead_imu, None
        if held is not None:
            if t_ns >= held[0] - self.reset_jump_ns:  # the stream did jump: take both
                self._take_imu(*held)
            else:  # one sample far ahead, and the stream goes on where it was
                self.stats.ahead_imu += 1
        elif self._far_ahead(t_ns, self._newest_imu):
            self._ahead_imu = (t_ns, sample)
            return
        self._take_imu(t_ns, sample)

    def _take_imu(self, t_ns: int, sample: NDArray[np.float64]) -> None:
        if self._jumped_back(t_ns, self._newest_imu):
            self.reset()
        i = bisect.bisect_left(self._imu_t, t_ns)
        if i < len(self._imu_t) and self._imu_t[i] == t_ns:
            self.stats.duplicate_imu += 1
            return
        if self._released_t is not None and t_ns <= self._released_t and i == 0:
            self.stats.late_imu += 1
            return
        self._imu_t.insert(i, t_ns)
        self._imu.insert(i, np.asarray(sample, dtype=np.float64))
        self._newest_imu = max(self._newest_imu or t_ns, t_ns)
        # Never more than IMU_KEEP_NS behind the newest sample, whatever the images do (they
        # may have stopped after a release); a frame after a longer pause is a gap anyway.
        self._prune(self._newest_imu - IMU_KEEP_NS)

    def add_image(self, t_ns: int, image: NDArray[np.uint8]) -> str | None:
        """Buffer one image; return why it was dropped (:data:`STAMP_NOT_AFTER`), else None."""
        self.stats.images += 1
        held, self._ahead_img = self._ahead_img, None
        if held is not None:
            if t_ns >= held[0] - self.reset_jump_ns:  # the camera did jump: take both
                self._take_image(*held)
            else:  # one image far ahead, and the camera goes on where it was
                self.stats.ahead_images += 1
        elif self._far_ahead(t_ns, self._newest_img):
            self._ahead_img = (t_ns, image)
            return None
        return self._take_image(t_ns, image)

    def _take_image(self, t_ns: int, image: NDArray[np.uint8]) -> str | None:
        if self._jumped_back(t_ns, self._newest_img):
            self.reset()
        i = bisect.bisect_left(self._img_t, t_ns)
        if (i < len(self._img_t) and self._img_t[i] == t_ns) or t_ns == self._released_t:
            self.stats.duplicate_images += 1
            return STAMP_NOT_AFTER
        if self._released_t is not None and t_ns < self._released_t:
            self.stats.late_images += 1
            return STAMP_NOT_AFTER
        self._img_t.insert(i, t_ns)
        self._img.insert(i, image)
        self._newest_img = max(self._newest_img or t_ns, t_ns)
        return None

    def _imu_between(self, lo: int, hi: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        t = self._imu_t
        a = max(bisect.bisect_right(t, lo) - 1, 0)
        b = min(bisect.bisect_left(t, hi) + 1, len(t))
        if a >= b:
            return np.zeros(0, np.int64), np.zeros((0, 6))
        return np.array(t[a:b], dtype=np.int64), np.stack(self._imu[a:b])

    def ready(self, flush: bool = False) -> list[FrameItem]:
        """Return the frames that can be released now, oldest first (``flush``: all of them)."""
        if flush:  # the end: a message held as far ahead is the stream's last, taken
            if self._ahead_imu is not None:
                self._take_imu(*self._ahead_imu)
            if self._ahead_img is not None:
                self._take_image(*self._ahead_img)
            self._ahead_imu = self._ahead_img = None
        out = []
        while self._img_t:
            t = self._img_t[0]
            covered = self._newest_imu is not None and self._newest_imu >= t
            waited = self._newest_img is not None and self._newest_img - t > self.imu_wait_ns
            waited = waited or len(self._img_t) > MAX_BUFFERED_IMAGES
            if not covered and not waited and not flush:
                break
            image = self._img.pop(0)
            self._img_t.pop(0)
            lo = t if self._released_t is None else self._released_t
            imu_t, imu = self._imu_between(lo, t)
            item = FrameItem(t, image, imu_t, imu, imu_missing=not covered)
            item.reset, self._pending_reset = self._pending_reset, False
            self.stats.released += 1
            self.stats.imu_missing += int(not covered)
            out.append(item)
            self._released_t = t
            self._prune(t)
        return out

    def _prune(self, t_ns: int) -> None:
        keep = max(bisect.bisect_right(self._imu_t, t_ns) - 1, 0)
        del self._imu_t[:keep]
        del self._imu[:keep]
