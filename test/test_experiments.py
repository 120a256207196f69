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

"""The scripts under experiments/ still start: each answers ``--help`` with its usage."""

from pathlib import Path
import subprocess
import sys

import pytest


ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / 'experiments').glob('*.py'))


def test_the_experiments_are_found():
    names = {path.name for path in SCRIPTS}
    assert {'critic_selection.py', 'real_drive.py', 'standstill_picks.py'} <= names, names


@pytest.mark.parametrize('script', SCRIPTS, ids=[path.name for path in SCRIPTS])
def test_experiment_answers_help(script):
    proc = subprocess.run(
        [sys.executable, str(script.relative_to(ROOT)), '--help'],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith('usage: '), proc.stdout
    assert script.name in proc.stdout.splitlines()[0]
