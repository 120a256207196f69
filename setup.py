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
ament_python package setup: colcon and pip both build from this file.

Every path is taken from the folder this file really is in (symlinks resolved), not from the
working directory nor the unresolved ``__file__``: ``colcon build --symlink-install`` runs it
as a symlink from ``build/xirvio_ros``, where only the package and its data files are linked.
The data files are listed relative to that folder, as setuptools and colcon want them.
"""

from pathlib import Path

from setuptools import find_packages, setup


PACKAGE = 'xirvio_ros'
HERE = Path(__file__).resolve().parent


def _requirements() -> list[str]:
    lines = (HERE / 'requirements.txt').read_text().splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.startswith('#')]


def _files(*patterns: str) -> list[str]:
    """Return the files matching ``patterns`` in the source folder, relative to it, sorted."""
    found = {p for pattern in patterns for p in HERE.glob(pattern) if p.is_file()}
    return sorted(p.relative_to(HERE).as_posix() for p in found)


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    # The C source of the native iterations, compiled where it runs (xirvio_ros/modelfile/native).
    package_data={f'{PACKAGE}.modelfile.native': ['iterate.c']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/launch', _files('launch/*.py')),
        (f'share/{PACKAGE}/config', _files('config/*.yaml', 'config/*.rviz')),
        # The shipped model and its notes; models/ also holds local exports (gitignored).
        (f'share/{PACKAGE}/models', ['models/xirvio_synth.ts', 'models/README.md']),
    ],
    install_requires=_requirements(),
    zip_safe=True,
    maintainer='xirvio_ros maintainers',
    maintainer_email='maintainers@xirvio-ros.invalid',
    description='XIRVIO visual-inertial odometry for ROS 2 Jazzy',
    license='Apache-2.0',
    # colcon test runs pytest when the 'test' extra names it (setuptools ignores tests_require).
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'vio_node = xirvio_ros.ros.vio_node:entry_point',
            'xirvio = xirvio_ros.app.cli:main',
        ],
    },
)
