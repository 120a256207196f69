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


"""The flow cache: computed once per settings, and RAFT flows equal to the runtime's input."""

from pathlib import Path

import cv2
import numpy as np
import torch
from xirvio_ros.learning.flowcache import cached_flows, FlowSettings, raft_flows
from xirvio_ros.model.config import preset
from xirvio_ros.model.encoders import RaftBackend, resize_flow
from xirvio_ros.model.xirvio import Xirvio


def test_flow_cache_reuses_and_keys(synth_odometry, tmp_path):
    paths = sorted((synth_odometry / 'sequences' / '00' / 'image_2').glob('*.png'))[:4]
    a = cached_flows(paths, FlowSettings(out_hw=(16, 32)), tmp_path, progress=False)
    assert len(list(tmp_path.glob('*.npy'))) == 1
    b = cached_flows(paths, FlowSettings(out_hw=(16, 32)), tmp_path, progress=False)
    np.testing.assert_array_equal(a, b)
    assert len(list(tmp_path.glob('*.npy'))) == 1
    cached_flows(paths, FlowSettings(preset='fast', out_hw=(16, 32)), tmp_path, progress=False)
    assert len(list(tmp_path.glob('*.npy'))) == 2
    # Flow is in pixels of the model's 256x512 image: the scene moves forward, so flow is not 0.
    assert float(np.abs(np.asarray(a, dtype=np.float32)).mean()) > 0.1


def test_raft_cache_and_runtime_give_the_encoder_equal_inputs(synth_odometry):
    images = sorted((synth_odometry / 'sequences' / '00' / 'image_0').glob('*.png'))[:3]
    cfg = preset('tiny').with_(flow_backend='raft_small', image_hw=(128, 256))
    torch.manual_seed(0)
    raft = RaftBackend(cfg, weights=None)
    settings = FlowSettings('raft_small', out_hw=cfg.flow_input_hw, image_hw=cfg.image_hw)
    cached = raft_flows(images, settings, False, raft)  # what training reads

    def rgb(p: Path) -> torch.Tensor:
        img = cv2.cvtColor(cv2.imread(str(p), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return torch.from_numpy(img).permute(2, 0, 1)[None]

    model = Xirvio(cfg).eval()
    for i in range(2):
        with torch.no_grad():
            full = raft(rgb(images[i]), rgb(images[i + 1]))  # what the runtime gets
            runtime_input = resize_flow(full, *cfg.flow_input_hw)
            cache_input = torch.from_numpy(np.asarray(cached[i], np.float32))[None]
            torch.testing.assert_close(cache_input, runtime_input, atol=2e-3, rtol=2e-3)
            torch.testing.assert_close(
                model.encode_flow(cache_input), model.encode_flow(full), atol=1e-3, rtol=1e-3
            )
