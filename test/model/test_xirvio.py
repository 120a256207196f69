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

"""XIRVIO model components: shapes, the shifted softplus, accumulation, selection, scripting."""

import pytest
import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.model.config import preset, xirvio_l, xirvio_m, xirvio_s, XirvioConfig
from xirvio_ros.model.critic import Critic
from xirvio_ros.model.encoders import FlowEncoder, ImuEncoder, RaftBackend
from xirvio_ros.model.policy import PolicyEncoder, shifted_softplus
from xirvio_ros.model.transformer import PoseTransformer
from xirvio_ros.model.xirvio import parameter_counts, Xirvio


B, S, K = 2, 3, 11
STD6 = (0.02, 0.03, 0.5, 0.003, 0.015, 0.002)


@pytest.fixture(scope='module')
def tiny():
    torch.manual_seed(0)
    return Xirvio(preset('tiny')).eval()


def test_presets_match_paper_table():
    rows = [(c.feature_width, c.encoder_layers, c.transformer_layers, c.critic_layers,
             c.hidden_width, c.dropout) for c in (xirvio_s(), xirvio_m(), xirvio_l())]  # fmt: skip
    assert rows == [(256, 4, 4, 4, 512, 0.1), (384, 6, 4, 4, 768, 0.1), (512, 8, 4, 4, 1024, 0.1)]
    cfg = xirvio_s()
    assert (cfg.window_frames, cfg.imu_samples, cfg.image_hw, cfg.iterations) == (
        4,
        11,
        (256, 512),
        16,
    )


def test_config_roundtrip_and_checks():
    cfg = preset('tiny').with_(iterations=5, imu_mean=(0.1, 0, 9.8, 0, 0, 0))
    assert XirvioConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(Exception, match='divisible'):
        preset('tiny').with_(heads=5)
    with pytest.raises(Exception, match='unknown keys'):
        XirvioConfig.from_dict({**cfg.to_dict(), 'colour': 1})


@pytest.mark.parametrize('variant', ['tiny', 's'])
def test_component_shapes(variant):
    cfg = preset(variant)
    n = cfg.feature_width
    assert FlowEncoder(cfg)(torch.randn(B, 2, 64, 128)).shape == (B, n)
    assert ImuEncoder(cfg)(torch.randn(B, 3, K)).shape == (B, n)
    assert PolicyEncoder(cfg)(torch.randn(B, S, 3 * n)).shape == (B, 3, S)
    poses = PoseTransformer(cfg)(
        torch.randn(B, S, 3 * n), torch.randn(B, S, 2 * n), torch.randn(B, S, 16), 3
    )
    assert poses.shape == (B, 3, S, 6)
    critic = Critic(cfg)
    assert critic(
        torch.randn(B, S, 6), torch.randn(B, S, 3 * n), torch.randn(B, S, 2 * n)
    ).shape == (B,)
    assert critic.score_iterations(
        poses, torch.randn(B, S, 3 * n), torch.randn(B, S, 2 * n)
    ).shape == (
        B,
        3,
    )


def test_infer_shapes(tiny):
    pose, cov, weights, scores, selected = tiny.infer(
        torch.randn(B, S, 32), torch.randn(B, S, K, 6), 5, 4
    )
    assert pose.shape == (B, S, 6) and cov.shape == (B, S, 6, 6)
    assert weights.shape == (B, 3, S) and scores.shape == (B, 5) and selected.shape == (B,)
    assert torch.all(weights > 0)
    sym = cov - cov.transpose(-1, -2)
    assert torch.allclose(sym, torch.zeros_like(sym))
    assert torch.all(torch.linalg.eigvalsh(cov) > -1e-9)


@pytest.mark.parametrize('beta', [0.1, 0.5, 1.0, 3.0, 10.0])
def test_shifted_softplus_is_one_at_zero(beta):
    x = torch.linspace(-3, 20, 101)
    y = shifted_softplus(x, beta)
    assert shifted_softplus(torch.zeros(1), beta).item() == pytest.approx(1.0, rel=1e-6)
    assert torch.all(y > 0) and torch.all(y[1:] >= y[:-1])


def test_untrained_policy_weights_are_one(tiny):
    weights = tiny.policy(torch.randn(B, S, 96))
    assert torch.allclose(weights, torch.ones_like(weights))


