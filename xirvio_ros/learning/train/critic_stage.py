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
The critic stage (``critic_stage`` > 0): critic-only steps on the frozen generator at the end.

In joint training the critic sees the generator in train mode (BatchNorm batch statistics,
dropout), and KITTI's training split hardly ever stands still (45 of its 17060 steps move less
than 0.05 m) while the evaluated sequences do. Trained only so, the critic picked the barely
refined first iteration where the car stands. The stage trains the critic alone on the
generator in eval mode, the mode it selects in, with:

- batches balanced over speed (:class:`SpeedBalancedBatches`): for each window a non-empty speed
  bin, then a window of it;
- a rate falling linearly from ``critic_stage_lr`` to 0 (:func:`stage_lr`): a settled critic
  at the end;
- under a time limit, room kept for it (:func:`stage_reserve_s`): the joint stage ends early
  by the stage's time, estimated from this run's joint steps (the parts of a joint step that a
  stage step repeats: a batch, a forward pass without gradients and one critic update).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


#: Upper edges of the speed bins, m a step (1, 3, 6 and 10 m/s at 10 Hz).
STAGE_SPEED_EDGES_M = (0.1, 0.3, 0.6, 1.0)


class SpeedBalancedBatches:
    """The critic stage's batches: each window's speed bin uniform over the non-empty bins."""

    def __init__(self, speeds_m: NDArray[np.float64], seed: int, batch: int) -> None:
        """Bin the windows' mean speeds ``[N]`` (m a step) by :data:`STAGE_SPEED_EDGES_M`."""
        bins = np.digitize(speeds_m, STAGE_SPEED_EDGES_M)
        self.bins = [np.flatnonzero(bins == b) for b in np.unique(bins)]
        self.seed = seed
        self.batch = batch

    def indices(self, step: int) -> NDArray[np.int64]:
        """Return the window indices ``[batch]`` of ``step`` (the same for the same step)."""
        rng = np.random.default_rng([self.seed, 1, step])
        chosen = rng.integers(len(self.bins), size=self.batch)
        return np.array([rng.choice(self.bins[c]) for c in chosen], dtype=np.int64)


def stage_lr(stage_step: int, total: int, lr0: float) -> float:
    """Return the critic's rate at ``stage_step`` of ``total``: ``lr0`` falling linearly to 0."""
    done = min(stage_step / max(total, 1), 1.0)
    return lr0 * (1.0 - done)


def stage_reserve_s(steps_left: int, step_s: float | None) -> float:
    """Seconds to keep for ``steps_left`` stage steps of ``step_s`` each (0 when not timed)."""
    if steps_left <= 0 or step_s is None:
        return 0.0
    return steps_left * step_s


def stage_changes(before: dict[str, Any], after: dict[str, Any], stage_step: int) -> list[str]:
    """
    Return a warning for each stage setting that a resumed, begun stage changes.

    ``before`` and ``after`` are the run's training configurations (``TrainConfig.to_dict``)
    as checkpointed and as resumed; ``stage_step`` the steps the stage has done.
    """
    if stage_step == 0:
        return []
    notes = []
    for key, flag in (
        ('critic_stage', '--critic-stage'),
        ('critic_stage_lr', '--critic-stage-lr'),
    ):
        old, new = before.get(key), after.get(key)
        if old is not None and old != new:
            notes.append(
                f'{stage_step} steps into a critic stage begun with {flag} {old}; resuming it '
                f'with {new} changes its rate schedule'
            )
    return notes
