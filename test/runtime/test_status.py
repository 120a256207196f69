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

"""The node's ``/diagnostics`` summary from the runtime's statistics."""

import dataclasses

from xirvio_ros.runtime.status import diagnostics_summary
from xirvio_ros.runtime.worker import RuntimeStats


def _stats(**changes) -> RuntimeStats:
    base = RuntimeStats(
        images=10, imu=100, released=10, processed=10, estimates=7, dropped_frames=0,
        duplicate_images=0, late_images=0, duplicate_imu=0, late_imu=0, invalid_imu=0, resets=0,
        degraded_steps=0, errors=0, image_rate_hz=10.0, estimate_rate_hz=10.0, latency_ms=40.0,
        flow_ms=5.0, infer_ms=30.0, weights=(1.0, 0.9, 1.1), last_error='', iterations=16,
    )  # fmt: skip
    return dataclasses.replace(base, **changes)


def test_diagnostics_ok_and_warnings():
    level, message, values = diagnostics_summary(_stats(), 0.1, 0.1)
    assert level == 'OK' and values['iterations'] == '16' and values['weight flow'] == '1.000'
    level, message, _ = diagnostics_summary(_stats(weights=(0.01, 1.0, 1.0)), 0.1, 0.1)
    assert level == 'WARN' and 'flow' in message
    level, message, _ = diagnostics_summary(_stats(), 0.1, 5.0)
    assert level == 'WARN' and 'no input' in message
    level, message, _ = diagnostics_summary(_stats(), 3.0, 0.1)
    assert level == 'WARN' and 'no estimate' in message


def test_diagnostics_say_what_the_runtime_hides_nothing_of():
    level, message, values = diagnostics_summary(
        _stats(
            nonfinite_estimates=2, late_images=3, skipped_inferences=4, bridged_steps=1,
            frame_interval_s=0.05, trained_frame_interval_s=0.1,
            warnings=('camera frame interval 0.050 s is more than 20% off',),
        ),
        0.1,
        0.1,
    )  # fmt: skip
    assert level == 'WARN'
    assert '2 non-finite estimates' in message and '3 late images' in message
    assert 'camera frame interval 0.050 s' in message
    assert values['skipped inferences'] == '4' and values['bridged steps'] == '1'
    assert values['frame interval [s]'] == '0.050'
    assert values['trained frame interval [s]'] == '0.100'


def test_node_summary_warns_while_tf_is_awaited_and_names_the_sources():
    import numpy as np
    from xirvio_ros.runtime.extrinsic import ExtrinsicResolver
    from xirvio_ros.runtime.status import node_summary

    ext = ExtrinsicResolver('base_link', t_base_imu=np.eye(4), warn_after_s=5.0)
    nothing = lambda parent, child: None  # noqa: E731 (TF that has not arrived)
    assert not ext.resolve(nothing, 'cam', 'imu_link', now_s=100.0)
    level, message, values, waiting = node_summary(_stats(), 0.1, 0.1, ext, 101.0, True)
    assert (level, waiting) == ('OK', False) and values['images held back for TF'] == '1'
    level, message, values, waiting = node_summary(_stats(), 0.1, 0.1, ext, 106.0, True)
    assert level == 'WARN' and waiting and message == 'waiting for TF base_link -> camera frame'
    assert values['IMU orientation'] == 'imu_extrinsic parameter' and values['TF'] == 'on'
    assert ext.resolve(lambda parent, child: np.eye(4), 'cam', 'imu_link', now_s=107.0)
    level, message, values, waiting = node_summary(_stats(), 0.1, 0.1, ext, 108.0, False)
    assert level == 'OK' and not waiting and 'images held back for TF' not in values
    assert values['camera extrinsic'] == 'TF base_link -> cam'
    assert values['TF'] == 'off (tf2_ros not installed)'


def test_diagnostics_give_the_headroom_and_the_iterations_used():
    calm = _stats(frame_interval_s=0.1, processing_ms=42.0, processing_max_ms=81.0,
                  adaptive='threshold 1, patience 5', iterations_used=8.5)  # fmt: skip
    level, _, values = diagnostics_summary(calm, 0.1, 0.1)
    assert level == 'OK'
    assert values['processing [ms] mean / max'] == '42.0 / 81.0'
    assert values['load (processing / frame interval) mean / max'] == '0.42 / 0.81'
    assert values['adaptive iterations'] == 'threshold 1, patience 5'
    assert values['iterations used'] == '8.5'
    level, message, values = diagnostics_summary(
        dataclasses.replace(calm, processing_ms=130.0, processing_max_ms=200.0), 0.1, 0.1
    )
    assert level == 'WARN' and 'processing a frame takes 1.30x the frame interval' in message
    _, _, values = diagnostics_summary(_stats(), 0.1, 0.1)  # before the first frame
    assert values['load (processing / frame interval) mean / max'] == 'unknown'
    assert values['adaptive iterations'] == 'off'
