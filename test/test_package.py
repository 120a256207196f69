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

"""Package metadata through its public results: package.xml, the installed distribution."""

from importlib import metadata
from pathlib import Path
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
import xirvio_ros


ROOT = Path(__file__).resolve().parents[1]
PACKAGE_XML = ET.parse(ROOT / 'package.xml').getroot()


def _installed(name: str) -> metadata.Distribution:
    try:
        return metadata.distribution(name)
    except metadata.PackageNotFoundError:
        pytest.skip(f'{name} is not installed (make setup installs it)')


def test_package_xml_declares_what_the_node_needs():
    tree = PACKAGE_XML
    assert tree.get('format') == '3' and tree.findtext('name') == 'xirvio_ros'
    assert tree.find('export/build_type').text == 'ament_python'
    execs = {e.text for e in tree.findall('exec_depend')}
    for dep in (
        'rclpy',
        'sensor_msgs',
        'nav_msgs',
        'geometry_msgs',
        'std_msgs',
        'builtin_interfaces',
        'tf2_ros_py',
        'diagnostic_msgs',
        'rosgraph_msgs',
        'launch',
        'launch_ros',
        'python3-numpy',
        'python3-scipy',
        'python3-opencv',
    ):
        assert dep in execs, dep
    tests = {e.text for e in tree.findall('test_depend')}
    assert {
        'ament_copyright',
        'ament_flake8',
        'ament_pep257',
        'python3-pytest',
        'launch_testing',
        'launch_testing_ros',
    } <= tests


def test_one_version_everywhere():
    """package.xml, ``xirvio_ros.__version__``, the installed metadata and --version agree."""
    version = PACKAGE_XML.findtext('version')
    assert re.fullmatch(r'\d+\.\d+\.\d+', version), version
    assert xirvio_ros.__version__ == version
    assert _installed('xirvio_ros').version == version
    proc = subprocess.run(
        [sys.executable, '-m', 'xirvio_ros.app.cli', '--version'],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0 and proc.stdout.split() == ['xirvio', version]


#: ``NAME==VERSION``, optionally with extras, as pip writes a pin.
PIN = re.compile(r'([A-Za-z0-9_.-]+)(?:\[[^\]]*\])?==(\S+)')


def _pins(name: str) -> dict[str, str]:
    pins = {}
    for line in (ROOT / name).read_text().splitlines():
        match = PIN.fullmatch(line.split('#')[0].strip())
        if match:
            pins[match.group(1)] = match.group(2)
    return pins


def _check_installed_as_pinned(pins: dict[str, str]) -> None:
    for name, version in pins.items():
        installed = _installed(name).version
        assert installed.split('+')[0] == version, f'{name}: pinned {version}, got {installed}'


def test_the_large_runtime_requirements_are_pinned_and_installed_as_pinned():
    pins = _pins('requirements.txt')
    assert {'torch', 'torchvision', 'rosbags'} <= set(pins), pins
    _check_installed_as_pinned(pins)


def test_the_ros_wheels_are_pinned_and_installed_as_pinned():
    pins = _pins('requirements-ros.txt')
    assert {'ros-jazzy-rclpy', 'ros-jazzy-common-interfaces'} <= set(pins), pins
    _check_installed_as_pinned(pins)  # skips on a Jazzy install, which has no such wheels


def test_console_scripts_are_the_installed_entry_points():
    dist = _installed('xirvio_ros')
    points = {ep.name: ep for ep in dist.entry_points if ep.group == 'console_scripts'}
    assert set(points) == {'vio_node', 'xirvio'}
    for point in points.values():
        assert callable(point.load()), point


def test_ament_resource_marker_exists():
    assert (ROOT / 'resource' / 'xirvio_ros').is_file()


#: vio_node's entry point in a Python where ``import rclpy`` fails (as without ROS).
NO_RCLPY = (
    "import sys; sys.modules['rclpy'] = None; from xirvio_ros.ros.vio_node import main; "
    'sys.exit(main())'
)


def test_vio_node_without_rclpy_fails_with_one_clear_line():
    proc = subprocess.run(
        [sys.executable, '-c', NO_RCLPY],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1 and 'rclpy not found' in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_test_files_have_unique_names():
    """Pytest imports test files by basename (rootdir mode): two alike fail at collection."""
    names = [p.name for p in (Path(__file__).parent).rglob('test_*.py')]
    assert sorted(n for n in set(names) if names.count(n) > 1) == []
