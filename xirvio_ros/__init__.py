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
xirvio_ros: XIRVIO visual-inertial odometry as a ROS 2 Jazzy package.

The package is built in layers, one folder each (:data:`LAYERS`, lowest first). A module imports
only modules of its own folder and of the folders its row names; ``test/test_layers.py`` derives
the import graph of the whole package, function-local imports included, and fails on any other
edge, on any circle between modules and on any circle between the folders of one parent.
``docs/architecture.md`` describes each layer.

- ``core``: errors, names, geometry, IMU maths, cameras, metrics, uncertainty, option ranges,
  the adaptive stop rule, DIS flow, the compute device. No model, no file output, no ROS.
- ``files``: atomic outputs, ownership marks, run locks, text and image files, plot files.
- ``kitti``: the KITTI readers. ``synth``: the synthetic world that writes KITTI-format data.
- ``model``: the eager PyTorch model.
- ``modelfile``: the exported ``.ts`` file: loading and its metadata contract, the one inference
  path, and the native runner of a loaded file's iterations.
- ``learning``: training, checkpoints, export, calibration, evaluation.
- ``runtime``: the ROS-free core of the node; it sees a model only through ``modelfile``.
- ``messages``: ROS messages without rclpy (message <-> numpy, builders, diagnostics).
- ``bag``: rosbag2 through ``rosbags``: reading, the one writer, kitti2bag, euroc2bag, replay.
- ``ros``: the node, its entry point, ``xirvio play``, the recorder and the live runs; the only
  folder that imports rclpy.
- ``app``: the ``xirvio`` command, the demo and the benchmarks.
"""

from collections.abc import Callable
import importlib
import sys
from typing import Any


__version__ = '0.1.0'

#: (layer folder, the layers it may import), lowest first.
LAYERS = (
    ('core', ()),
    ('files', ('core',)),
    ('kitti', ('core', 'files')),
    ('synth', ('core', 'files', 'kitti')),
    ('model', ('core',)),
    ('modelfile', ('core', 'files')),
    ('learning', ('core', 'files', 'kitti', 'synth', 'model', 'modelfile')),
    ('runtime', ('core', 'modelfile')),
    ('messages', ('core',)),
    ('bag', ('core', 'files', 'kitti', 'runtime', 'messages')),
    ('ros', ('core', 'files', 'runtime', 'messages', 'bag')),
    ('app', ('core', 'files', 'kitti', 'synth', 'model', 'modelfile', 'learning', 'runtime',
             'messages', 'bag', 'ros')),
)  # fmt: skip
#: The layers that may import rclpy and the ROS message packages.
ROS_LAYERS = ('ros',)


def public_face(
    package: str, api: dict[str, tuple[str, ...]]
) -> tuple[list[str], Callable[[str], Any], Callable[[], list[str]]]:
    """
    Return ``__all__``, ``__getattr__`` and ``__dir__`` of a subpackage's public face.

    ``api`` maps each module of ``package`` to the public names it holds. A name is imported
    from its module when it is first used (PEP 562), so that ``import xirvio_ros.core`` stays
    as cheap as the modules a caller uses: the ``xirvio`` command starts without torch.
    """
    where = {name: f'{package}.{module}' for module, names in api.items() for name in names}

    def __getattr__(name: str) -> Any:  # noqa: N807 (the module hook's own name)
        if name not in where:
            raise AttributeError(f'module {package!r} has no attribute {name!r}')
        value = getattr(importlib.import_module(where[name]), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:  # noqa: N807
        return sorted(set(where) | set(vars(sys.modules[package])))

    return sorted(where, key=str.lower), __getattr__, __dir__


__all__ = ['LAYERS', 'ROS_LAYERS', '__version__', 'public_face']
