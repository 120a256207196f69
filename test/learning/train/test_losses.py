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

"""Losses against small hand computations."""

import math

import pytest
import torch
from xirvio_ros.learning.train.losses import (
    adversarial_loss,
    bias_losses,
    critic_loss,
    iteration_weights,
    policy_loss,
    pose_losses,
    ranking_loss,
    rotation_weights,
)


def test_iteration_weights_by_hand():
    # I = 2, gamma = 0.5: integral_0^2 0.5^x dx = (1 - 0.25) / ln 2.
    lam = iteration_weights(2, 0.5)
    integral = 0.75 / math.log(2)
    torch.testing.assert_close(lam, torch.tensor([0.5 / integral, 1.0 / integral]))
    lam16 = iteration_weights(16, 0.8)
    assert lam16.shape == (16,) and torch.all(lam16[1:] > lam16[:-1])
    assert lam16[-1].item() == pytest.approx(-math.log(0.8) / (1 - 0.8**16))
    # gamma 1 (the limit of the integral, I): every iteration alike, 1 / I.
    torch.testing.assert_close(iteration_weights(4, 1.0), torch.full((4,), 0.25))
    assert iteration_weights(4, 0.999)[0].item() == pytest.approx(0.25, rel=1e-2)


def test_pose_loss_split_by_hand():
    target = torch.zeros(1, 1, 6)
    poses = torch.zeros(1, 2, 1, 6)
    poses[0, 0, 0] = torch.tensor([1.0, 0, 0, 0.1, 0, 0])  # iteration 1
    poses[0, 1, 0] = torch.tensor([0.0, 2.0, 0, 0, 0, 0.3])  # iteration 2
    lam = torch.tensor([0.25, 0.75])
    loss_t, loss_r = pose_losses(poses, target, lam)
    # Means over the 3 components: it1 t = 1/3, r = 0.01/3; it2 t = 4/3, r = 0.09/3.
    assert loss_t.item() == pytest.approx(0.25 * 1 / 3 + 0.75 * 4 / 3)
    assert loss_r.item() == pytest.approx(0.25 * 0.01 / 3 + 0.75 * 0.09 / 3)


def test_rotation_loss_only_where_the_rotation_is_refined():
    lam = torch.tensor([0.1, 0.2, 0.3, 0.4])
    assert torch.equal(rotation_weights(lam, 0), lam)  # every iteration refines the rotation
    torch.testing.assert_close(rotation_weights(lam, 1), torch.tensor([0.1, 0.0, 0.0, 0.0]))
    torch.testing.assert_close(rotation_weights(lam, 9), lam)
    target = torch.zeros(1, 1, 6)
    poses = torch.zeros(1, 2, 1, 6)
    poses[0, :, 0, 3] = 0.3  # the rotation of iteration 1, kept by iteration 2
    poses[0, 1, 0, 0] = 1.0
    both = torch.tensor([0.25, 0.75])
    loss_t, loss_r = pose_losses(poses, target, both, lam_r=rotation_weights(both, 1))
    assert loss_t.item() == pytest.approx(0.75 / 3)  # translation: every iteration
    assert loss_r.item() == pytest.approx(0.25 * 0.09 / 3)  # rotation: iteration 1's only
    bias_t, bias_r = bias_losses(poses, target, both, lam_r=rotation_weights(both, 1))
    assert bias_r.item() == pytest.approx(0.25 * 0.09 / 3) and bias_t.item() > 0


def test_adversarial_loss_by_hand():
    scores = torch.tensor([[1.0, 2.0], [3.0, -1.0]])
    lam = torch.tensor([0.5, 1.0])
    # -mean(0.5 + 2, 1.5 - 1) = -(2.5 + 0.5) / 2
    assert adversarial_loss(scores, lam).item() == pytest.approx(-1.5)


def _sum_critic(poses, features, cond):
    """Return a linear critic C(x) = sum(x): its gradient is all ones, so GP is known."""
    return poses.sum(dim=(1, 2)) + 0.0 * features.sum(dim=(1, 2)) + 0.0 * cond.sum(dim=(1, 2))


