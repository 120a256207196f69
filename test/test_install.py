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
from pathlib import Path
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest


ROOT = Path(__file__).resolve().parents[1]


def test_install_into_a_fresh_prefix(tmp_path):
    src = tmp_path / 'src'
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            '.venv', '.typing', '*.egg-info', 'build', '.git', 'demo_out', 'bags', '__pycache__'
        ),
    )
    prefix = tmp_path / 'install'
    cmd = [sys.executable, 'setup.py', '-q', 'egg_info', '--egg-base', str(tmp_path)]
    cmd += ['build', '--build-base', str(tmp_path / 'build'), 'install', '--prefix', str(prefix)]
    cmd += ['--single-version-externally-managed', '--record', str(tmp_path / 'record.txt')]
    proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for script in ('vio_node', 'xirvio'):
        assert (prefix / 'lib' / 'xirvio_ros' / script).is_file(), script
    share = prefix / 'share' / 'xirvio_ros'
    assert (share / 'package.xml').is_file()
    assert {p.name for p in (share / 'launch').iterdir()} == {
        'vio.launch.py',
        'kitti_replay.launch.py',
    }
    assert (share / 'config' / 'xirvio.yaml').is_file() and (
        share / 'config' / 'kitti.rviz'
    ).is_file()
    assert (share / 'models' / 'README.md').is_file()
    assert (
        prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'xirvio_ros'
    ).is_file()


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
    execs = {e.text for e in ET.parse(ROOT / 'package.xml').getroot().findall('exec_depend')}
    python = set(sys.stdlib_module_names) | {'__future__', 'numpy', 'tqdm', 'xirvio_ros'}
    python |= {'rosbags', 'torch'}  # from pip (requirements.txt), as package.xml notes
    files = [ROOT / 'xirvio_ros' / n for n in ('node.py', 'vio_node.py', 'play.py')]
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
        [_mypy(), 'xirvio_ros/node.py'], cwd=ROOT, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout


def test_static_check_catches_a_wrong_rclpy_call(tmp_path):
    mypy = _mypy()
    bad = (ROOT / 'xirvio_ros' / 'node.py').read_text()
    bad = bad.replace("self.create_subscription(Imu, 'imu', self._on_imu, imu_qos)",
                      "self.create_subscription(Imu, 'imu', self._on_imu)")  # fmt: skip
    assert 'self._on_imu)' in bad
    pkg = tmp_path / 'xirvio_ros'
    pkg.mkdir()
    (pkg / 'node.py').write_text(bad)
    shutil.copy(ROOT / 'mypy.ini', tmp_path / 'mypy.ini')
    proc = subprocess.run(
        [mypy, 'xirvio_ros/node.py'], cwd=tmp_path, capture_output=True, text=True
    )
    assert proc.returncode == 1 and 'create_subscription' in proc.stdout
