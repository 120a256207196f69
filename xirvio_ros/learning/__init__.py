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
Learning: training, its data, checkpoints, export, calibration and evaluation.

``train/`` holds the training loop and its parts; the windows and the flow cache, which
training and evaluation both read, sit beside it, and so does the calibration.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'calibrate': ('calibrate',),
    'checkpoint': (
        'checkpoint_config',
        'CKPT_FORMAT',
        'init_checkpoint',
        'load_weights',
        'model_from_checkpoint',
        'read_checkpoint',
        'write_checkpoint',
    ),
    'evaluate': (
        'DEFAULT_REPEATS',
        'encode_visual',
        'EvalModel',
        'evaluate_sequence',
        'gyro_follow',
        'gyro_in_camera',
        'imu_only_baseline',
        'load_eval_items',
        'load_model',
        'run_eval',
        'run_windows',
        'sequence_consistency',
        'step_owner',
        'trajectory',
        'window_pose_loss',
    ),
    'export': (
        'calibrate_model_file',
        'check_model_output',
        'export_checkpoint',
        'export_model',
        'export_model_file',
        'ExportedXirvio',
        'metadata',
        'NoFlowBackend',
    ),
    'flowcache': (
        'cached_flows',
        'FlowSettings',
        'raft_flows',
    ),
    'windows': (
        'list_sequences',
        'load_sequence',
        'SequenceSteps',
        'split_validation',
        'WindowSet',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