def test_pose_is_sum_of_deltas(tiny):
    deltas = []
    scale = tiny.transformer.scale()
    hook = tiny.transformer.head.register_forward_hook(lambda m, i, o: deltas.append(o / scale))
    try:
        z = tiny.noise(B, torch.device('cpu'))
        poses, *_ = tiny.generate(torch.randn(B, S, 32), torch.randn(B, S, K, 6), 6, z)
    finally:
        hook.remove()
    assert len(deltas) == 6
    cumulative = torch.cumsum(torch.stack(deltas, dim=1), dim=1)
    torch.testing.assert_close(poses, cumulative, rtol=1e-5, atol=1e-6)


def test_selection_takes_best_critic_iteration(tiny):
    torch.manual_seed(3)
    vis, imu = torch.randn(B, S, 32), torch.randn(B, S, K, 6)
    # Make the iterations differ noticeably so that the critic's choice matters.
    with torch.no_grad():
        tiny.transformer.head.weight.normal_(std=0.5)
        torch.manual_seed(7)
        pose, _, _, scores, selected = tiny.infer(vis, imu, 8, 1)
        torch.manual_seed(7)
        z = tiny.noise(B, torch.device('cpu'))
        poses, _, enc, cond = tiny.generate(vis, imu, 8, z)
        expected_scores = tiny.critic.score_iterations(poses, enc, cond)
    torch.testing.assert_close(scores, expected_scores)
    best = expected_scores.argmax(dim=1)
    assert torch.equal(selected, best)
    torch.testing.assert_close(pose, poses[torch.arange(B), best])
    assert not torch.allclose(poses[:, 0], poses[:, -1])


def test_later_iterations_keep_the_rotation_of_the_first_k():
    # The same weights with rotation_iterations 2: the first two iterations are the model's of
    # every-iteration rotation, the later ones move the translation and keep iteration 2's
    # rotation; the adaptive loop does the same.
    torch.manual_seed(3)
    model = Xirvio(preset('tiny')).eval()
    vis, imu = torch.randn(B, S, 32), torch.randn(B, S, K, 6)
    with torch.no_grad():
        model.transformer.head.weight.normal_(std=0.5)  # iterations that differ noticeably
        z = model.noise(B, torch.device('cpu'))
        every = model.generate(vis, imu, 6, z)[0]  # [B, I, S, 6]
        model.transformer.rotation_iterations = 2
        kept = model.generate(vis, imu, 6, z)[0]
        torch.manual_seed(5)
        fixed = model.infer(vis, imu, 6, 2)
        torch.manual_seed(5)
        adaptive = model.infer_adaptive(vis, imu, 6, 2, 0.0, 6)
    torch.testing.assert_close(kept[:, :2], every[:, :2])
    for i in range(2, 6):
        assert torch.equal(kept[:, i, :, 3:], kept[:, 1, :, 3:])
        assert not torch.allclose(kept[:, i, :, :3], kept[:, i - 1, :, :3])
    assert not torch.allclose(every[:, 5, :, 3:], every[:, 1, :, 3:])
    for a, b in zip(adaptive, fixed, strict=True):
        torch.testing.assert_close(a, b, atol=1e-6, rtol=0)


def test_rotation_iterations_are_checked():
    with pytest.raises(XirvioError, match='rotation_iterations -1: expected >= 0'):
        preset('tiny').with_(rotation_iterations=-1).check()
    cfg = preset('tiny').with_(rotation_iterations=1)
    assert XirvioConfig.from_dict(cfg.to_dict()) == cfg


@pytest.mark.parametrize('iterations', [1, 2, 7, 16, 20])
def test_trained_for_16_runs_any_count(tiny, iterations):
    _, _, _, scores, selected = tiny.infer(
        torch.randn(1, S, 32), torch.randn(1, S, K, 6), iterations, 1
    )
    assert scores.shape == (1, iterations) and 0 <= int(selected) < iterations


