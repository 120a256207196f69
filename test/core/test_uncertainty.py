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

"""The calibrated uncertainty: fitting, drive terms, propagation and NEES on known noise."""

import math

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import matrix_from_pose6, so3_exp
from xirvio_ros.core.uncertainty import (
    Calibration,
    chi2_cdf,
    chi2_quantile,
    coverage,
    FEATURES,
    fit_calibration,
    nees,
    propagate,
    step_errors,
    step_features,
)


def _steps(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return steps forward 0.2-1.2 m with small turns, and their features."""
    pose6 = np.zeros((n, 6))
    pose6[:, 2] = rng.uniform(0.2, 1.2, n)
    pose6[:, 4] = rng.normal(0.0, 0.02, n)
    feats = step_features(
        pose6, np.abs(pose6[:, 4]), rng.uniform(0, 1, (n, 3)), 5 * pose6[:, 2], np.ones(n)
    )
    return pose6, feats


def _true_std(pose6: np.ndarray) -> np.ndarray:
    """Known noise: translation std grows with the step, rotation std fixed."""
    step = np.linalg.norm(pose6[:, :3], axis=1)
    std = np.empty((pose6.shape[0], 6))
    std[:, :3] = 0.01 + 0.05 * step[:, None]
    std[:, 3:] = 0.002
    return std


def test_chi_square_values_match_the_tables() -> None:
    assert chi2_cdf(1.0, 1) == pytest.approx(0.682689, abs=1e-5)
    assert chi2_cdf(2.0, 2) == pytest.approx(1 - math.exp(-1.0), abs=1e-9)
    assert chi2_quantile(0.95, 3) == pytest.approx(7.8147, abs=1e-3)
    assert chi2_quantile(0.95, 6) == pytest.approx(12.5916, abs=1e-3)
    assert chi2_cdf(chi2_quantile(0.68, 6), 6) == pytest.approx(0.68, abs=1e-9)


def test_fit_recovers_a_known_heteroscedastic_noise() -> None:
    rng = np.random.default_rng(0)
    pose6, feats = _steps(rng, 4000)
    errors = rng.normal(size=(4000, 6)) * _true_std(pose6)
    cal = fit_calibration(feats, errors, np.arange(4000) // 200, pose6)
    test_pose, test_feats = _steps(rng, 2000)
    got = np.sqrt(np.exp(cal.log_variance(test_feats)))
    truth = _true_std(test_pose)
    # a log-linear model of a linear std: within 15 % everywhere on the training range
    assert np.abs(got / truth - 1).max() < 0.15
    fresh = rng.normal(size=(2000, 6)) * truth
    summary = coverage(nees(fresh, cal.step_covariance(test_feats)), 6)
    assert summary.mean_nees == pytest.approx(6.0, rel=0.1)
    assert summary.inside_95 == pytest.approx(0.95, abs=0.02)
    # a constant model (the bias only) cannot follow it: its NEES varies with the step size
    big = test_pose[:, 2] > 1.0
    per_big = nees(fresh[big], cal.step_covariance(test_feats[big])).mean()
    assert per_big == pytest.approx(6.0, rel=0.2)


def test_meta_round_trip_and_bad_meta() -> None:
    rng = np.random.default_rng(1)
    pose6, feats = _steps(rng, 300)
    cal = fit_calibration(feats, rng.normal(size=(300, 6)) * 0.01, np.arange(300) // 30, pose6)
    again = Calibration.from_meta(cal.to_meta())
    assert again == cal
    np.testing.assert_allclose(again.step_covariance(feats), cal.step_covariance(feats))
    meta = cal.to_meta()
    meta['features'] = [*FEATURES[:-1], 'other']
    with pytest.raises(XirvioError, match='calibrate the model again'):
        Calibration.from_meta(meta, 'model.ts: uncertainty')
    meta = cal.to_meta()
    meta['coef'][2][1] = float('nan')
    with pytest.raises(XirvioError, match='model.ts: uncertainty: holds non-finite'):
        Calibration.from_meta(meta, 'model.ts: uncertainty')
    with pytest.raises(XirvioError, match='not an uncertainty calibration'):
        Calibration.from_meta({'coef': []})
    with pytest.raises(XirvioError, match='at least 20'):
        fit_calibration(feats[:5], np.zeros((5, 6)), np.zeros(5, int), pose6[:5])


def test_step_errors_are_the_truths_perturbation() -> None:
    est = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.1]])
    truth = np.array([[1.1, 0.0, 0.0, 0.0, 0.0, 0.15]])
    err = step_errors(est, truth)
    np.testing.assert_allclose(err, [[0.1, 0, 0, 0, 0, 0.05]], atol=1e-12)
    # exp(d_rot) R_est is R_true
    np.testing.assert_allclose(so3_exp(err[0, 3:]) @ so3_exp(est[0, 3:]), so3_exp(truth[0, 3:]))


def _drive_nees(scale_std: float, bias_std: float, model_drive: bool, runs: int = 200) -> float:
    """Mean position NEES at the end of an L-shaped drive with known step noise and biases."""
    rng = np.random.default_rng(2)
    n = 60
    steps = np.zeros((n, 6))
    steps[:, 2] = 1.0
    steps[30, 4] = math.pi / 2  # a left turn halfway
    step_cov = np.diag([0.02**2] * 3 + [0.002**2] * 3)
    bias_cov = np.diag([scale_std**2] + [bias_std**2] * 3)
    path, cross = np.zeros((6, 6)), np.zeros((6, 4))
    est = np.eye(4)
    for k in range(n):
        path, cross = propagate(
            path, cross, est[:3, :3], steps[k, :3], step_cov, bias_cov if model_drive else None
        )
        est = est @ matrix_from_pose6(steps[k])
    values = []
    for _ in range(runs):
        s = rng.normal(0, scale_std)
        b = rng.normal(0, bias_std, 3)
        truth = np.eye(4)
        for k in range(n):
            noise = rng.normal(size=6) * np.sqrt(np.diag(step_cov))
            t = (1 + s) * steps[k, :3] + noise[:3]
            rot = so3_exp(noise[3:] + b) @ so3_exp(steps[k, 3:])
            step = np.eye(4)
            step[:3, :3], step[:3, 3] = rot, t
            truth = truth @ step
        values.append(truth[:3, 3] - est[:3, 3])
    err = np.array(values)
    return float(nees(err, np.repeat(path[None, :3, :3], runs, axis=0)).mean())


def test_propagation_of_known_step_noise_is_consistent() -> None:
    assert _drive_nees(0.0, 0.0, model_drive=False) == pytest.approx(3.0, rel=0.2)


def test_drive_terms_make_a_biased_drive_consistent() -> None:
    # a 5 % scale error and 0.2 mrad a step: without the drive terms the NEES is far above 3
    assert _drive_nees(0.05, 2e-4, model_drive=False) > 10.0
    assert _drive_nees(0.05, 2e-4, model_drive=True) == pytest.approx(3.0, rel=0.25)


def test_weights_reference_is_the_fitting_steps_mean_weight() -> None:
    rng = np.random.default_rng(2)
    pose6 = np.zeros((300, 6))
    pose6[:, 2] = rng.uniform(0.2, 1.2, 300)
    weights = rng.uniform(0.0, 1.0, (300, 3)) * np.array([0.3, 0.7, 0.35])  # levels per modality
    feats = step_features(pose6, np.zeros(300), weights, 5 * pose6[:, 2], np.ones(300))
    cal = fit_calibration(feats, rng.normal(size=(300, 6)) * 0.01, np.arange(300) // 30, pose6)
    np.testing.assert_allclose(cal.weights_reference, weights.mean(axis=0), rtol=1e-12)
    assert Calibration.from_meta(cal.to_meta()).weights_reference.tolist() == (
        cal.weights_reference.tolist()
    )
