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

"""ament_python package setup: colcon and pip both build from this file."""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup


PACKAGE = 'xirvio_ros'


def _requirements() -> list[str]:
    lines = (Path(__file__).parent / 'requirements.txt').read_text().splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.startswith('#')]


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/launch', glob('launch/*.py')),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.rviz')),
        (f'share/{PACKAGE}/models', glob('models/*.ts') + glob('models/*.md')),
    ],
    install_requires=_requirements(),
    zip_safe=True,
    maintainer='xirvio_ros maintainers',
    maintainer_email='maintainers@xirvio-ros.invalid',
    description='XIRVIO visual-inertial odometry for ROS 2 Jazzy',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'vio_node = xirvio_ros.vio_node:entry_point',
            'xirvio = xirvio_ros.cli:main',
        ],
    },
)
