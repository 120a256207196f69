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

"""Fixtures for runtime tests (``tiny_model`` and ``synth_bag`` come from ``test/conftest.py``)."""

from pathlib import Path

import pytest


@pytest.fixture(scope='session')
def steady_model(tiny_model, tmp_path_factory) -> Path:
    """
    Return the tiny model made to estimate the fixture's mean step for every window, exported.

    Two training steps leave the tiny model's steps near zero, so a test of how frames are
    paired would pass whatever the pairing. Here the pose head's weights are zero and its bias
    the mean step, and the critic scores every iteration alike (so it picks the first): every
    window's estimate is one frame interval of the mean motion, and pairing frames 0.2 s apart
    shows as half the distance. (Training that far takes minutes on a CPU.)
    """
    import torch
    from xirvio_ros.learning.export import export_checkpoint

    run = tiny_model.parent / 'run' / 'ckpt.pt'
    ckpt = torch.load(run, map_location='cpu', weights_only=False)
    r = float(ckpt['config'].get('rotation_scale', 1.0))
    scale = torch.tensor([1.0, 1.0, 1.0, r, r, r])
    state = ckpt['model']
    state['transformer.head.weight'] = torch.zeros_like(state['transformer.head.weight'])
    state['transformer.head.bias'] = torch.tensor(ckpt['target_mean']) * scale
    state['critic.score.weight'] = torch.zeros_like(state['critic.score.weight'])
    for key in [k for k in state if k.startswith('prior_')]:  # a start pose from the gyro
        state[key] = torch.zeros_like(state[key])
    base = tmp_path_factory.mktemp('steady')
    torch.save(ckpt, base / 'ckpt.pt')
    path = base / 'steady.ts'
    export_checkpoint(base / 'ckpt.pt', path)
    return path
