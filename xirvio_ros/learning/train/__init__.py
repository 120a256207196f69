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
