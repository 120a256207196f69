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
Find the shipped model: ``share/xirvio_ros/models`` once installed, ``models/`` in a checkout.

The node's ``model_path`` defaults to :data:`SHIPPED_MODEL` found here.
"""

from __future__ import annotations

from pathlib import Path

from xirvio_ros.core.errors import XirvioError


SHIPPED_MODEL = 'xirvio_synth.ts'
PACKAGE = 'xirvio_ros'


def model_dirs() -> list[Path]:
    """Return the folders searched for shipped models, installed share folder first."""
    dirs = []
    try:
        from ament_index_python.packages import (
            get_package_share_directory,
            PackageNotFoundError,
        )

        try:
            dirs.append(Path(get_package_share_directory(PACKAGE)) / 'models')
        except (PackageNotFoundError, OSError, KeyError, ValueError):
            pass  # not installed with colcon, or no AMENT_PREFIX_PATH (pip wheels only)
    except ImportError:
        pass
    dirs.append(Path(__file__).resolve().parents[2] / 'models')  # a source checkout (pip -e)
    return dirs


def default_model_path(name: str = SHIPPED_MODEL) -> Path:
    """
    Return the shipped model ``name``.

    Raises
    ------
    XirvioError
        When no searched folder holds it.

    """
    for folder in model_dirs():
        if (folder / name).is_file():
            return folder / name
    where = ', '.join(str(d) for d in model_dirs())
    raise XirvioError(
        f'no shipped model {name} in {where}; pass -p model_path:=PATH to an exported .ts file '
        '(xirvio export)'
    )
