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


"""The one inference path: the model's own Monte-Carlo, kept draw by draw, batched windows."""

import numpy as np
import pytest
import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import so3_exp, so3_log
from xirvio_ros.core.options import Adaptive
from xirvio_ros.model.config import preset
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.infer import (
    Draws,
    encode_flows,
    infer_draws,
    infer_windows,
    mean_covariance,
)


@pytest.fixture(scope='module')
def model() -> Xirvio:
    torch.manual_seed(0)
    return Xirvio(preset('tiny')).eval()


def _inputs(model: Xirvio, windows: int, seed: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    vis = torch.randn(windows, model.steps, model.feature_width, generator=gen)
    imu = torch.randn(windows, model.steps, model.imu_samples, 6, generator=gen) * 0.1
    imu[..., 2] += 9.81
    return vis, imu


def test_draws_are_the_models_own_monte_carlo(model):
    vis, imu = _inputs(model, 2)
    torch.manual_seed(7)
    with torch.no_grad():
        pose, cov, weights, scores, _ = model.infer(vis, imu, 4, 5)
    torch.manual_seed(7)
    draws = infer_draws(model, vis, imu, 4, 5)
    assert draws.poses.shape == (2, 5, model.steps, 6) and draws.selected.shape == (2, 5)
    np.testing.assert_allclose(draws.mean, pose.numpy(), atol=1e-6)
    np.testing.assert_allclose(draws.mean_weights, weights.numpy(), atol=1e-6)
    np.testing.assert_allclose(draws.mean_scores, scores.numpy(), atol=1e-6)
    np.testing.assert_array_equal(draws.selected, draws.scores.argmax(axis=2))
    # The translation block is the same spread; the rotation block is over exp(d_rot) R_mean,
    # not the raw rotation vectors: close for small spreads, and the one the runtime publishes.
    np.testing.assert_allclose(draws.covariance[..., :3, :3], cov[..., :3, :3], atol=1e-6)
    np.testing.assert_allclose(draws.covariance, cov.numpy(), atol=1e-4)


def test_every_iteration_draws_the_same_noise_and_choice(model):
    vis, imu = _inputs(model, 3)
    torch.manual_seed(3)
    plain = infer_draws(model, vis, imu, 5, 2)
    torch.manual_seed(3)
    every = infer_draws(model, vis, imu, 5, 2, every_iteration=True)
    assert plain.iteration_poses is None and every.iteration_poses is not None
    assert every.iteration_poses.shape == (3, 2, 5, model.steps, 6)
    for name in ('poses', 'weights', 'scores', 'selected'):
        np.testing.assert_array_equal(getattr(every, name), getattr(plain, name), err_msg=name)
    b, m = np.meshgrid(np.arange(3), np.arange(2), indexing='ij')
    np.testing.assert_array_equal(every.iteration_poses[b, m, every.selected], every.poses)


def test_windows_run_in_batches_as_one(model):
    steps = torch.randn(9, model.feature_width), torch.randn(9, model.imu_samples, 6)
    torch.manual_seed(4)
    whole = infer_windows(model, *steps, model.steps, 3, every_iteration=True)
    windows = 9 - model.steps + 1
    assert whole.poses.shape == (windows, 1, model.steps, 6)
    win = torch.arange(windows)[:, None] + torch.arange(model.steps)[None]
    torch.manual_seed(4)
    one = infer_draws(model, steps[0][win], steps[1][win], 3, every_iteration=True)
    np.testing.assert_array_equal(whole.iteration_poses, one.iteration_poses)
    batched = infer_windows(model, *steps, model.steps, 3, batch=2)
    assert batched.poses.shape == whole.poses.shape


def test_encode_flows_in_batches(model):
    flows = np.random.default_rng(0).normal(0, 3, (5, 2, 64, 128)).astype(np.float16)
    got = encode_flows(model, flows, batch=2)
    with torch.no_grad():
        want = model.encode_flow(torch.from_numpy(flows.astype(np.float32)))
    torch.testing.assert_close(got, want, atol=1e-5, rtol=0)


def test_mean_covariance_is_the_spread_about_the_mean():
    rng = np.random.default_rng(1)
    truth = np.diag([0.1, 0.2, 0.3, 0.01, 0.02, 0.03]) ** 2
    mean = np.array([0.2, 0.0, 1.0, 0.0, 0.05, 0.0])
    noise = rng.multivariate_normal(np.zeros(6), truth, size=20_000)
    rot = so3_log(so3_exp(noise[:, 3:]) @ so3_exp(mean[3:]))
    draws = np.concatenate([mean[:3] + noise[:, :3], rot], axis=1)
    got_mean, got_cov = mean_covariance(draws)
    np.testing.assert_allclose(got_mean, mean, atol=3e-3)
    np.testing.assert_allclose(np.diag(got_cov), np.diag(truth), rtol=0.05)
    _, one = mean_covariance(draws[:1])
    assert not one.any()


def _draws(poses: np.ndarray, selected: list[list[int]]) -> Draws:
    b, m, s, _ = poses.shape
    return Draws(
        poses.astype(np.float32),
        np.full((b, m, 3, s), 1 / 3, np.float32),
        np.zeros((b, m, 4), np.float32),
        np.array(selected, np.int64),
    )


def test_draws_summaries_per_window_and_step():
    poses = np.random.default_rng(2).normal(0, 0.1, (2, 4, 3, 6))
    draws = _draws(poses, [[1, 2, 2, 1], [3, 0, 0, 3]])
    assert draws.mean.shape == (2, 3, 6) and draws.covariance.shape == (2, 3, 6, 6)
    mean, cov = mean_covariance(poses[1, :, 2].astype(np.float32))
    np.testing.assert_array_equal(draws.mean[1, 2], mean)
    np.testing.assert_array_equal(draws.covariance[1, 2], cov)
    assert draws.most_selected.tolist() == [1, 0]  # ties: the lower iteration
    one = _draws(poses[:, :1], [[2], [0]])
    assert not one.covariance.any() and one.most_selected.tolist() == [2, 0]


def test_adaptive_windows_each_stop_on_their_own(model):
    # With adaptive iterations every window runs alone (as the runtime runs it): a window's
    # draws are those of infer_draws on that window only; the scores of windows that stopped
    # sooner are padded with NaN, and iterations_used says how many each ran.
    gen = torch.Generator().manual_seed(5)
    steps = (
        torch.randn(7, model.feature_width, generator=gen),
        torch.randn(7, 11, 6, generator=gen),
    )
    settings = Adaptive(threshold=0.0, patience=1)
    torch.manual_seed(6)
    whole = infer_windows(model, *steps, model.steps, 12, adaptive=settings)
    windows = 7 - model.steps + 1
    torch.manual_seed(6)
    alone = [
        infer_draws(model, steps[0][w:][None, :3], steps[1][w:][None, :3], 12, adaptive=settings)
        for w in range(windows)
    ]
    used = [a.iterations for a in alone]
    assert whole.iterations_used[:, 0].tolist() == used and whole.iterations == max(used)
    assert min(used) < max(used)  # some windows stopped sooner than others
    for w, (a, n) in enumerate(zip(alone, used, strict=True)):
        np.testing.assert_array_equal(whole.poses[w], a.poses[0])
        np.testing.assert_array_equal(whole.scores[w, :, :n], a.scores[0])
        assert np.isnan(whole.scores[w, :, n:]).all()
    with pytest.raises(XirvioError, match='choose one'):
        infer_draws(model, steps[0][None, :3], steps[1][None, :3], 4, every_iteration=True,
                    adaptive=settings)  # fmt: skip