@pytest.mark.parametrize(
    ('variant', 'iterations', 'pose_std', 'rotating'),
    [(v, i, (), 0) for v in ('tiny', 's') for i in (1, 4, 16)]
    + [('tiny', 4, STD6, 0), ('tiny', 6, (), 2)],
)
def test_eager_and_scripted_agree(variant, iterations, pose_std, rotating):
    # pose_std: a critic that divides the poses by their spread (pose normalisation);
    # rotating: only the first iterations refine the rotation.
    torch.manual_seed(0)
    cfg = preset(variant).with_(critic_pose_std=pose_std, rotation_iterations=rotating)
    model = Xirvio(cfg).eval()
    scripted = torch.jit.script(model)
    n = model.feature_width
    flow = torch.randn(2, 2, 64, 128) * 5
    vis, imu = torch.randn(2, S, n), torch.randn(2, S, K, 6)
    torch.testing.assert_close(
        scripted.encode_flow(flow), model.encode_flow(flow), atol=1e-5, rtol=0
    )
    torch.manual_seed(1)
    eager = model.infer(vis, imu, iterations, 2)
    torch.manual_seed(1)
    script = scripted.infer(vis, imu, iterations, 2)
    for a, b in zip(eager, script, strict=True):
        torch.testing.assert_close(b, a, atol=1e-5, rtol=0)


def test_parameter_counts_grow_with_variant():
    totals = [parameter_counts(Xirvio(preset(v)))['total'] for v in ('tiny', 's', 'm')]
    assert totals == sorted(totals) and totals[1] > 1_000_000


def test_model_info_prints_the_counts_of_the_code(capsys):
    from xirvio_ros.app.cli import main

    counts = {v: parameter_counts(Xirvio(preset(v))) for v in ('tiny', 's', 'm', 'l')}
    assert main(['model-info', '--markdown']) == 0
    header, rule, *rows = capsys.readouterr().out.splitlines()
    assert header.startswith('| variant | N_C |') and header.endswith('| critic | total |')
    assert rule == '|' + ' --- |' * 12
    assert [r.split(' | ')[0] for r in rows] == ['| tiny', '| s', '| m', '| l']
    for row, (v, n) in zip(rows, counts.items(), strict=True):
        cells = [c.strip() for c in row.strip('|').split('|')]
        assert cells[-2:] == [f'{n["critic"]:,}', f'{n["total"]:,}'], v
    assert main(['model-info', '--variant', 'tiny']) == 0
    text = capsys.readouterr().out.split()
    assert text[:2] == ['variant', 'N_C'] and f'{counts["tiny"]["critic"]:,}' in text


def test_raft_backend_random_weights_shapes():
    cfg = preset('tiny').with_(flow_backend='raft_small', image_hw=(128, 256))
    raft = RaftBackend(cfg, weights=None)
    img = torch.randint(0, 255, (1, 3, 48, 96), dtype=torch.uint8)
    with torch.no_grad():
        flow = raft(img, img)
    assert flow.shape == (1, 2, 128, 256)
    assert not any(p.requires_grad for p in raft.parameters())
    assert not raft.train().training


def test_critic_sees_poses_in_units_of_their_spread():
    # With critic_pose_std the score depends on pose / std only: doubling both changes nothing.
    torch.manual_seed(0)
    cfg = preset('tiny').with_(critic_pose_std=STD6)
    critic = Critic(cfg).eval()
    doubled = Critic(cfg.with_(critic_pose_std=tuple(2 * v for v in STD6))).eval()
    doubled.load_state_dict(critic.state_dict())
    n = cfg.feature_width
    poses = torch.randn(4, S, 6) * torch.tensor(STD6)
    feats, cond = torch.randn(4, S, 3 * n), torch.randn(4, S, 2 * n)
    torch.testing.assert_close(doubled(2 * poses, feats, cond), critic(poses, feats, cond))
    assert XirvioConfig.from_dict(cfg.to_dict()) == cfg
    for bad in ((1.0, 0.0, 1.0, 1.0, 1.0, 1.0), (1.0,) * 5, (float('nan'),) * 6):
        with pytest.raises(XirvioError, match='critic_pose_std'):
            cfg.with_(critic_pose_std=bad)
    for bad_p in (-0.1, 1.0):
        with pytest.raises(XirvioError, match='critic_dropout'):
            cfg.with_(critic_dropout=bad_p)


