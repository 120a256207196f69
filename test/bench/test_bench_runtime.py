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

"""``xirvio bench runtime``: the weight-streaming bound of an iteration beside its time."""

import torch
from xirvio_ros.bench.runtime import (
    BackendBench,
    Bound,
    iteration_bound,
    iteration_weight_bytes,
    lines,
)
from xirvio_ros.export import export_model
from xirvio_ros.model.config import preset
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.runtime.engine import Engine


def _count(module):
    return sum(p.numel() for p in module.parameters())


def test_an_iteration_reads_the_decoder_but_not_what_a_call_fixes():
    # G_T's parameters less the encoder (the memory), the FiLM layers and the cross-attention's
    # projections but its output bias (folded into keys and values once a call), plus those
    # folded keys and values: what one iteration reads, in float32 bytes.
    for variant in ('tiny', 's'):
        model = Xirvio(preset(variant))
        t, d = model.transformer, model.feature_width
        once = _count(t.encoder)
        folded = 0
        for layer in t.layers:
            once += _count(layer.film1) + _count(layer.film2) + _count(layer.cross_attn) - d
            folded += layer.heads * 3 * (2 * d + 1)
        assert iteration_weight_bytes(model) == 4 * (_count(t) - once + folded)
    assert 8.5e6 < iteration_weight_bytes(Xirvio(preset('s'))) < 9e6  # S: about 2.2 M values


def test_bound_and_report(tmp_path):
    torch.manual_seed(0)
    cfg = preset('tiny')
    model = Xirvio(cfg).eval()
    export_model(model, cfg, {}, tmp_path / 'm.ts', raft_weights=None)
    bound = iteration_bound(model, Engine(tmp_path / 'm.ts', 'cpu'), repeats=2, high=4)
    assert bound.weight_bytes == iteration_weight_bytes(model)
    assert bound.stream_ms > 0 and bound.ratio == bound.iteration_ms / bound.stream_ms
    stages = {'encoders': 1.0, 'transformer': 2.0, 'critic': 0.5}
    bench = BackendBench('dis', 5.0, 7.0, {16: stages}, {16: 20.0}, {16: 34.0}, 900.0,
                         Bound(10_600_000, 0.8, 1.2))  # fmt: skip
    text = '\n'.join(lines([bench], 's'))
    assert 'per iteration 1.20 ms' in text and '10.60 MB of weights an iteration' in text
    assert 'takes 0.80 ms here: 1.50x that bound' in text