def test_critic_loss_weighting_and_penalty_by_hand():
    real = torch.zeros(1, 3, 6)
    fake = torch.zeros(1, 2, 3, 6)
    fake[0, 0] = 0.1  # iteration 1: every component off by 0.1
    fake[0, 1, :, :3] = 0.2  # iteration 2: translation off by 0.2, rotation by 0.3
    fake[0, 1, :, 3:] = 0.3
    feats, cond = torch.zeros(1, 3, 4), torch.zeros(1, 3, 2)
    terms = critic_loss(
        _sum_critic, fake, real, feats, cond, psi=10.0, eps=torch.tensor([0.3, 0.7]), beta=10.0
    )
    # w = mean_t err^2 + beta mean_r err^2 per sample, the pose loss's weighting.
    w = torch.tensor([0.01 + 10 * 0.01, 0.04 + 10 * 0.09])
    c_fake = torch.tensor([0.1 * 18, 0.2 * 9 + 0.3 * 9])  # sum over 3 steps x 6
    c_real = 0.0
    m = (c_fake.sum() + c_real) / 3  # mean of every score of the batch
    penalty = (math.sqrt(18) - 1.0) ** 2  # |grad| = sqrt(18) everywhere
    expected = (w * (c_fake - m)).mean().item() - (c_real - m.item()) + 10.0 * penalty
    assert terms.loss.item() == pytest.approx(expected, rel=1e-6)
    assert terms.penalty.item() == pytest.approx(penalty, rel=1e-6)
    assert terms.weight.item() == pytest.approx(w.mean().item())


def test_critic_loss_ignores_a_score_offset_and_pulls_it_back():
    real = torch.zeros(2, 3, 6)
    fake = torch.rand(2, 4, 3, 6, generator=torch.Generator().manual_seed(0))
    feats, cond = torch.zeros(2, 3, 4), torch.zeros(2, 3, 2)
    eps = torch.full((8,), 0.5)

    def shifted(offset):
        def critic(poses, features, c):
            return _sum_critic(poses, features, c) + offset

        return critic

    plain = critic_loss(shifted(0.0), fake, real, feats, cond, 10.0, eps, beta=10.0)
    moved = critic_loss(shifted(100.0), fake, real, feats, cond, 10.0, eps, beta=10.0)
    # Centred: a common offset of the scores earns nothing (the old loss gained 100 (mean w - 1)).
    assert moved.loss.item() == pytest.approx(plain.loss.item(), rel=1e-5)
    held = critic_loss(shifted(100.0), fake, real, feats, cond, 10.0, eps, 10.0, centre=0.01)
    m = plain.fake.item() * 8 / 10 + 100.0  # batch mean of the 8 fake and 2 real scores
    assert held.loss.item() == pytest.approx(plain.loss.item() + 0.01 * m * m, rel=1e-5)


def test_pose_normalisation_divides_each_component():
    target = torch.zeros(1, 1, 6)
    poses = torch.tensor([2.0, 0, 0, 0.1, 0, 0]).view(1, 1, 1, 6)
    scale = torch.tensor([2.0, 1, 1, 0.1, 1, 1])
    loss_t, loss_r = pose_losses(poses, target, torch.ones(1), scale)
    assert loss_t.item() == pytest.approx(1 / 3) and loss_r.item() == pytest.approx(1 / 3)


def test_critic_penalty_uses_interpolates():
    # A quadratic critic sum(x^2): grad = 2x, evaluated between real and fake.
    def quad(poses, features, cond):
        return (poses**2).sum(dim=(1, 2))

    real = torch.zeros(1, 1, 6)
    fake = torch.ones(1, 1, 1, 6)
    terms = critic_loss(
        quad, fake, real, torch.zeros(1, 1, 1), torch.zeros(1, 1, 1), 1.0, torch.tensor([0.25])
    )
    x = 0.75  # eps * real + (1 - eps) * fake
    assert terms.penalty.item() == pytest.approx((2 * x * math.sqrt(6) - 1) ** 2, rel=1e-6)


def test_ranking_loss_by_hand():
    # One window, three iterations with errors 1, 2, 4: pairs (better, worse) with gaps 1, 3, 2.
    weight = torch.tensor([[1.0, 2.0, 4.0]])
    scores = torch.tensor([[0.5, 0.0, 1.0]])
    sp = torch.nn.functional.softplus
    expected = (
        1 * sp(torch.tensor(0.0 - 0.5))
        + 3 * sp(torch.tensor(1.0 - 0.5))
        + 2 * sp(torch.tensor(1.0 - 0.0))
    ) / 6
    assert ranking_loss(scores, weight).item() == pytest.approx(expected.item(), rel=1e-6)
    # Scores ordered like the errors (best highest) lose less than the reverse order.
    right = ranking_loss(torch.tensor([[3.0, 2.0, 1.0]]), weight)
    wrong = ranking_loss(torch.tensor([[1.0, 2.0, 3.0]]), weight)
    assert right.item() < wrong.item()
    # Equal errors: no pair, no loss.
    assert ranking_loss(scores, torch.ones(1, 3)).item() == 0.0


