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
The node's ``/diagnostics`` summary: a pure function of the runtime's statistics.

Level ``OK`` or ``WARN``, one message naming every problem, and the values shown beside it
(messages dropped where they entered: their count in all and one value per reason,
``dropped: REASON``; a WARN while the last is less than :data:`DROPPED_WARN_S` old).
:func:`node_summary` adds where the extrinsics came from and the TF wait to
:func:`diagnostics_summary`; the node only turns the result into a ``DiagnosticStatus``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from xirvio_ros.core.names import MODALITIES


if TYPE_CHECKING:  # the statistics are only read; importing the worker would load torch
    from xirvio_ros.runtime.camera_source import CameraSource  # noqa: I300 (ruff wants two)
    from xirvio_ros.runtime.extrinsic import ExtrinsicResolver  # noqa: I300
    from xirvio_ros.runtime.worker import RuntimeStats


#: A modality whose published weight (for a calibrated model: a multiple of its usual value)
#: falls below this is reported as collapsed (WARN).
WEIGHT_FLOOR = 0.05
#: No estimate for this long while images arrive, or no input at all: WARN.
STALE_S = 2.0
#: A message dropped within this many seconds: WARN (the counts stay in the values).
DROPPED_WARN_S = 10.0


def _rest_words(stats: RuntimeStats) -> str:
    if not stats.rest_detection:
        return 'off (rest_detection is false)'
    state = 'yes' if stats.at_rest else 'no'
    return f'{state} ({stats.rest_steps} steps held in {stats.stops} stops)'


def _bias_words(stats: RuntimeStats) -> str:
    if stats.gyro_bias_rps is None:
        return 'not yet (none until the first rest)'
    return ' '.join(f'{v:+.4f}' for v in stats.gyro_bias_rps)


def processing_load(stats: RuntimeStats) -> tuple[float, float] | None:
    """
    Return the mean and the largest processing time of a frame over the frame interval.

    Below 1 the runtime keeps up (``1 - load`` is the headroom); None before the first frame.
    """
    if stats.processing_max_ms <= 0.0 or stats.frame_interval_s <= 0.0:
        return None
    interval_ms = 1e3 * stats.frame_interval_s
    return stats.processing_ms / interval_ms, stats.processing_max_ms / interval_ms


def diagnostics_summary(
    stats: RuntimeStats, since_estimate_s: float, since_input_s: float
) -> tuple[str, str, dict[str, str]]:
    """``(level, message, values)`` for ``/diagnostics``; level is ``OK`` or ``WARN``."""
    problems = []
    if since_input_s > STALE_S:
        problems.append(f'no input for {since_input_s:.1f} s')
    elif since_estimate_s > STALE_S:
        problems.append(f'no estimate for {since_estimate_s:.1f} s')
    collapsed = [m for m, w in zip(MODALITIES, stats.weights, strict=True) if w < WEIGHT_FLOOR]
    if collapsed:
        problems.append('weight collapsed: ' + ', '.join(collapsed))
    if stats.errors:
        problems.append(f'{stats.errors} processing errors (last: {stats.last_error})')
    if stats.late_images:
        problems.append(
            f'{stats.late_images} late images dropped (stamps went back by less than 1 s)'
        )
    if stats.nonfinite_estimates:
        problems.append(f'{stats.nonfinite_estimates} non-finite estimates (not published)')
    dropped = sum(stats.dropped_messages.values())
    if dropped and stats.since_dropped_s <= DROPPED_WARN_S:
        problems.append(f'{dropped} messages dropped (the last: {stats.last_dropped})')
    problems += list(stats.warnings)
    load = processing_load(stats)
    if load is not None and load[0] > 1.0:
        problems.append(
            f'processing a frame takes {load[0]:.2f}x the frame interval: inference is skipped on '
            'frames that wait (fewer iterations, adaptive_iterations or a smaller model keep up)'
        )
    values = {
        'image rate [Hz]': f'{stats.image_rate_hz:.1f}',
        'estimate rate [Hz]': f'{stats.estimate_rate_hz:.1f}',
        'latency [ms]': f'{stats.latency_ms:.1f}',
        'flow [ms]': f'{stats.flow_ms:.1f}',
        'inference [ms]': f'{stats.infer_ms:.1f}',
        'dropped frames': str(stats.dropped_frames),
        'skipped inferences': str(stats.skipped_inferences),
        'bridged steps': str(stats.bridged_steps),
        'window restarts': str(stats.window_restarts),
        'non-finite estimates': str(stats.nonfinite_estimates),
        'camera frame interval [s]': f'{stats.camera_interval_s:.3f}',
        'frame interval [s]': f'{stats.frame_interval_s:.3f}',
        'trained frame interval [s]': f'{stats.trained_frame_interval_s:.3f}',
        'frames skipped (picked at the trained interval)': str(stats.skipped_frames),
        'degraded steps': str(stats.degraded_steps),
        'resets': str(stats.resets),
        'late or duplicate messages': str(
            stats.late_images + stats.duplicate_images + stats.late_imu + stats.duplicate_imu
        ),
        'messages stamped far ahead (dropped)': str(stats.ahead_images + stats.ahead_imu),
        'invalid IMU samples': str(stats.invalid_imu),
        'dropped messages': str(dropped),
        'gaps (steps over 3 frame intervals)': str(stats.gap_steps),
        'at rest': _rest_words(stats),
        'gyro bias [rad/s] (learnt at rest)': _bias_words(stats),
        'iterations': str(stats.iterations),
        'adaptive iterations': stats.adaptive,
        'iterations used': f'{stats.iterations_used:.1f}',
        'iterations run by': stats.iterations_backend,
        'processing [ms] mean / max': f'{stats.processing_ms:.1f} / {stats.processing_max_ms:.1f}',
        'load (processing / frame interval) mean / max': (
            f'{load[0]:.2f} / {load[1]:.2f}' if load is not None else 'unknown'
        ),
        'mc_samples': str(stats.mc_samples),
        'camera': stats.camera or 'none yet',
        'view coverage [%]': (
            f'{100 * stats.view_coverage:.1f}' if stats.view_coverage >= 0 else 'unknown'
        ),
        'warp [ms]': f'{stats.warp_ms:.1f}',
    }
    values.update(
        {f'weight {m}': f'{w:.3f}' for m, w in zip(MODALITIES, stats.weights, strict=True)}
    )
    values.update({f'dropped: {r}': str(n) for r, n in sorted(stats.dropped_messages.items())})
    if problems:
        return 'WARN', '; '.join(problems), values
    return 'OK', f'{stats.estimate_rate_hz:.1f} Hz, {stats.latency_ms:.0f} ms', values


