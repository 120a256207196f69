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
EXPERIMENTS = ROOT / 'experiments'


def _scripts() -> list[Path]:
    """Every script under experiments/, perf/ included (a module such as eval_args.py is none)."""
    found = sorted(EXPERIMENTS.rglob('*.py'))
    return [path for path in found if "if __name__ == '__main__':" in path.read_text()]


SCRIPTS = _scripts()


def test_the_experiments_are_found():
    names = {str(path.relative_to(EXPERIMENTS)) for path in SCRIPTS}
    assert {'critic_selection.py', 'real_drive.py', 'standstill_picks.py'} <= names, names
    perf = {'iterations_table.py', 'live_headroom.py', 'precision.py', 'side_by_side.py'}
    assert {f'perf/{name}' for name in perf} <= names, names
    assert (EXPERIMENTS / 'perf' / 'eval_args.py').is_file()  # what two of them import


@pytest.mark.parametrize(
    'script', SCRIPTS, ids=[str(path.relative_to(EXPERIMENTS)) for path in SCRIPTS]
)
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
