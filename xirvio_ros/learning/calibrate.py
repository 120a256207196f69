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
The uncertainty calibration of a model: its per-step covariance fitted to held-out errors.

Training (at the end of a run), ``xirvio calibrate`` and the experiments fit a model's
:class:`~xirvio_ros.core.uncertainty.Calibration` here, on the windows a training run held out
(:func:`xirvio_ros.learning.windows.split_validation`), with the evaluation's pass over a
sequence (:func:`xirvio_ros.learning.evaluate.evaluate_sequence`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from xirvio_ros.core.uncertainty import Calibration, fit_calibration, step_errors
from xirvio_ros.learning.evaluate import EvalModel, evaluate_sequence, step_owner
from xirvio_ros.learning.windows import SequenceSteps


def calibrate(
    model: EvalModel,
    items: list[tuple[str, SequenceSteps, Path | None]],
    fraction: float = 0.1,
    iterations: int | None = None,
    seed: int = 0,
    fraction_of: dict[str, float] | None = None,
) -> Calibration:
    """
    Fit the model's uncertainty to the last ``fraction`` of each sequence (one draw, seeded).

    The held-out part is the steps of the windows that start in the last ``fraction`` of a
    sequence's steps: the windows the training loop held out for validation
    (:func:`xirvio_ros.learning.windows.split_validation`), so a training run's calibration sees
    no step it trained on. Each sequence's part is one piece for the drive terms.
    ``fraction_of`` gives some sequences (by label) a fraction of their own.
    """
    feats, errs, pieces, poses = [], [], [], []
    iters = int(model.config['iterations']) if iterations is None else iterations
    names = []
    for i, (label, seq, _) in enumerate(items):
        res = evaluate_sequence(model.network, seq, iters, seed=seed)
        n = res.relative.shape[0]
        owner, _ = step_owner(n - model.network.steps + 1, model.network.steps)
        cut = int(round(n * (1.0 - (fraction_of or {}).get(label, fraction))))
        keep = owner >= cut
        feats.append(res.features[keep])
        errs.append(step_errors(res.relative[keep], seq.targets[:n][keep]))
        poses.append(res.relative[keep].astype(np.float64))
        pieces.append(np.full(int(keep.sum()), i))
        names.append(label)
    where = f'the last {fraction:.0%} of {len(items)} sequences ({" ".join(names)})'
    return fit_calibration(
        np.concatenate(feats),
        np.concatenate(errs),
        np.concatenate(pieces),
        np.concatenate(poses),
        fitted_on=where,
    )
