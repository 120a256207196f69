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

"""ament_pep257 over the package; skipped where ament is absent."""

from pathlib import Path

import pytest


main = pytest.importorskip('ament_pep257.main', reason='ament_pep257 not available (no ROS 2)')

ROOT = Path(__file__).resolve().parents[1]
PATHS = ['xirvio_ros', 'test', 'experiments/perf', 'launch', 'setup.py']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    rc = main.main(argv=PATHS)
    assert rc == 0, 'Found code style errors / warnings'
