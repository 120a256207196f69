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

"""The XIRVIO model: configuration, encoders, policy, pose transformer, critic."""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'config': (
        'NORMS',
        'preset',
        'VARIANTS',
        'xirvio_l',
        'xirvio_m',
        'xirvio_s',
        'XirvioConfig',
    ),
    'critic': (
        'Critic',
        'CriticContext',
    ),
    'encoders': (
        'FlowEncoder',
        'ImuEncoder',
        'RaftBackend',
        'ResBlock1d',
        'resize_flow',
    ),
    'policy': (
        'apply_weights',
        'PolicyEncoder',
        'shifted_softplus',
    ),
    'transformer': (
        'Film',
        'PoseTransformer',
        'TransformerEncoder',
    ),
    'xirvio': (
        'parameter_counts',
        'Xirvio',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