def test_critic_loss_adds_the_weighted_ranking_term():
    real = torch.zeros(2, 3, 6)
    fake = torch.rand(2, 4, 3, 6, generator=torch.Generator().manual_seed(1))
    feats, cond = torch.zeros(2, 3, 4), torch.zeros(2, 3, 2)
    eps = torch.full((8,), 0.5)
    plain = critic_loss(_sum_critic, fake, real, feats, cond, 10.0, eps, beta=10.0)
    ranked = critic_loss(_sum_critic, fake, real, feats, cond, 10.0, eps, beta=10.0, rank=2.0)
    w = (fake[..., :3] ** 2).mean(dim=(2, 3)) + 10 * (fake[..., 3:] ** 2).mean(dim=(2, 3))
    expected = ranking_loss(fake.sum(dim=(2, 3)), w)
    assert ranked.rank.item() == pytest.approx(expected.item(), rel=1e-5)
    assert ranked.loss.item() == pytest.approx(plain.loss.item() + 2.0 * expected.item(), rel=1e-5)


def test_ranking_term_teaches_a_critic_to_prefer_the_better_iteration():
    # A critic trained on the ranking term alone learns to score the iteration nearer the
    # target higher (the wrong sign would teach it the opposite).
    gen = torch.Generator().manual_seed(0)
    target = torch.zeros(32, 3, 6)
    good = 0.1 * torch.randn(32, 1, 3, 6, generator=gen)
    bad = good + 1.0
    fake = torch.cat([bad, good], dim=1)  # [B, 2, S, 6]: iteration 1 worse
    net = torch.nn.Linear(6, 1)

    def critic(poses, features, cond):
        return net(poses).mean(dim=(1, 2))

    opt = torch.optim.SGD(net.parameters(), lr=0.5)
    feats, cond = torch.zeros(32, 3, 1), torch.zeros(32, 3, 1)
    for _ in range(50):
        r = ranking_loss(
            critic(fake.flatten(0, 1), None, None).view(32, 2),
            (fake - target.unsqueeze(1)).pow(2).mean(dim=(2, 3)),
        )
        opt.zero_grad()
        r.backward()
        opt.step()
    with torch.no_grad():
        scores = critic(fake.flatten(0, 1), feats, cond).view(32, 2)
    assert bool((scores.argmax(dim=1) == 1).all())


def test_bias_loss_by_hand_and_blind_to_zero_mean_noise():
    target = torch.zeros(2, 1, 6)
    poses = torch.zeros(2, 2, 1, 6)
    poses[:, 0, 0, 0] = torch.tensor([1.0, -1.0])  # iteration 1: +-1 on tx, mean 0
    poses[:, 1, 0, 2] = 3.0  # iteration 2: +3 on tz in both windows
    poses[:, 1, 0, 3] = torch.tensor([0.2, 0.4])  # and rx, mean 0.3
    lam = torch.tensor([0.25, 0.75])
    bias_t, bias_r = bias_losses(poses, target, lam)
    # Iteration 1 has a zero batch mean (pose_losses sees it, bias_losses does not).
    assert bias_t.item() == pytest.approx(0.75 * 9 / 3)
    assert bias_r.item() == pytest.approx(0.75 * 0.09 / 3)
    loss_t, _ = pose_losses(poses, target, lam)
    assert loss_t.item() > bias_t.item()
    scaled_t, _ = bias_losses(poses, target, lam, torch.tensor([1.0, 1, 3, 1, 1, 1]))
    assert scaled_t.item() == pytest.approx(0.75 * 1 / 3)


def test_policy_loss_by_hand_and_only_on_degraded_steps():
    flow = torch.tensor([[2.4, 1.6, 1.0, 1.8, 0.6]], requires_grad=True)
    degraded = torch.tensor([[False, False, True, True, True]])
    blind = torch.tensor([[False, False, True, False, False]])
    loss = policy_loss(flow, degraded, blind)
    # Clean mean 2.0: the blind step is 0.2 over 0.4 x 2, the dark one 0.2 over 0.8 x 2, the
    # third under; each excess is divided by the clean mean (scale-free).
    assert loss.item() == pytest.approx((0.1**2 + 0.1**2) / 3)
    loss.backward()
    assert flow.grad is not None and flow.grad[0, :2].tolist() == [0.0, 0.0]  # the reference
    assert flow.grad[0, 2] > 0 and flow.grad[0, 4] == 0
    none = torch.zeros(1, 5, dtype=torch.bool)
    assert policy_loss(flow, none, none).item() == 0.0
    every = torch.ones(1, 5, dtype=torch.bool)  # no clean step: no reference
    assert policy_loss(flow, every, none).item() == 0.0
