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

from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET


ROOT = Path(__file__).resolve().parents[1]


def test_package_xml_declares_what_the_node_needs():
    tree = ET.parse(ROOT / 'package.xml').getroot()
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


def test_pip_requirements_are_pinned():
    reqs = (ROOT / 'requirements.txt').read_text()
    assert 'torch==2.14.1' in reqs and 'torchvision==0.29.1' in reqs and 'rosbags==' in reqs


def test_console_scripts_and_ament_resource():
    setup = (ROOT / 'setup.py').read_text()
    assert (
        'vio_node = xirvio_ros.vio_node:entry_point' in setup
        and 'xirvio = xirvio_ros.cli:main' in setup
    )
    assert (ROOT / 'resource' / 'xirvio_ros').is_file()
    assert 'install_scripts=$base/lib/xirvio_ros' in (ROOT / 'setup.cfg').read_text()


#: vio_node's entry point in a Python where ``import rclpy`` fails (as without ROS).
NO_RCLPY = (
    "import sys; sys.modules['rclpy'] = None; from xirvio_ros.vio_node import main; "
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
