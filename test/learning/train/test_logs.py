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


"""The run log: one row per step, appended under the header the file has."""

import csv

from xirvio_ros.learning.train.logs import LOG_FIELDS, RunLog


def test_a_log_is_written_and_flushed_row_by_row(tmp_path):
    log = RunLog(tmp_path, enabled=True)
    log.write({f: float(i) for i, f in enumerate(LOG_FIELDS)})
    rows = list(csv.DictReader((tmp_path / 'log.csv').open()))  # before close: flushed
    log.close()
    assert list(rows[0]) == list(LOG_FIELDS) and float(rows[0]['val_pose']) == 15.0


def test_appended_rows_follow_the_header_the_file_has(tmp_path):
    kept = [f for f in LOG_FIELDS if f not in ('loss_bias', 'critic_rank')]
    (tmp_path / 'log.csv').write_text(','.join(kept) + '\n' + ','.join('0' for _ in kept) + '\n')
    log = RunLog(tmp_path, enabled=True)
    log.write({f: float(i) for i, f in enumerate(LOG_FIELDS)})
    log.close()
    rows = list(csv.DictReader((tmp_path / 'log.csv').open()))
    assert list(rows[1]) == kept and len(rows) == 2
    assert all(float(rows[1][f]) == LOG_FIELDS.index(f) for f in kept)


def test_a_disabled_log_writes_nothing(tmp_path):
    log = RunLog(tmp_path, enabled=False)
    log.write(dict.fromkeys(LOG_FIELDS, 0.0))
    log.close()
    assert not (tmp_path / 'log.csv').exists()
