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

"""Install layout, as colcon's ament_python build makes it, and the static check of node.py."""

import ast
from importlib import metadata
import os
from pathlib import Path
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest


ROOT = Path(__file__).resolve().parents[1]


PACKAGE_XML = ET.parse(ROOT / 'package.xml').getroot()


@pytest.fixture(scope='module')
def prefix(tmp_path_factory):
    """Install the package into a fresh prefix with the setuptools commands colcon runs."""
    tmp_path = tmp_path_factory.mktemp('install')
    src = tmp_path / 'src'
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            '.venv', '.typing', '*.egg-info', 'build', '.git', 'demo_out', 'bags', 'runs',
            '__pycache__',
        ),
    )  # fmt: skip
    prefix = tmp_path / 'install'
    cmd = [sys.executable, 'setup.py', '-q', 'egg_info', '--egg-base', str(tmp_path)]
    cmd += ['build', '--build-base', str(tmp_path / 'build'), 'install', '--prefix', str(prefix)]
    cmd += ['--single-version-externally-managed', '--record', str(tmp_path / 'record.txt')]
    proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return prefix


def _site_packages(prefix: Path) -> Path:
    (site,) = prefix.glob('lib/python*/site-packages')
    return site


def test_install_puts_scripts_where_ros2_run_looks_and_data_under_share(prefix):
    for script in ('vio_node', 'xirvio'):
        assert (prefix / 'lib' / 'xirvio_ros' / script).is_file(), script
    share = prefix / 'share' / 'xirvio_ros'
    assert (share / 'package.xml').read_bytes() == (ROOT / 'package.xml').read_bytes()
    assert {p.name for p in (share / 'launch').iterdir()} == {
        'vio.launch.py',
        'kitti_replay.launch.py',
    }
    assert (share / 'config' / 'xirvio.yaml').is_file() and (
        share / 'config' / 'kitti.rviz'
    ).is_file()
    assert (share / 'models' / 'README.md').is_file()
    # The node's default model_path: the shipped model, byte for byte.
    shipped = ROOT / 'models' / 'xirvio_synth.ts'
    assert (share / 'models' / shipped.name).read_bytes() == shipped.read_bytes()
    assert (
        prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'xirvio_ros'
    ).is_file()


def test_installed_metadata_has_the_package_xml_version_and_both_entry_points(prefix):
    (dist,) = [
        d for d in metadata.distributions(path=[str(_site_packages(prefix))])
        if d.metadata['Name'] == 'xirvio_ros'
    ]  # fmt: skip
    assert dist.version == PACKAGE_XML.findtext('version')
    points = {ep.name: ep.value for ep in dist.entry_points if ep.group == 'console_scripts'}
    assert set(points) == {'vio_node', 'xirvio'}
    assert all(value.startswith('xirvio_ros.') for value in points.values()), points


def test_installed_xirvio_script_runs_from_the_prefix(prefix):
    env = {**os.environ, 'PYTHONPATH': str(_site_packages(prefix))}
    script = prefix / 'lib' / 'xirvio_ros' / 'xirvio'
    proc = subprocess.run(
        [sys.executable, str(script), '--version'], capture_output=True, text=True, env=env,
        timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['xirvio', PACKAGE_XML.findtext('version')]
    where = subprocess.run(
        [sys.executable, '-c', 'import xirvio_ros; print(xirvio_ros.__file__)'],
        capture_output=True, text=True, env=env, cwd=prefix,
    )  # fmt: skip
    assert Path(where.stdout.strip()).is_relative_to(prefix), where.stdout


def _imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split('.')[0])
    return names


def test_package_xml_lists_every_ros_import_of_the_node_and_launch_files():
    execs = {e.text for e in PACKAGE_XML.findall('exec_depend')}
    python = set(sys.stdlib_module_names) | {'__future__', 'numpy', 'tqdm', 'xirvio_ros'}
    python |= {'rosbags', 'torch'}  # from pip (requirements.txt), as package.xml notes
    files = sorted((ROOT / 'xirvio_ros' / 'ros').glob('*.py'))  # the layer that imports ROS
    files += sorted((ROOT / 'launch').glob('*.py'))
    ros_names = {'tf2_ros': 'tf2_ros_py', 'numpy': 'python3-numpy'}
    for path in files:
        for name in _imported_packages(path) - python:
            assert ros_names.get(name, name) in execs, f'{path.name} imports {name}'


def _mypy():
    if shutil.which('mypy', path=str(Path(sys.executable).parent)) is None:
        pytest.skip('mypy not installed (make setup installs it)')
    pytest.importorskip('rclpy', reason='rclpy not installed (requirements-ros.txt)')
    return str(Path(sys.executable).parent / 'mypy')


def test_node_passes_the_static_rclpy_check():
    proc = subprocess.run(
        [_mypy(), 'xirvio_ros/ros/node.py'], cwd=ROOT, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout


def test_static_check_catches_a_wrong_rclpy_call(tmp_path):
    mypy = _mypy()
    bad = (ROOT / 'xirvio_ros' / 'ros' / 'node.py').read_text()
    bad = bad.replace("self.create_subscription(Imu, 'imu', self._on_imu, imu_qos)",
                      "self.create_subscription(Imu, 'imu', self._on_imu)")  # fmt: skip
    assert 'self._on_imu)' in bad
    pkg = tmp_path / 'xirvio_ros' / 'ros'
    pkg.mkdir(parents=True)
    (pkg / 'node.py').write_text(bad)
    shutil.copy(ROOT / 'mypy.ini', tmp_path / 'mypy.ini')
    proc = subprocess.run(
        [mypy, 'xirvio_ros/ros/node.py'], cwd=tmp_path, capture_output=True, text=True
    )
    assert proc.returncode == 1 and 'create_subscription' in proc.stdout
