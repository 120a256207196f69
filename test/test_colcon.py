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
The README's ROS workspace workflow, run with colcon: build, source, run, test.

Each build mode gets a workspace under tmp_path whose ``src/xirvio_ros`` is a symlink to this
checkout, as a clone there would be. colcon runs in the workspace with its defaults, so
``build/``, ``install/`` and ``log/`` lie in tmp_path, and ``COLCON_HOME`` is there too. The
installed package is used the way ``ros2 run`` uses it, after ``source install/setup.bash``.
colcon runs with this interpreter (``colcon`` beside ``sys.executable``); skipped where it is
not installed.
"""

from dataclasses import dataclass
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest


ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'xirvio_ros'
VERSION = ET.parse(ROOT / 'package.xml').getroot().findtext('version')
BIN = Path(sys.executable).parent
COLCON = BIN / 'colcon'
#: A fast test file and one that skips where ament is absent: colcon test must match pytest.
SUBSET = ['test/core/test_options.py', 'test/test_copyright.py']

pytestmark = [
    pytest.mark.slow,
    pytest.mark.xdist_group('colcon'),
    pytest.mark.skipif(
        not COLCON.is_file(), reason='colcon is not installed (requirements-dev.txt)'
    ),
]


def _repo_litter() -> set[str]:
    """Return what a build could leave in the checkout: build/, install/, log/, *.egg-info."""
    names = {p.name for p in ROOT.iterdir()}
    return {n for n in names if n in ('build', 'install', 'log') or n.endswith('.egg-info')}


def _env(tmp_path: Path) -> dict[str, str]:
    """Return this environment with no pytest or colcon settings, colcon state in tmp_path."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(('PYTEST_', 'COLCON_'))}
    env['PATH'] = f'{BIN}{os.pathsep}{env.get("PATH", "")}'
    env['COLCON_HOME'] = str(tmp_path / 'colcon_home')
    env['COLCON_LOG_PATH'] = str(tmp_path / 'ws' / 'log')
    env['PYTHONDONTWRITEBYTECODE'] = '1'
    return env


def _run(cmd: list[str], ws: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=300)


@dataclass
class Workspace:
    path: Path
    symlink: bool
    env: dict[str, str]
    litter: set[str]  # _repo_litter() before the build

    @property
    def install(self) -> Path:
        return self.path / 'install' / PACKAGE

    def sourced_env(self) -> dict[str, str]:
        """Return the environment after ``source install/setup.bash``, as a user has it."""
        proc = _run(['bash', '-c', 'source install/setup.bash && env -0'], self.path, self.env)
        assert proc.returncode == 0, proc.stderr
        return dict(v.partition('=')[::2] for v in proc.stdout.split('\0') if '=' in v)


@pytest.fixture(scope='module', params=['plain', 'symlink-install'])
def workspace(request, tmp_path_factory) -> Workspace:
    """Build the package with ``colcon build`` (or ``--symlink-install``) in a fresh workspace."""
    tmp_path = tmp_path_factory.mktemp(request.param)
    ws = tmp_path / 'ws'
    (ws / 'src').mkdir(parents=True)
    (ws / 'src' / PACKAGE).symlink_to(ROOT, target_is_directory=True)
    env = _env(tmp_path)
    litter = _repo_litter()
    symlink = request.param == 'symlink-install'
    cmd = [str(COLCON), 'build'] + (['--symlink-install'] if symlink else [])
    build = _run(cmd, ws, env)
    log = ws / 'log' / 'latest_build' / PACKAGE / 'stdout_stderr.log'
    details = log.read_text() if log.is_file() else build.stderr
    assert build.returncode == 0, f'{" ".join(cmd)} failed:\n{build.stdout}\n{details}'
    return Workspace(ws, symlink, env, litter)