def test_critic_has_no_dropout_by_default():
    torch.manual_seed(0)
    cfg = preset('tiny')
    critic = Critic(cfg)
    n = cfg.feature_width
    poses, feats, cond = torch.randn(4, S, 6), torch.randn(4, S, 3 * n), torch.randn(4, S, 2 * n)
    train_scores = critic.train()(poses, feats, cond)
    torch.testing.assert_close(train_scores, critic.eval()(poses, feats, cond))
    noisy = Critic(cfg.with_(critic_dropout=0.5)).train()
    assert not torch.equal(noisy(poses, feats, cond), noisy(poses, feats, cond))


def _reference_encoder(enc, x, cond, extra=None):
    """Run the G_T encoder as it was before per-call precomputation (FiLM in every layer)."""
    h = enc.proj(x) + enc.pos
    if extra is not None:
        h = h + extra
    for layer in enc.layers:
        a = layer.norm1(h)
        a, _ = layer.attn(a, a, a, need_weights=False)
        gamma, beta = layer.film.proj(cond).chunk(2, dim=-1)
        h = h + a * (1.0 + gamma) + beta
        h = h + layer.ffn(layer.norm2(h))
    return enc.norm(h)


def _reference_poses(t, features, cond, z, iterations, start):
    """G_T's loop before: memory keys/values and every FiLM recomputed each iteration."""
    scale = t.scale()
    memory = _reference_encoder(t.encoder, features, cond)
    p, poses = start, []
    for _ in range(iterations):
        h = t.query(torch.cat([z, p * scale], dim=-1)) + t.query_pos
        for layer in t.layers:
            a = layer.norm1(h)
            a, _ = layer.self_attn(a, a, a, need_weights=False)
            gamma, beta = layer.film1.proj(cond).chunk(2, dim=-1)
            h = h + a * (1.0 + gamma) + beta
            a, _ = layer.cross_attn(layer.norm2(h), memory, memory, need_weights=False)
            gamma, beta = layer.film2.proj(cond).chunk(2, dim=-1)
            h = h + a * (1.0 + gamma) + beta
            h = h + layer.ffn(layer.norm3(h))
        p = p + t.head(t.norm(h)) / scale
        poses.append(p)
    return torch.stack(poses, dim=1)


def _reference_scores(critic, poses, features, cond):
    """Score as the critic did before: the encodings and condition repeated per iteration."""
    b, i, s, d = poses.shape
    feats = features.unsqueeze(1).expand(b, i, s, features.shape[-1]).reshape(b * i, s, -1)
    conds = cond.unsqueeze(1).expand(b, i, s, cond.shape[-1]).reshape(b * i, s, -1)
    extra = critic.pose_embed(poses.reshape(b * i, s, d) * torch.tensor(critic.pose_weight))
    h = _reference_encoder(critic.encoder, feats, conds, extra)
    return critic.score(h.mean(dim=1)).view(b, i)


def _reference_infer(model, visual, imu, iterations, samples):
    b, m = visual.shape[0], samples
    vis, imus = visual.repeat(m, 1, 1), imu.repeat(m, 1, 1, 1)
    z = model.noise(m * b, torch.device('cpu'))
    gyro, accel = model.encode_imu(imus)
    parts = [vis, gyro, accel]
    enc = torch.cat(parts, dim=-1)
    weights = model.policy(enc)
    cond = torch.cat([gyro, accel], dim=-1)
    weighted = torch.cat([f * weights[:, k, :].unsqueeze(-1) for k, f in enumerate(parts)], -1)
    poses = _reference_poses(
        model.transformer, weighted, cond, z, iterations, model.start_pose(imus)
    )
    scores = _reference_scores(model.critic, poses, enc, cond)
    kept = poses[torch.arange(m * b), scores.argmax(dim=1)].view(m, b, S, 6)
    mean = kept.mean(dim=0)
    c = kept - mean
    cov = torch.einsum('mbsi,mbsj->bsij', c, c) / max(m - 1, 1)
    scores = scores.view(m, b, iterations).mean(dim=0)
    return mean, cov, weights.view(m, b, 3, S).mean(dim=0), scores, scores.argmax(dim=1)


def _conditioned(variant):
    """Return a fresh model whose FiLM and head are off zero (FiLM starts as the identity)."""
    torch.manual_seed(0)
    model = Xirvio(preset(variant)).eval()
    with torch.no_grad():
        for name, p in model.named_parameters():
            if 'film' in name or 'head' in name:
                p.normal_(std=0.02)
    return model


