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
The run's logs: ``log.csv`` for the joint steps and ``critic_stage.csv`` for the stage.

``log.csv`` has every loss term per joint step (and TensorBoard events go to ``tensorboard/``
when ``tensorboard`` is installed); ``critic_stage.csv`` has the critic stage's terms per step.

Only rank 0 writes (``enabled``). Both are flushed after every row, so a killed run keeps what
it logged; a resumed critic stage first drops the rows past its checkpoint, which it writes
again. ``log.csv`` (and the run folder, and TensorBoard's) is created at the first row, so a run
stopped before its first step completes leaves none; a new run (not resumed) starts it afresh.
"""

from __future__ import annotations

from collections.abc import Callable
import csv
from pathlib import Path
from typing import Any


LOG_FIELDS = (
    'step', 'epoch', 'lr', 'loss_g', 'loss_pose', 'loss_t', 'loss_r', 'loss_bias', 'loss_adv',
    'loss_c', 'critic_real', 'critic_fake', 'penalty', 'critic_weight', 'critic_rank', 'val_pose',
    'loss_policy', 'seconds',
)  # fmt: skip
STAGE_FIELDS = (
    'stage_step', 'loss_c', 'critic_real', 'critic_fake', 'penalty', 'critic_rank', 'seconds'
)  # fmt: skip


def _header(path: Path) -> list[str]:
    """Return the column names on the first line of the CSV file at ``path``."""
    with path.open(newline='') as f:
        first = next(csv.reader(f), [])
    return first or list(LOG_FIELDS)


class RunLog:
    """``OUT/log.csv`` and ``OUT/tensorboard``: one row per joint step."""

    def __init__(
        self,
        out: Path,
        enabled: bool,
        fresh: bool = False,
        on_open: Callable[[], None] | None = None,
    ) -> None:
        """
        Prepare the log in ``out``; nothing when not ``enabled``.

        Nothing is written until the first :meth:`write`: then ``out`` is created,
        ``on_open`` runs (the run marks its folder) and the log is opened, appended to, or,
        when ``fresh`` (a new run), started again.
        """
        self.enabled = enabled
        self.out = out
        self.path = out / 'log.csv'
        self.fresh = fresh
        self.on_open = on_open
        self.tb: Any = None
        self.file: Any = None

    def _open(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        if self.on_open is not None:
            self.on_open()
        new = self.fresh or not self.path.is_file() or self.path.stat().st_size == 0
        columns = list(LOG_FIELDS) if new else _header(self.path)
        self.file = self.path.open('w' if new else 'a', newline='')
        # Appended rows follow the header the file has, so that they stay aligned with it.
        self.writer = csv.DictWriter(
            self.file, fieldnames=columns, extrasaction='ignore', restval=''
        )
        if new:
            self.writer.writeheader()
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(self.out / 'tensorboard'))
        except ImportError:
            self.tb = None

    def write(self, row: dict[str, float]) -> None:
        """Append ``row`` (the :data:`LOG_FIELDS`) and flush; the first row creates the log."""
        if not self.enabled:
            return
        if self.file is None:
            self._open()
        self.writer.writerow(row)
        self.file.flush()
        if self.tb is not None:
            for k in LOG_FIELDS[2:-1]:
                self.tb.add_scalar(k, row[k], int(row['step']))

    def close(self) -> None:
        """Close the files (none were opened when no row was written)."""
        if self.enabled and self.file is not None:
            self.file.close()
            if self.tb is not None:
                self.tb.close()


class StageLog:
    """``critic_stage.csv``: one row per critic-stage step."""

    def __init__(self, path: Path, kept_steps: int, enabled: bool) -> None:
        """Open ``path`` keeping its rows up to stage step ``kept_steps`` (the checkpoint's)."""
        self.enabled = enabled
        if not enabled:
            return
        new = _keep_stage_rows(path, kept_steps)
        self.file = path.open('a', newline='')
        self.writer = csv.DictWriter(self.file, fieldnames=STAGE_FIELDS, extrasaction='ignore')
        if new:
            self.writer.writeheader()

    def write(self, row: dict[str, float]) -> None:
        """Append ``row`` (the :data:`STAGE_FIELDS`) and flush."""
        if self.enabled:
            self.writer.writerow(row)
            self.file.flush()

    def close(self) -> None:
        """Close the file."""
        if self.enabled:
            self.file.close()


def _keep_stage_rows(path: Path, kept_steps: int) -> bool:
    """Keep the rows of ``path`` up to stage step ``kept_steps``; return whether it is new."""
    if not path.is_file() or path.stat().st_size == 0:
        return True
    with path.open(newline='') as f:
        rows = [r for r in csv.DictReader(f) if int(r['stage_step']) <= kept_steps]
    with path.open('w', newline='') as f:  # rows past the checkpoint are written again
        writer = csv.DictWriter(f, fieldnames=STAGE_FIELDS, extrasaction='ignore')
        writer.writeheader()
        writer.writerows(rows)
    return False
