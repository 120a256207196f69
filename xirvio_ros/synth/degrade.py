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
Degradations by frame range, and the sidecar file that records them.

Camera kinds: ``dark`` (under-exposure plus sensor noise), ``blur`` (linear motion blur),
``blackout`` (a black frame), ``frozen`` (the last good frame repeats), ``occluder`` (a dark blob
stuck on the lens). IMU kinds: ``imu_spike`` (outliers on every 10th sample), ``imu_dropout``
(samples missing). Ranges are frame indices, inclusive; frame i is the IMU sample
nearest its stamp (sample ``10 * i`` at 10 Hz).

The sidecar ``degradations.json`` lists every degradation with its frame range, so the
explainability checks can compare policy weights on degraded and clean frames.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import json
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError


CAMERA_KINDS = ('dark', 'blur', 'blackout', 'frozen', 'occluder')
IMU_KINDS = ('imu_spike', 'imu_dropout')
SIDECAR = 'degradations.json'
SIDECAR_VERSION = 1


@dataclass(frozen=True)
class Degradation:
    """One degradation over frames ``start_frame..end_frame`` (inclusive), strength in (0, 1]."""

    kind: str
    start_frame: int
    end_frame: int
    strength: float = 1.0

    @property
    def modality(self) -> str:
        """``"camera"`` or ``"imu"``."""
        return 'imu' if self.kind in IMU_KINDS else 'camera'

    def covers(self, frame: int) -> bool:
        """Whether ``frame`` is in the range."""
        return self.start_frame <= frame <= self.end_frame


def parse_degradation(text: str) -> Degradation:
    """Parse ``KIND:START-END[:STRENGTH]``, e.g. ``dark:20-30`` or ``blur:5-9:0.5``."""
    parts = text.split(':')
    kinds = ', '.join(CAMERA_KINDS + IMU_KINDS)
    usage = f'expected KIND:START-END[:STRENGTH] with KIND one of {kinds}'
    if len(parts) not in (2, 3) or parts[0] not in CAMERA_KINDS + IMU_KINDS or '-' not in parts[1]:
        raise XirvioError(f'degradation {text!r}: {usage}')
    try:
        start, end = (int(v) for v in parts[1].split('-', 1))
        strength = float(parts[2]) if len(parts) == 3 else 1.0
    except ValueError as exc:
        raise XirvioError(f'degradation {text!r}: {usage}') from exc
    return _checked(Degradation(parts[0], start, end, strength), text)


def _checked(deg: Degradation, where: str) -> Degradation:
    if deg.kind not in CAMERA_KINDS + IMU_KINDS:
        raise XirvioError(f'{where}: unknown degradation kind {deg.kind!r}')
    if not (0 <= deg.start_frame <= deg.end_frame):
        raise XirvioError(
            f'{where}: frame range {deg.start_frame}-{deg.end_frame} must have 0 <= start <= end'
        )
    if not (0.0 < deg.strength <= 1.0):
        raise XirvioError(f'{where}: strength {deg.strength} must be in (0, 1]')
    return deg


def random_degradations(
    rng: np.random.Generator,
    frames: int,
    count: int,
    kinds: tuple[str, ...] = CAMERA_KINDS + IMU_KINDS,
) -> list[Degradation]:
    """``count`` random degradations of 3-12 frames of ``kinds`` (none on frame 0)."""
    out = []
    for _ in range(count):
        length = int(rng.integers(3, 13))
        start = int(rng.integers(1, max(frames - length, 2)))
        out.append(
            Degradation(
                str(rng.choice(kinds)),
                start,
                min(start + length - 1, frames - 1),
                round(float(rng.uniform(0.5, 1.0)), 3),
            )
        )
    return sorted(out, key=lambda d: d.start_frame)


def degrade_image(
    degs: list[Degradation],
    frame: int,
    rgb: NDArray[np.uint8],
    last_clean: NDArray[np.uint8] | None,
    seed: int,
) -> NDArray[np.uint8]:
    """Apply the camera degradations covering ``frame`` to ``rgb`` ``[H, W, 3]``."""
    out = rgb
    for deg in (d for d in degs if d.modality == 'camera' and d.covers(frame)):
        rng = np.random.default_rng([seed, frame, CAMERA_KINDS.index(deg.kind)])
        out = _APPLY[deg.kind](out, deg, last_clean, rng)
    return out


def _dark(
    img: NDArray[np.uint8],
    deg: Degradation,
    _last: NDArray[np.uint8] | None,
    rng: np.random.Generator,
) -> NDArray[np.uint8]:
    gain = 1.0 - 0.9 * deg.strength
    noisy = img.astype(np.float32) * gain + rng.normal(0.0, 4.0, size=img.shape)
    return np.clip(noisy, 0, 255).astype(np.uint8)