def test_colcon_finds_this_package_and_nothing_inside_the_checkout(workspace):
    proc = _run([str(COLCON), 'list'], workspace.path, workspace.env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == [f'{PACKAGE}\tsrc/{PACKAGE}\t(ros.ament_python)']
    assert _repo_litter() == workspace.litter  # the build wrote nothing into the checkout


def test_install_has_the_entry_points_and_the_share_files(workspace):
    lib = workspace.install / 'lib' / PACKAGE
    for script in ('vio_node', 'xirvio'):
        assert os.access(lib / script, os.X_OK), lib / script
    share = workspace.install / 'share' / PACKAGE
    expected = {
        'package.xml': ROOT / 'package.xml',
        'launch/vio.launch.py': ROOT / 'launch' / 'vio.launch.py',
        'launch/kitti_replay.launch.py': ROOT / 'launch' / 'kitti_replay.launch.py',
        'config/xirvio.yaml': ROOT / 'config' / 'xirvio.yaml',
        'config/kitti.rviz': ROOT / 'config' / 'kitti.rviz',
        'models/xirvio_synth.ts': ROOT / 'models' / 'xirvio_synth.ts',
        'models/README.md': ROOT / 'models' / 'README.md',
    }
    for name, source in expected.items():
        installed = share / name
        assert installed.read_bytes() == source.read_bytes(), name
        # --symlink-install links the sources (edits show without a rebuild); a build copies.
        assert (installed.resolve() == source) is workspace.symlink, name
    assert {p.name for p in (share / 'models').iterdir()} == {'xirvio_synth.ts', 'README.md'}
    marker = workspace.path / 'install' / PACKAGE / 'share' / 'ament_index' / 'resource_index'
    assert (marker / 'packages' / PACKAGE).is_file()


#: Printed as JSON in the sourced environment: what ``ros2 run`` and the node look up.
PROBE = """
import json, sys
from importlib import metadata
from ament_index_python.packages import get_package_prefix, get_package_share_directory
import xirvio_ros
from xirvio_ros.core.shipped import default_model_path
dist = metadata.distribution('xirvio_ros')
points = [ep for ep in dist.entry_points if ep.group == 'console_scripts']
json.dump({
    'prefix': get_package_prefix('xirvio_ros'),
    'share': get_package_share_directory('xirvio_ros'),
    'module': xirvio_ros.__file__,
    'dist': str(dist.locate_file('')),
    'scripts': sorted(ep.name for ep in points if callable(ep.load())),
    'model': str(default_model_path()),
}, sys.stdout)
"""


def test_sourced_install_is_found_by_ament_index_and_its_entry_point_runs(workspace):
    env = workspace.sourced_env()
    proc = _run([sys.executable, '-c', PROBE], workspace.path, env)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout)
    assert Path(found['prefix']) == workspace.install
    share = workspace.install / 'share' / PACKAGE
    assert Path(found['share']) == share
    assert Path(found['model']) == share / 'models' / 'xirvio_synth.ts'  # the node's default
    assert found['scripts'] == ['vio_node', 'xirvio']
    # The workspace's copy shadows any other install (make setup's editable one here).
    module, dist = Path(found['module']), Path(found['dist'])
    if workspace.symlink:  # the build folder links the sources
        build = workspace.path / 'build' / PACKAGE
        assert module == build / PACKAGE / '__init__.py' and dist == build
        assert module.resolve() == ROOT / PACKAGE / '__init__.py'
    else:
        assert module.is_relative_to(workspace.install) and module.resolve() == module
        assert dist.is_relative_to(workspace.install)
    # What `ros2 run xirvio_ros xirvio --version` runs: lib/<package>/<executable> of the prefix.
    script = Path(found['prefix']) / 'lib' / PACKAGE / 'xirvio'
    run = _run([str(script), '--version'], workspace.path, env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ['xirvio', VERSION]


def _skip_reason(skipped: ET.Element) -> str:
    """Return the reason of a junit ``<skipped>``; a skipped module reports it in the text."""
    message, text = skipped.get('message', ''), (skipped.text or '').strip()
    if message != 'collection skipped':
        return message
    found = re.search(r"Skipped: (.*)'\)$", text)  # ('path', line, 'Skipped: reason')
    return found.group(1) if found else text


def _junit(path: Path) -> dict[tuple[str, str], tuple[str, str]]:
    """Return ``{(class, name): (outcome, skip reason)}`` of a pytest junit xml file."""
    results = {}
    for case in ET.parse(path).iter('testcase'):
        # colcon passes --junit-prefix=xirvio_ros: 'xirvio_ros.test.core.test_options'.
        cls = re.sub(rf'^{PACKAGE}\.?', '', case.get('classname', ''))
        outcome, reason = 'passed', ''
        for child in case:
            if child.tag in ('skipped', 'failure', 'error'):
                outcome = child.tag
                reason = _skip_reason(child) if outcome == 'skipped' else ''
        results[(cls, case.get('name'))] = (outcome, reason)
    return results


@pytest.fixture(scope='module')
def direct(tmp_path_factory) -> dict[tuple[str, str], tuple[str, str]]:
    """Return the junit results of SUBSET run by pytest itself, as ``make test`` runs it."""
    xml = tmp_path_factory.mktemp('direct') / 'pytest.xml'
    proc = subprocess.run(
        [sys.executable, '-m', 'pytest', '-q', *SUBSET, f'--junit-xml={xml}'],
        cwd=ROOT,
        env=_env(xml.parent),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return _junit(xml)


def test_colcon_test_runs_the_pytest_suite_and_test_result_counts_it(workspace, direct):
    env = workspace.sourced_env()
    cmd = [str(COLCON), 'test', '--pytest-args', *SUBSET]
    tested = _run(cmd, workspace.path, env)
    assert tested.returncode == 0, tested.stdout + tested.stderr
    junit = workspace.path / 'build' / PACKAGE / 'pytest.xml'
    assert junit.is_file(), f'colcon test ran no pytest:\n{tested.stdout}'
    assert _junit(junit) == direct  # the same tests, outcomes, reasons

    result = _run([str(COLCON), 'test-result', '--verbose'], workspace.path, env)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = re.search(
        r'Summary: (\d+) tests, (\d+) errors, (\d+) failures, (\d+) skipped', result.stdout
    )
    assert summary, result.stdout
    tests, errors, failures, skipped = map(int, summary.groups())
    outcomes = [outcome for outcome, _ in direct.values()]
    assert tests == len(direct) > 0 and errors == failures == 0
    assert skipped == outcomes.count('skipped') and outcomes.count('passed') > 0
    assert _repo_litter() == workspace.litter
