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
The exported model file: loading it, running it, and the native runner of its iterations.

``load`` reads a ``.ts`` file and checks its metadata contract, ``infer`` is the one inference
path (Monte-Carlo draws, their mean and covariance), ``native/`` runs a loaded file's
refinement iterations in a small C kernel.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'infer': (
        'Draws',
        'encode_flows',
        'has_adaptive',
        'infer_draws',
        'infer_windows',
        'mean_covariance',
    ),
    'load': (
        'check_metadata',
        'DEFAULT_FRAME_INTERVAL_S',
        'FORMAT_VERSION',
        'IMU_CONVENTION',
        'is_torchscript',
        'load_exported',
        'METADATA_NAME',
        'model_view',
        'read_metadata',
        'smoke_test',
        'VARIANT_ARCHITECTURES',
    ),
    'operators': (
        'ALLOWED_OPERATORS',
        'check_archive',
        'check_operators',
        'checked_before',
        'graph_operators',
        'remember_checked',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
