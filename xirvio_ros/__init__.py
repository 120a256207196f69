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

The package is built in layers (:data:`LAYERS`, lowest first). A module imports only modules of
its own layer and of the layers its row names; ``test/test_layers.py`` derives the import graph
of the whole package, function-local imports included, and fails on any other edge and on any
circle.

- ``core``: errors, files, geometry, names of frames and topics, option ranges, IMU maths,
  metrics, DIS flow, plots. No torch model, no ROS.
- ``data``: the KITTI readers. ``synth``: the synthetic world that writes KITTI-format data.
- ``modelfile``: loading a ``.ts`` model file with ``torch.jit`` and its metadata contract, the
  one inference path (Monte-Carlo draws, their mean and covariance) shared by runtime and
  evaluation, and the native kernel that runs a loaded file's iterations.
- ``model``: the eager PyTorch model. ``learning``: training, checkpoints, export, evaluation.
- ``runtime``: the ROS-free core of the node (sync, engine, estimator, integrator, extrinsic).
  It sees a model only through ``modelfile``; it never imports the eager model or training.
- ``messages``: ROS messages without rclpy (message <-> numpy, builders, diagnostics).
- ``bag``: rosbag2 through ``rosbags``: kitti2bag, reading, replay.
- ``node``: the node and its entry point, which wire ROS to the runtime (no bag code);
  ``ros``: ``xirvio play`` and the live-run helpers. These two are the only ones that import
  rclpy.
- ``app``: the ``xirvio`` command, the demo and the benchmarks.
"""

__version__ = '0.1.0'

#: (layer, its modules and subpackages, the layers it may import), lowest first.
LAYERS = (
    ('core', ('errors', 'fsutil', 'geometry', 'names', 'options', 'imu', 'metrics', 'device',
              'shipped', 'dis_flow', 'plots', 'uncertainty', 'camera', 'adaptive'), ()),
    ('data', ('kitti',), ('core',)),
    ('synth', ('synth',), ('core', 'data')),
    ('modelfile', ('modelfile', 'inference', 'native'), ('core',)),
    ('model', ('model',), ('core',)),
    ('learning', ('train', 'checkpoint', 'export', 'evaluation'),
     ('core', 'data', 'synth', 'modelfile', 'model')),
    ('runtime', ('runtime',), ('core', 'modelfile')),
    ('messages', ('messages',), ('core', 'runtime')),
    ('bag', ('bag',), ('core', 'data', 'runtime', 'messages')),
    ('node', ('node', 'vio_node'), ('core', 'runtime', 'messages')),
    ('ros', ('play', 'live'), ('core', 'runtime', 'messages', 'bag')),
    ('app', ('cli', 'demo', 'bench'),
     ('core', 'data', 'synth', 'modelfile', 'model', 'learning', 'runtime', 'messages', 'bag',
      'node', 'ros')),
)  # fmt: skip
#: The layers that may import rclpy and the ROS message packages.
ROS_LAYERS = ('node', 'ros')
