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
Calibrated uncertainty: a per-step covariance fitted to held-out errors, its propagation, NEES.

The spread of the generator's noise draws is not the error (with one draw it is zero). A model
file instead carries a :class:`Calibration` (metadata key ``uncertainty``), fitted once after
training on held-out windows (:func:`fit_calibration`):

- **per step**: the variance of each of the 6 components of the relative camera pose
  ``[t, rotvec]`` is ``exp(phi . w_j)`` (a log-linear model, fitted by the Gaussian negative
  log-likelihood, one ``w_j`` per component) of features the runtime has for every step
  (:data:`FEATURES`, :func:`step_features`): the step's size and turn, the gyro's turn and its
  mismatch with the model's, the policy weights, the flow's magnitude against the step and the
  spread of the critic's scores over the iterations;
- **per drive**: errors that do not average out over a drive, a scale error ``s`` (the step's
  translation is ``(1 + s) t``) and a rotation bias ``b`` ``[3]`` rad added to every step, each
  constant over a drive with standard deviations ``scale_std`` and ``rotation_bias_std_rad``
  (fitted to the held-out pieces' own scale and mean rotation error). They are what makes the
  error over a drive grow linearly rather than with its square root.

Propagation (:func:`propagate`) is the first-order one of the integrator with the two drive
terms as constant states: the path covariance ``P`` ``[6, 6]`` (position, then rotation, in
the path's start frame) and its cross-covariance ``C`` ``[6, 4]`` with ``(s, b)``.

NEES (:func:`nees`) is ``e' inv(Sigma) e``; a consistent estimator's NEES follows a chi-square
law with as many degrees of freedom as ``e`` has components: mean ``dof``, and
:func:`coverage` the fraction inside the 68 % and 95 % ellipsoids about 0.68 and 0.95.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import skew, so3_exp, so3_log
from xirvio_ros.core.imu import gyro_step_mean_np
from xirvio_ros.core.names import MODALITIES


Array = NDArray[np.float64]

#: The step features, in :func:`step_features`' column order (``bias`` is the constant 1).
FEATURES = (
    'bias',
    'step_m',
    'turn_rad',
    'gyro_turn_rad',
    'gyro_mismatch_rad',
    'w_flow',
    'w_imu_rotation',
    'w_imu_translation',
    'log_flow_per_m',
    'score_spread',
)
#: Log-variance limits of one component (a standard deviation from 3e-7 to 12, in m or rad).
LOG_VAR_RANGE = (-30.0, 5.0)
#: Standardised features are clipped to this many standard deviations of the fitting data, so
#: that a step unlike any seen at fitting (a blackout, a stop) never extrapolates the
#: log-linear model to an absurd variance.
FEATURE_CLIP = 3.0
#: Ridge on the standardised features' weights (not on the bias).
RIDGE = 1.0
#: The ellipsoid levels :func:`coverage` reports.
LEVELS = (0.68, 0.95)


def step_features(
    pose6: NDArray[np.floating],
    gyro_turn_rad: NDArray[np.floating],
    weights: NDArray[np.floating],
    flow_px: NDArray[np.floating],
    score_spread: NDArray[np.floating],
) -> Array:
    """
    Return the features ``[N, F]`` of ``N`` steps (:data:`FEATURES`).

    ``pose6`` ``[N, 6]`` the estimated steps ``[t, rotvec]``; ``gyro_turn_rad`` ``[N]`` the
    angle the gyro turned over each step; ``weights`` ``[N, 3]`` the policy weights (flow,
    imu_rotation, imu_translation); ``flow_px`` ``[N]`` the mean optical-flow magnitude of the
    step (pixels of the model's image size); ``score_spread`` ``[N]`` max minus min of the
    critic's scores over the iterations of the step's window. Every one is frame-free.
    """
    p = np.asarray(pose6, np.float64).reshape(-1, 6)
    step = np.linalg.norm(p[:, :3], axis=1)
    turn = np.linalg.norm(p[:, 3:], axis=1)
    gyro = np.asarray(gyro_turn_rad, np.float64).reshape(-1)
    w = np.asarray(weights, np.float64).reshape(-1, 3)
    flow = np.asarray(flow_px, np.float64).reshape(-1)
    ratio = np.log((flow + 0.1) / (step + 0.05))
    spread = np.asarray(score_spread, np.float64).reshape(-1)
    cols = [np.ones_like(step), step, turn, gyro, np.abs(turn - gyro), *w.T, ratio, spread]
    return np.stack(cols, axis=1)  # [N, F]


def gyro_turn_rad(gyro: NDArray[np.floating], dt_s: NDArray[np.floating]) -> Array:
    """
    Return the angle ``[N]`` the gyro turned over each step: a feature of :func:`step_features`.

    ``gyro`` ``[N, K, 3]`` the steps' resampled rates, ``dt_s`` ``[N]`` their durations; the
    trapezoid mean rate (:func:`~xirvio_ros.core.imu.gyro_step_mean`) times the duration.
    """
    dt = np.asarray(dt_s, np.float64).reshape(-1)
    return np.linalg.norm(gyro_step_mean_np(gyro), axis=-1) * dt


def score_spread(scores: NDArray[np.floating]) -> Array:
    """Return max minus min of critic scores ``[..., I]`` over the iterations: ``[...]``."""
    s = np.asarray(scores, np.float64)
    return s.max(axis=-1) - s.min(axis=-1)


@dataclass(frozen=True)
class Calibration:
    """A fitted uncertainty model (see the module doc); ``coef`` is ``[6][F]``."""

    coef: tuple[tuple[float, ...], ...]
    feature_mean: tuple[float, ...]
    feature_std: tuple[float, ...]
    scale_std: float
    rotation_bias_std_rad: float
    steps: int
    pieces: int
    fitted_on: str = ''
    features: tuple[str, ...] = FEATURES

    def log_variance(self, features: NDArray[np.floating]) -> Array:
        """Return the log-variance ``[N, 6]`` of steps with ``features`` ``[N, F]``."""
        z = _standardise(np.asarray(features, np.float64), self.feature_mean, self.feature_std)
        return np.clip(z @ np.asarray(self.coef).T, *LOG_VAR_RANGE)

    def step_covariance(self, features: NDArray[np.floating]) -> Array:
        """Return the diagonal covariances ``[N, 6, 6]`` of steps with ``features`` ``[N, F]``."""
        var = np.exp(self.log_variance(features))  # [N, 6]
        return var[:, :, None] * np.eye(6)[None]

    @property
    def weights_reference(self) -> Array:
        """
        ``[3]`` the mean policy weights (flow, gyro, accelerometer) of the fitting steps.

        The level of a modality's weight is arbitrary (the next layer scales its features
        again); divided by this, a weight reads as a multiple of its usual value on held-out
        data, which is what ``~/policy_weights`` publishes.
        """
        idx = [self.features.index(f'w_{m}') for m in MODALITIES]
        return np.maximum(np.asarray(self.feature_mean, np.float64)[idx], 1e-9)

    @property
    def bias_covariance(self) -> Array:
        """``[4, 4]`` the drive terms' covariance: scale, then the rotation bias."""
        return np.diag([self.scale_std**2] + [self.rotation_bias_std_rad**2] * 3)

    def to_meta(self) -> dict[str, Any]:
        """Return plain values for the model file's metadata."""
        out = asdict(self)
        out['coef'] = [list(row) for row in self.coef]
        for key in ('feature_mean', 'feature_std', 'features'):
            out[key] = list(out[key])
        return out

    @classmethod
    def from_meta(cls, meta: dict[str, Any], where: str = 'uncertainty') -> Calibration:
        """Read :meth:`to_meta`'s values; raise :class:`XirvioError` naming what is wrong."""
        try:
            cal = cls(
                coef=tuple(tuple(float(v) for v in row) for row in meta['coef']),
                feature_mean=tuple(float(v) for v in meta['feature_mean']),
                feature_std=tuple(float(v) for v in meta['feature_std']),
                scale_std=float(meta['scale_std']),
                rotation_bias_std_rad=float(meta['rotation_bias_std_rad']),
                steps=int(meta['steps']),
                pieces=int(meta['pieces']),
                fitted_on=str(meta.get('fitted_on', '')),
                features=tuple(str(v) for v in meta['features']),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise XirvioError(f'{where}: not an uncertainty calibration ({exc!r})') from exc
        f = len(FEATURES)
        if cal.features != FEATURES:
            raise XirvioError(
                f'{where}: calibrated on features {list(cal.features)}, this version computes '
                f'{list(FEATURES)}; calibrate the model again (xirvio calibrate)'
            )
        shapes_ok = len(cal.coef) == 6 and all(len(r) == f for r in cal.coef)
        if not shapes_ok or len(cal.feature_mean) != f or len(cal.feature_std) != f:
            raise XirvioError(f'{where}: coef must be 6 x {f}, feature_mean/std {f} numbers')
        values = [v for r in cal.coef for v in r] + [cal.scale_std, cal.rotation_bias_std_rad]
        if not all(math.isfinite(v) for v in values + list(cal.feature_std)):
            raise XirvioError(f'{where}: holds non-finite numbers; calibrate the model again')
        if min(cal.feature_std) <= 0 or cal.scale_std < 0 or cal.rotation_bias_std_rad < 0:
            raise XirvioError(f'{where}: standard deviations must be positive')
        return cal


def _standardise(x: Array, mean: tuple[float, ...], std: tuple[float, ...]) -> Array:
    z = np.clip((x - np.asarray(mean)) / np.asarray(std), -FEATURE_CLIP, FEATURE_CLIP)
    z[:, 0] = 1.0  # the bias column stays 1
    return z


def _fit_log_variance(z: Array, err2: Array, ridge: float, iters: int = 50) -> Array:
    """Newton's method on the Gaussian NLL of one component: ``[N, F]``, ``[N]`` -> ``[F]``."""
    f = z.shape[1]
    reg = np.full(f, ridge)
    reg[0] = 0.0
    w = np.zeros(f)
    w[0] = math.log(max(float(err2.mean()), 1e-18))

    def loss(w: Array) -> float:
        lv = np.clip(z @ w, *LOG_VAR_RANGE)
        return float(0.5 * np.sum(lv + err2 * np.exp(-lv)) + 0.5 * np.sum(reg * w * w))

    current = loss(w)
    for _ in range(iters):
        lv = np.clip(z @ w, *LOG_VAR_RANGE)
        r = err2 * np.exp(-lv)  # [N]
        grad = 0.5 * z.T @ (1.0 - r) + reg * w
        hess = 0.5 * (z * r[:, None]).T @ z + np.diag(reg) + 1e-9 * np.eye(f)
        delta = np.linalg.solve(hess, grad)
        t = 1.0
        while t > 1e-4:
            trial = loss(w - t * delta)
            if trial <= current:
                break
            t *= 0.5
        if t <= 1e-4:
            break
        w, improvement = w - t * delta, current - trial
        current = trial
        if improvement < 1e-9 * max(abs(current), 1.0):
            break
    return w


def fit_calibration(
    features: NDArray[np.floating],
    errors: NDArray[np.floating],
    piece: NDArray[np.integer],
    step_pose6: NDArray[np.floating],
    fitted_on: str = '',
    ridge: float = RIDGE,
) -> Calibration:
    """
    Fit a :class:`Calibration` to held-out steps.

    ``features`` ``[N, F]`` (:func:`step_features`), ``errors`` ``[N, 6]`` (the truth's
    perturbation of the estimate: :func:`step_errors`), ``piece`` ``[N]`` which held-out piece
    (a contiguous stretch of one drive) each step is from, ``step_pose6`` ``[N, 6]`` the
    estimated steps (for the drive terms). Raises :class:`XirvioError` with fewer than 20 steps
    or non-finite inputs.
    """
    x = np.asarray(features, np.float64)
    e = np.asarray(errors, np.float64)
    if x.shape[0] < 20 or not (np.isfinite(x).all() and np.isfinite(e).all()):
        raise XirvioError(
            f'calibration needs at least 20 finite held-out steps, got {x.shape[0]}'
            ' (give more or longer held-out sequences)'
        )
    mean = x.mean(axis=0)
    std = np.maximum(x.std(axis=0), 1e-6)
    mean[0], std[0] = 0.0, 1.0
    z = _standardise(x, tuple(mean), tuple(std))
    coef = [_fit_log_variance(z, e[:, j] ** 2, ridge) for j in range(6)]
    scale, bias = _drive_terms(e, np.asarray(piece), np.asarray(step_pose6, np.float64))
    return Calibration(
        coef=tuple(tuple(float(v) for v in row) for row in coef),
        feature_mean=tuple(float(v) for v in mean),
        feature_std=tuple(float(v) for v in std),
        scale_std=scale,
        rotation_bias_std_rad=bias,
        steps=int(x.shape[0]),
        pieces=int(np.unique(piece).size),
        fitted_on=fitted_on,
    )


def _drive_terms(e: Array, piece: NDArray[np.integer], pose6: Array) -> tuple[float, float]:
    """RMS over pieces of each piece's scale error and mean rotation error."""
    scales, biases = [], []
    for p in np.unique(piece):
        sel = piece == p
        est = np.linalg.norm(pose6[sel, :3], axis=1).sum()
        truth = np.linalg.norm(pose6[sel, :3] + e[sel, :3], axis=1).sum()
        if est > 1e-3:
            scales.append(truth / est - 1.0)
        biases.append(e[sel, 3:].mean(axis=0))
    scale = float(np.sqrt(np.mean(np.square(scales)))) if scales else 0.0
    bias = float(np.sqrt(np.mean(np.square(biases))))
    return scale, bias


def step_errors(estimate6: NDArray[np.floating], truth6: NDArray[np.floating]) -> Array:
    """
    Return the truth's perturbation of each estimated step ``[N, 6]``.

    ``(d_t, d_rot)`` with ``t_true = t + d_t`` and ``R_true = exp(d_rot) R``: the perturbation
    the covariances are over (as ``nav_msgs/Odometry`` means them).
    """
    est = np.asarray(estimate6, np.float64).reshape(-1, 6)
    tru = np.asarray(truth6, np.float64).reshape(-1, 6)
    pairs = zip(est[:, 3:], tru[:, 3:], strict=True)
    rot = np.array([so3_log(so3_exp(b) @ so3_exp(a).T) for a, b in pairs]).reshape(-1, 3)
    return np.concatenate([tru[:, :3] - est[:, :3], rot], axis=1)


def propagate(
    path_cov: Array,
    cross: Array,
    r_path: Array,
    step_t: Array,
    step_cov: Array,
    bias_cov: Array | None,
) -> tuple[Array, Array]:
    """
    Return the path covariance ``[6, 6]`` and cross-covariance ``[6, 4]`` after one step.

    ``r_path`` ``[3, 3]`` is the path's orientation before the step, ``step_t`` ``[3]`` the
    step's translation and ``step_cov`` ``[6, 6]`` its own covariance (in the step's first
    frame). With ``bias_cov`` ``[4, 4]`` (:attr:`Calibration.bias_covariance`) the step's error
    also holds the drive terms ``B (s, b)``, ``B = [[t, 0], [0, I]]``; None: no drive terms (a
    bridged step, or an uncalibrated model).
    """
    a = np.eye(6)
    a[:3, 3:] = -skew(r_path @ step_t)
    g = np.zeros((6, 6))
    g[:3, :3] = g[3:, 3:] = r_path
    new_p = a @ path_cov @ a.T + g @ step_cov @ g.T
    new_c = a @ cross
    if bias_cov is not None:
        gb = g @ _bias_jacobian(step_t)
        mixed = a @ cross @ gb.T
        new_p = new_p + mixed + mixed.T + gb @ bias_cov @ gb.T
        new_c = new_c + gb @ bias_cov
    return new_p, new_c


def step_bias_covariance(step_t: Array, bias_cov: Array | None) -> Array:
    """Return the drive terms' share ``[6, 6]`` of one step's covariance (zero for None)."""
    if bias_cov is None:
        return np.zeros((6, 6))
    b = _bias_jacobian(step_t)
    return b @ bias_cov @ b.T


def _bias_jacobian(step_t: Array) -> Array:
    """Return ``B`` ``[6, 4]``: how the drive terms ``(s, b)`` enter a step's error."""
    b = np.zeros((6, 4))
    b[:3, 0] = step_t  # the scale error scales the translation
    b[3:, 1:] = np.eye(3)  # the rotation bias adds to the rotation
    return b


def nees(errors: NDArray[np.floating], covariances: NDArray[np.floating]) -> Array:
    """Return ``e' inv(Sigma) e`` ``[N]`` of errors ``[N, d]`` and covariances ``[N, d, d]``."""
    e = np.asarray(errors, np.float64)
    s = np.asarray(covariances, np.float64)
    sol = np.linalg.solve(s, e[..., None])[..., 0]
    return np.einsum('nd,nd->n', e, sol)


def pose_nees(
    truth: NDArray[np.floating], estimate: NDArray[np.floating], covariance: NDArray[np.floating]
) -> tuple[Array, Array]:
    """
    Return the position and rotation NEES ``[N]`` of poses ``[N, 4, 4]`` against the truth.

    ``covariance`` ``[N, 6, 6]`` is over (x, y, z, rot x, rot y, rot z) of the estimate, its
    errors the truth's perturbation of it: ``truth_p - est_p`` and ``log(R_truth R_est^T)``.
    The one NEES rule of replay and of the offline evaluation.
    """
    gt = np.asarray(truth, np.float64)
    est = np.asarray(estimate, np.float64)
    cov = np.asarray(covariance, np.float64)
    d_p = gt[:, :3, 3] - est[:, :3, 3]
    d_r = so3_log(gt[:, :3, :3] @ np.swapaxes(est[:, :3, :3], -1, -2))
    return nees(d_p, cov[:, :3, :3]), nees(d_r, cov[:, 3:, 3:])


def chi2_cdf(x: float, dof: int) -> float:
    """Return the chi-square CDF at ``x`` for ``dof`` degrees of freedom (1 or more)."""
    if x <= 0:
        return 0.0
    h = 0.5 * x
    if dof % 2:
        p, k = math.erf(math.sqrt(h)), 1
    else:
        p, k = 1.0 - math.exp(-h), 2
    while k < dof:  # P(k + 2) = P(k) - h^(k/2) e^-h / Gamma(k/2 + 1)
        p -= math.exp(0.5 * k * math.log(h) - h - math.lgamma(0.5 * k + 1.0))
        k += 2
    return min(max(p, 0.0), 1.0)


def chi2_quantile(level: float, dof: int) -> float:
    """Return the ``level`` quantile of the chi-square law with ``dof`` degrees (bisection)."""
    lo, hi = 0.0, 10.0 * dof + 100.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chi2_cdf(mid, dof) < level else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Consistency:
    """NEES summary of ``n`` errors with ``dof`` components."""

    dof: int
    n: int
    mean_nees: float
    median_nees: float
    inside_68: float
    inside_95: float

    def line(self, what: str) -> str:
        """Return one report line."""
        return (
            f'{what}: NEES mean {self.mean_nees:.2f} (median {self.median_nees:.2f}; '
            f'{self.dof} for a consistent estimate), inside the 68 % / 95 % ellipsoids '
            f'{100 * self.inside_68:.0f} % / {100 * self.inside_95:.0f} % of {self.n}'
        )


def coverage(values: NDArray[np.floating], dof: int) -> Consistency:
    """Summarise NEES ``values`` ``[N]`` of ``dof``-component errors (NaN for none)."""
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return Consistency(dof, 0, math.nan, math.nan, math.nan, math.nan)
    q68, q95 = (chi2_quantile(level, dof) for level in LEVELS)
    return Consistency(
        dof,
        int(v.size),
        float(v.mean()),
        float(np.median(v)),
        float((v <= q68).mean()),
        float((v <= q95).mean()),
    )


def flow_magnitude_px(flows: NDArray[np.floating]) -> Array:
    """Return the mean optical-flow magnitude ``[...]`` of flow fields ``[..., 2, H, W]``."""
    f = np.asarray(flows, np.float64)
    return np.sqrt(f[..., 0, :, :] ** 2 + f[..., 1, :, :] ** 2).mean(axis=(-2, -1))
