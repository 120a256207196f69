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
The refinement iterations a caller asks for, and those that run: one rule for every runner.

A request of 0 (the node's parameter, the CLI's default) means the count the model was trained
with (:func:`as_trained`); a runner runs at least one iteration (:func:`at_least_one`). The
model's scripted methods compile :func:`at_least_one` into the file, as they do the adaptive
stop rule.
"""

from __future__ import annotations


def at_least_one(iterations: int) -> int:
    """Return the iterations a runner runs for ``iterations``: at least one."""
    return max(int(iterations), 1)


def as_trained(iterations: int | None, trained: int) -> int:
    """Return ``iterations``, or ``trained`` for 0 or None ("as trained")."""
    return int(iterations) if iterations else int(trained)