@pytest.mark.parametrize('variant', ['tiny', 's', 'm', 'l'])
def test_per_call_work_done_once_gives_the_same_outputs(variant):
    # G_T computes the memory's keys and values and every FiLM once per call, the critic its
    # encodings' part: the outputs are those of the plain per-iteration loop, eager and
    # scripted, and the state dict is the plain layers' (nothing added or renamed).
    model = _conditioned(variant)
    names = set(model.state_dict())
    assert {
        'transformer.layers.0.cross_attn.in_proj_weight',
        'critic.encoder.layers.0.film.proj.weight',
    } <= names
    scripted = torch.jit.script(model)
    assert set(scripted.state_dict()) == names
    gen = torch.Generator().manual_seed(3)
    vis = torch.randn(1, S, model.feature_width, generator=gen)
    imu = torch.randn(1, S, K, 6, generator=gen)
    with torch.no_grad():
        torch.manual_seed(1)
        want = _reference_infer(model, vis, imu, 5, 2)
        for run in (model.infer, scripted.infer):
            torch.manual_seed(1)
            got = run(vis, imu, 5, 2)
            for a, b in zip(got, want, strict=True):
                torch.testing.assert_close(a, b, atol=1e-6, rtol=0)
    assert float(want[0].abs().max()) > 1e-3  # poses that moved: the comparison means something


def _stop_after(scores, threshold, patience):
    """Return the iterations adaptive mode runs on one row's scores (the rule in words)."""
    reference, since = scores[0], 0
    for i, score in enumerate(scores[1:], start=2):
        if score > reference + threshold:
            reference, since = score, 0
        else:
            since += 1
        if since >= patience:
            return i
    return len(scores)


@pytest.fixture(scope='module')
def conditioned_tiny():
    model = _conditioned('tiny')
    return model, torch.jit.script(model)


def test_adaptive_iterations_stop_where_the_critic_has_converged(conditioned_tiny):
    model, scripted = conditioned_tiny
    gen = torch.Generator().manual_seed(4)
    vis, imu = torch.randn(2, S, 32, generator=gen), torch.randn(2, S, K, 6, generator=gen)
    with torch.no_grad():
        torch.manual_seed(2)
        z = model.noise(2, torch.device('cpu'))
        poses, _, enc, cond = model.generate(vis, imu, 16, z)
        full = model.critic.score_iterations(poses, enc, cond)  # [2, 16]
        rises = (full[:, 1:] - full[:, :-1]).flatten()
        middle = float(rises[rises > 0].median())  # some rises count, others do not
        for threshold, patience in ((0.0, 1), (middle, 2), (1e9, 3), (0.0, 16)):
            # A batch stops when all its rows have converged.
            want = max(_stop_after(row.tolist(), threshold, patience) for row in full)
            assert 1 < want <= 16
            for run in (model.infer_adaptive, scripted.infer_adaptive):
                torch.manual_seed(2)
                pose, _, _, scores, selected = run(vis, imu, 16, 1, threshold, patience)
                assert scores.shape == (2, want), (threshold, patience)
                torch.testing.assert_close(scores, full[:, :want], atol=1e-6, rtol=0)
                assert torch.equal(selected, full[:, :want].argmax(dim=1))
                torch.testing.assert_close(
                    pose, poses[torch.arange(2), selected], atol=1e-6, rtol=0
                )


def test_adaptive_iterations_without_stopping_are_infer(conditioned_tiny):
    # Patience of at least the cap: the outputs of the fixed count, Monte-Carlo draws included.
    model, scripted = conditioned_tiny
    vis, imu = torch.randn(1, S, 32), torch.randn(1, S, K, 6)
    with torch.no_grad():
        for run, adaptive in ((model.infer, model.infer_adaptive),
                              (scripted.infer, scripted.infer_adaptive)):  # fmt: skip
            torch.manual_seed(5)
            want = run(vis, imu, 6, 3)
            torch.manual_seed(5)
            got = adaptive(vis, imu, 6, 3, 0.0, 6)
            for a, b in zip(got, want, strict=True):
                torch.testing.assert_close(a, b, atol=1e-6, rtol=0)
