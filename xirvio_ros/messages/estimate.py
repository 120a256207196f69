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
The node's parameter checks: pure functions the node's on-set callback calls.

The messages the node publishes are built in :mod:`xirvio_ros.messages.build`, its
``/diagnostics`` summary in :mod:`xirvio_ros.messages.diagnostics`.
"""

from __future__ import annotations

import math
from typing import Any


#: Parameters that can change at run time, with their valid ranges.
RUNTIME_RANGES = {'iterations': (1, 64), 'mc_samples': (1, 64)}


def validate_parameter(name: str, value: Any) -> str | None:
    """None when ``value`` is acceptable for ``name``, else the reason it is not."""
    if name in RUNTIME_RANGES:
        lo, hi = RUNTIME_RANGES[name]
        if isinstance(value, bool) or not isinstance(value, int):
            return f'{name} must be an integer in [{lo}, {hi}], got {value!r}'
        if not lo <= value <= hi:
            return f'{name} must be in [{lo}, {hi}], got {value}'
        return None
    if name == 'device':
        return None if value in ('auto', 'cpu', 'cuda') else 'device must be auto, cpu or cuda'
    if name == 'max_imu_gap':
        ok = isinstance(value, float | int) and not isinstance(value, bool) and 0 < value <= 1.0
        return None if ok else f'max_imu_gap must be in (0, 1] seconds, got {value!r}'
    if name == 'extrinsic':
        ok = (
            isinstance(value, list | tuple)
            and len(value) in (1, 7)
            and all(isinstance(v, float | int) and math.isfinite(v) for v in value)
        )
        return None if ok else 'extrinsic must be [0.0] (from TF) or [x, y, z, qx, qy, qz, qw]'
    return None
