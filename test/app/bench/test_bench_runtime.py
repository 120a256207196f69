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

"""``xirvio bench runtime``: the weight-streaming bound of an iteration, the camera warp."""

import math

import torch
from xirvio_ros.app.bench.runtime import (
    BackendBench,
    bench_warp,
    Bound,
    critic_weight_bytes,
    iteration_bound,
    iteration_weight_bytes,
    lines,
    WARP_CAMERAS,
    warp_lines,
)
from xirvio_ros.learning.export import export_model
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
    # The critic's scoring of one more iteration: all of it but what its context makes once.
    for variant in ('tiny', 's'):
        c = Xirvio(preset(variant)).critic
        once = _count(c.encoder.proj) + c.encoder.pos.numel()
        once += sum(_count(layer.film) for layer in c.encoder.layers)
        assert critic_weight_bytes(Xirvio(preset(variant))) == 4 * (_count(c) - once)


def test_bound_and_report(tmp_path):
    torch.manual_seed(0)
    cfg = preset('tiny')
    model = Xirvio(cfg).eval()
    export_model(model, cfg, {}, tmp_path / 'm.ts', raft_weights=None)
    path = tmp_path / 'm.ts'
    plain = Engine(path, 'cpu', native=False)
    engine = Engine(path, 'cpu')
    bound = iteration_bound(model, engine, repeats=2, high=4, torchscript=plain)
    assert bound.weight_bytes == iteration_weight_bytes(model)
    assert bound.critic_bytes == critic_weight_bytes(model) and bound.both_stream_ms > 0
    assert bound.stream_ms > 0 and bound.ratio == bound.iteration_ms / bound.stream_ms
    assert bound.backend == engine.iterations_backend
    if engine.native is not None:  # a C compiler here: the kernel and TorchScript both timed
        # (their difference of 4 and 1 tiny iterations, a few microseconds: any sign)
        assert math.isfinite(bound.kernel_ms) and math.isfinite(bound.torchscript_ms)
    stages = {'encoders': 1.0, 'transformer': 2.0, 'critic': 0.5}
    bound = Bound(10_600_000, 0.8, 1.2, 'native', 4.0, 0.9, 9_400_000, 1.2)
    bench = BackendBench('dis', 5.0, 7.0, {16: stages}, {16: 20.0}, {16: 34.0}, 900.0, bound)
    text = '\n'.join(lines([bench], 's'))
    assert '10.60 MB of weights an iteration; a matrix-vector product over as many bytes ' \
        "takes 0.800 ms here (with the critic's 9.40 MB that scoring it reads: 1.200 ms)" \
        in text  # fmt: skip
    assert 'native kernel: 0.900 ms, 1.12x that bound' in text
    assert 'scoring included), native: 1.20 ms, 1.50x the bound of G_T, 1.00x that of the ' \
        '20.00 MB of both' in text  # fmt: skip
    assert 'torchscript: 4.00 ms, 5.00x the bound of G_T, 3.33x' in text


def test_warp_is_timed_for_each_camera_with_its_coverage():
    results = bench_warp((128, 256), repeats=2)
    assert [r.camera for r in results] == [c[0] for c in WARP_CAMERAS]
    by_name = {r.camera: r for r in results}
    # KITTI 00's own camera is the canonical one: it covers all of the view; a 4:3 camera of
    # 65 deg is narrower than KITTI's 81.6 deg and leaves black sides.
    assert by_name['KITTI 00-02'].coverage > 0.99
    assert 0.5 < by_name['VGA 4:3 65 deg'].coverage < 0.9
    assert all(r.warp_ms > 0 for r in results)
    text = '\n'.join(warp_lines(results, (128, 256)))
    assert 'camera warp into the canonical 128x256 view' in text
    assert (
        f'KITTI 00-02        1241x376: {by_name["KITTI 00-02"].warp_ms:5.2f} ms, coverage 100 %'
        in text
    )