def tf_wait_note(ext: ExtrinsicResolver, now_s: float, values: dict[str, str]) -> str | None:
    """Add the held-back count to ``values`` while TF is awaited; the WARN note after a while."""
    if ext.done:
        return None
    values['images held back for TF'] = str(ext.held_back)
    if ext.waited_s(now_s) <= ext.warn_after_s:
        return None
    return f'waiting for TF {ext.base_frame} -> {" and ".join(ext.waiting_for())} frame'


def camera_notes(camera: CameraSource, now_s: float, values: dict[str, str]) -> list[str]:
    """Add the intrinsics' source and counts to ``values``; the WARN notes (wait, error)."""
    values['camera intrinsics'] = camera.described
    out = []
    if camera.uses_topic:
        values['images held back for camera_info'] = str(camera.held_back)
        values['images refused (size differs from camera_info)'] = str(camera.refused)
        if camera.waited_s(now_s) > camera.warn_after_s:
            out.append(camera.wait_note())
    elif camera.needed:
        values["images refused (size differs from camera_k's images)"] = str(camera.refused)
    if camera.error:
        out.append(camera.error)
    return out


def node_summary(
    stats: RuntimeStats,
    since_estimate_s: float,
    since_input_s: float,
    ext: ExtrinsicResolver,
    now_s: float,
    tf_available: bool,
    camera: CameraSource | None = None,
) -> tuple[str, str, dict[str, str], bool]:
    """
    ``(level, message, values, waiting_for_tf)`` of the node's ``/diagnostics`` status.

    :func:`diagnostics_summary`, with the TF wait (a WARN after the resolver's delay), the
    sources of the camera extrinsic and of the IMU orientation, whether TF is on, and where
    the camera intrinsics come from (their wait and their errors are WARNs too).
    """
    level, message, values = diagnostics_summary(stats, since_estimate_s, since_input_s)
    note = tf_wait_note(ext, now_s, values)
    notes = [note] if note is not None else []
    if camera is not None:
        notes += camera_notes(camera, now_s, values)
    for text in notes:
        message = text if level == 'OK' else f'{message}; {text}'
        level = 'WARN'
    values['camera extrinsic'] = ext.camera_source
    values['IMU orientation'] = ext.imu_source
    values['TF'] = 'on' if tf_available else 'off (tf2_ros not installed)'
    return level, message, values, note is not None
