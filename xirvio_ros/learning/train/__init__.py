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
XIRVIO training (``xirvio train``), one module per job.

- ``config``: :class:`TrainConfig`, one run's values; ``recipes``: the named presets of it
  (``paper``, ``ranked``, ``xirvio_ros``).
- ``splits``: the paper's KITTI split; ``windows``: training windows from KITTI-format data;
  ``flowcache``: the frozen flow backend's cache.
- ``losses``: the generator and critic losses; ``prior``: the gyro start pose's fit.
- ``trainer``: the model, optimisers and the kinds of step; ``critic_stage``: the critic
  stage's batches, rate and time reserve; ``distributed``: several processes.
- ``loop``: :func:`train`, the joint stage then the critic stage; ``logs``: its CSV files.
"""

from xirvio_ros import public_face


#: The public API, by the module of this package that holds each name.
_API = {
    'config': ('TrainConfig',),
    'critic_stage': (
        'SpeedBalancedBatches',
        'stage_changes',
        'stage_lr',
        'stage_reserve_s',
        'STAGE_SPEED_EDGES_M',
    ),
    'distributed': (
        'average_grads',
        'average_terms',
        'broadcast_parameters',
        'init_distributed',
        'local_rank',
        'world',
    ),
    'logs': (
        'LOG_FIELDS',
        'RunLog',
        'STAGE_FIELDS',
        'StageLog',
    ),
    'loop': ('adopt_model_settings', 'train'),
    'losses': (
        'adversarial_loss',
        'bias_losses',
        'critic_loss',
        'CriticTerms',
        'iteration_weights',
        'policy_loss',
        'pose_losses',
        'ranking_loss',
        'rotation_weights',
    ),
    'prior': ('fit_prior',),
    'recipes': (
        'DEFAULT_RECIPE',
        'FINETUNE',
        'FROM_MODEL',
        'RECIPES',
        'train_config',
    ),
    'splits': (
        'EVAL_SEQUENCES',
        'TRAIN_SEQUENCES',
        'training_sequences',
    ),
    'trainer': (
        'load_data',
        'model_config',
        'Trainer',
    ),
}
__all__, __getattr__, __dir__ = public_face(__name__, _API)