def _blur(
    img: NDArray[np.uint8],
    deg: Degradation,
    _last: NDArray[np.uint8] | None,
    _rng: np.random.Generator,
) -> NDArray[np.uint8]:
    length = max(3, int(round(img.shape[1] * 0.05 * deg.strength)))
    kernel = np.zeros((length, length), np.float32)
    kernel[length // 2, :] = 1.0 / length
    angle = 15.0 * (deg.start_frame % 5)
    rot = cv2.getRotationMatrix2D(((length - 1) / 2, (length - 1) / 2), angle, 1.0)
    kernel = cv2.warpAffine(kernel, rot, (length, length))
    return cv2.filter2D(img, -1, kernel / kernel.sum())


def _blackout(
    img: NDArray[np.uint8],
    _deg: Degradation,
    _last: NDArray[np.uint8] | None,
    _rng: np.random.Generator,
) -> NDArray[np.uint8]:
    return np.zeros_like(img)


def _frozen(
    img: NDArray[np.uint8],
    _deg: Degradation,
    last: NDArray[np.uint8] | None,
    _rng: np.random.Generator,
) -> NDArray[np.uint8]:
    return img if last is None else last.copy()


def _occluder(
    img: NDArray[np.uint8],
    deg: Degradation,
    _last: NDArray[np.uint8] | None,
    _rng: np.random.Generator,
) -> NDArray[np.uint8]:
    h, w = img.shape[:2]
    place = np.random.default_rng([deg.start_frame, deg.end_frame])
    centre = (int(place.uniform(0.25, 0.75) * w), int(place.uniform(0.3, 0.7) * h))
    axes = (int(w * (0.15 + 0.25 * deg.strength)), int(h * (0.2 + 0.3 * deg.strength)))
    out = img.copy()
    cv2.ellipse(out, centre, axes, place.uniform(0, 180), 0, 360, (30, 28, 25), -1)
    return out


_APPLY = {
    'dark': _dark,
    'blur': _blur,
    'blackout': _blackout,
    'frozen': _frozen,
    'occluder': _occluder,
}


def degrade_imu(
    degs: list[Degradation], imu: NDArray[np.float64], seed: int, samples_per_frame: float = 10
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """
    Apply IMU degradations to ``[N, 6]`` samples.

    ``samples_per_frame`` is the IMU rate over the camera rate (10 at 10 Hz, 10/3 at 30 Hz);
    frame ``i`` is sample ``round(i * samples_per_frame)`` and a spike falls on each frame's.

    Returns
    -------
        The samples with spikes added, and a ``[N]`` mask that is False for dropped samples.

    """
    out = imu.copy()
    keep = np.ones(imu.shape[0], dtype=bool)
    for deg in (d for d in degs if d.modality == 'imu'):
        at = np.round(np.arange(deg.start_frame, deg.end_frame + 1) * samples_per_frame)
        idx = np.unique(np.minimum(at.astype(np.int64), imu.shape[0] - 1))
        if deg.kind == 'imu_dropout':
            keep[slice(idx[0], idx[-1] + 1)] = False
            continue
        rng = np.random.default_rng([seed, deg.start_frame, 7])
        axis = rng.integers(0, 6, size=idx.size)
        size = (
            np.where(axis < 3, 30.0, 3.0) * deg.strength * rng.choice([-1.0, 1.0], size=idx.size)
        )
        out[idx, axis] += size
    return out, keep


def write_sidecar(path: str | Path, degs: list[Degradation], frames: int) -> None:
    """Write ``degradations.json``."""
    doc = {
        'version': SIDECAR_VERSION,
        'frames': frames,
        'degradations': [{**asdict(d), 'modality': d.modality} for d in degs],
    }
    Path(path).write_text(json.dumps(doc, indent=2) + '\n')


def read_sidecar(path: str | Path) -> tuple[list[Degradation], int]:
    """Read ``degradations.json``: the degradations and the frame count."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
        degs = [
            _checked(
                Degradation(
                    d['kind'], int(d['start_frame']), int(d['end_frame']), float(d['strength'])
                ),
                str(p),
            )
            for d in doc['degradations']
        ]
        return degs, int(doc['frames'])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise XirvioError(f'{p}: not a valid degradations sidecar ({exc})') from exc


def degraded_frames(
    degs: list[Degradation], frames: int, modality: str | None = None
) -> NDArray[np.bool_]:
    """``[frames]`` mask of frames covered by any degradation (of ``modality`` when given)."""
    mask = np.zeros(frames, dtype=bool)
    for d in degs:
        if modality is None or d.modality == modality:
            mask[slice(d.start_frame, min(d.end_frame, frames - 1) + 1)] = True
    return mask
