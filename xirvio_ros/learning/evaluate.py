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
Offline evaluation of a trained model on KITTI-format sequences (behind ``xirvio eval``).

The trajectory is built as the runtime builds it: the first window gives steps 0, 1, 2 and every
later window (one per new frame) its newest step. Per window the model runs I iterations; three
choices of iteration are scored: the critic's (the method), the last one, and the best possible
one (oracle: the lowest pose loss against the ground truth, ``L_t + beta L_r``).

Baselines on the same frames:

- IMU only: strapdown integration (:func:`xirvio_ros.core.imu.strapdown`) of the 100 Hz IMU from
the
  true initial pose and velocity (gravity 9.81 m/s^2 along the first camera frame's +y, i.e.
  down), through the camera-IMU extrinsic of the sequence.
- Mean motion: every step repeats the mean relative pose of the training data.

The model runs through the one inference path, :func:`xirvio_ros.modelfile.infer.infer_windows`
(the runtime's too), with the poses of every iteration kept. A model is loaded once
(:func:`load_model`): a checkpoint, or the network inside an exported ``.ts`` file; its
sequences are read with the flow settings it was trained with (:func:`load_eval_items`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
import torch
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.core.geometry import accumulate_relative, matrix_from_pose6, se3_inverse
from xirvio_ros.core.imu import integrated_gyro, strapdown
from xirvio_ros.core.metrics import evaluate, Metrics
from xirvio_ros.core.uncertainty import (
    Calibration,
    Consistency,
    coverage,
    flow_magnitude_px,
    gyro_turn_rad,
    nees,
    pose_nees,
    propagate,
    score_spread,
    step_errors,
    step_features,
)
from xirvio_ros.kitti.imu_mat import read_vsvio_imu
from xirvio_ros.kitti.odometry import read_odometry_sequence
from xirvio_ros.kitti.sources import open_source
from xirvio_ros.learning.windows import SequenceSteps
from xirvio_ros.model.xirvio import Xirvio
from xirvio_ros.modelfile.infer import encode_flows, infer_windows


Array = NDArray[np.float64]
#: Monte-Carlo repeats of a sequence (different noise seeds), as the paper reports them.
DEFAULT_REPEATS = 10


@dataclass
class WindowOutputs:
    """Per-window outputs of one pass: W windows, I iterations, S steps, C modalities."""

    poses: NDArray[np.float32]  # [W, I, S, 6]
    scores: NDArray[np.float32]  # [W, I]
    weights: NDArray[np.float32]  # [W, C, S]
    seconds: float


def encode_visual(model: Xirvio, flows: NDArray[np.float16]) -> torch.Tensor:
    """Visual encodings ``[N-1, N_C]`` of every cached flow (batched ``encode_flow``)."""
    return encode_flows(model, flows)


def run_windows(
    model: Xirvio, visual: torch.Tensor, imu: NDArray[np.float32], iterations: int, seed: int
) -> WindowOutputs:
    """Every window's poses of all iterations, critic scores and policy weights (one draw)."""
    torch.manual_seed(seed)
    imu_t = torch.from_numpy(np.ascontiguousarray(imu))
    began = time.perf_counter()
    draws = infer_windows(model, visual, imu_t, model.steps, iterations, every_iteration=True)
    seconds = time.perf_counter() - began
    assert draws.iteration_poses is not None  # every_iteration
    return WindowOutputs(
        draws.iteration_poses[:, 0], draws.scores[:, 0], draws.weights[:, 0], seconds
    )


def step_owner(windows: int, steps: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For each of the ``windows + steps - 1`` steps: the window and the step index used."""
    n = windows + steps - 1
    k = np.arange(n)
    window = np.where(k < steps, 0, k - steps + 1)
    index = np.where(k < steps, k, steps - 1)
    return window, index


def trajectory(rel6: NDArray[np.float32], start: Array) -> Array:
    """Absolute camera poses from relative 6-vectors ``[N-1, 6]`` and the first pose."""
    return accumulate_relative(matrix_from_pose6(rel6.astype(np.float64)), start)


@dataclass
class SequenceResult:
    """Evaluation of one sequence by one pass."""

    name: str
    metrics: dict[str, Metrics]  # critic, last, oracle
    trajectories: dict[str, Array]
    weights_per_step: NDArray[np.float32]  # [N-1, C]
    iteration_loss: NDArray[np.float64]  # [I] mean pose loss per iteration
    iteration_score: NDArray[np.float64]  # [I] mean critic score per iteration
    selected_hist: NDArray[np.int64]  # [I] how often each iteration was selected
    ms_per_window: float
    relative: NDArray[np.float32]  # [N-1, 6] the critic-selected relative poses
    features: Array = field(default_factory=lambda: np.zeros((0, 0)))  # [N-1, F] uncertainty


def window_pose_loss(
    poses: NDArray[np.float32],
    targets: NDArray[np.float32],
    beta: float,
    scale: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """
    Return the pose loss ``L_t + beta L_r`` of every window and iteration ``[W, I]``.

    ``poses`` ``[W, I, S, 6]`` are :func:`run_windows`' outputs and ``targets`` ``[N - 1, 6]``
    the sequence's relative poses; with ``scale`` ``[6]`` every error is first divided by it
    (the critic's normalised weight ``w``).
    """
    w_count, steps = poses.shape[0], poses.shape[2]
    win_targets = np.stack([targets[i:][:steps] for i in range(w_count)])  # [W, S, 6]
    err = poses - win_targets[:, None]  # [W, I, S, 6]
    if scale is not None:
        err = err / scale
    err2 = err**2
    return err2[..., :3].mean(axis=(2, 3)) + beta * err2[..., 3:].mean(axis=(2, 3))


def evaluate_sequence(
    model: Xirvio,
    seq: SequenceSteps,
    iterations: int,
    seed: int = 0,
    beta: float = 10.0,
    visual: torch.Tensor | None = None,
) -> SequenceResult:
    """Run the model over every window of ``seq`` and score the three iteration choices."""
    vis = encode_visual(model, seq.flows) if visual is None else visual
    out = run_windows(model, vis, seq.imu, iterations, seed)
    w_count, steps = out.poses.shape[0], out.poses.shape[2]
    owner, index = step_owner(w_count, steps)
    loss = window_pose_loss(out.poses, seq.targets, beta)  # [W, I]: the oracle's criterion
    choices = {
        'critic': out.scores.argmax(axis=1),
        'last': np.full(w_count, iterations - 1),
        'oracle': loss.argmin(axis=1),
    }
    metrics, trajs, rels = {}, {}, {}
    gt = seq.poses[: owner.size + 1]
    for name, it in choices.items():
        rels[name] = out.poses[owner, it[owner], index]  # [N-1, 6]
        trajs[name] = trajectory(rels[name], gt[0])
        metrics[name] = evaluate(gt, trajs[name])
    weights = out.weights[owner, :, index]  # [N-1, C]
    hist = np.bincount(choices['critic'], minlength=iterations)
    spread = score_spread(out.scores)[owner]  # [N-1]
    features = sequence_features(seq, rels['critic'], weights, spread)
    return SequenceResult(
        seq.name,
        metrics,
        trajs,
        weights,
        loss.mean(axis=0),
        out.scores.mean(axis=0).astype(np.float64),
        hist,
        1e3 * out.seconds / max(w_count, 1),
        rels['critic'],
        features,
    )


def sequence_features(
    seq: SequenceSteps,
    relative: NDArray[np.floating],
    weights: NDArray[np.floating],
    score_spread: NDArray[np.floating],
) -> Array:
    """
    Return the uncertainty features ``[N-1, F]`` of a sequence's estimated steps.

    As the runtime computes them per step (:func:`xirvio_ros.core.uncertainty.step_features`): the
    estimated steps ``relative`` ``[N-1, 6]``, the policy weights ``[N-1, C]``, the critic's
    score spread of each step's window ``[N-1]``, the gyro of the step and its cached flow.
    """
    n = relative.shape[0]
    gyro = gyro_turn_rad(seq.imu[:n, :, 3:], np.diff(seq.t_ns[: n + 1] * 1e-9))
    flow = np.concatenate([
        flow_magnitude_px(seq.flows[a:][:256].astype(np.float32)) for a in range(0, n, 256)
    ])  # fmt: skip
    return step_features(relative, gyro, weights, flow[:n], score_spread)


def sequence_consistency(
    cal: Calibration,
    seq: SequenceSteps,
    res: SequenceResult,
    first_step: int = 0,
    end_step: int | None = None,
) -> dict[str, Consistency]:
    """
    Return the NEES of the per-step relative pose, and of the position and the rotation.

    The step covariances are the calibration's; the path's are propagated along the estimated
    path as the runtime propagates them (drive terms included), in the first camera frame;
    errors are the truth's perturbation of the estimate (positions relative to the start).
    ``first_step``, ``end_step``: score only the drive of those steps (a Python range).
    """
    rel = res.relative[first_step:end_step].astype(np.float64)
    n = rel.shape[0]
    step_cov = cal.step_covariance(res.features[first_step:][:n])  # [N-1, 6, 6]
    step_nees = nees(step_errors(rel, seq.targets[first_step:][:n]), step_cov)
    est = accumulate_relative(matrix_from_pose6(rel))  # [N, 4, 4] from identity
    gt0 = se3_inverse(seq.poses[first_step])
    gt = np.einsum('ij,njk->nik', gt0, seq.poses[first_step:][: n + 1])
    path, cross = np.zeros((6, 6)), np.zeros((6, 4))
    path_cov = np.zeros((n, 6, 6))
    for k in range(n):
        path, cross = propagate(
            path, cross, est[k][:3, :3], rel[k, :3], step_cov[k], cal.bias_covariance
        )
        path_cov[k] = path
    pos_nees, rot_nees = pose_nees(gt[1:][:n], est[1:][:n], path_cov)
    return {
        'step': coverage(step_nees, 6),
        'position': coverage(pos_nees, 3),
        'rotation': coverage(rot_nees, 3),
    }


def gyro_in_camera(root: Path, sequence: str, seq: SequenceSteps) -> Array:
    """Return every step's integrated gyro in the camera's axes (the sequence's extrinsic)."""
    src = open_source(root, sequence=sequence)
    r_cam_imu = src.t_base_cam[:3, :3].T  # base_link is the IMU
    return integrated_gyro(seq.imu, seq.t_ns) @ r_cam_imu.T


def gyro_follow(relative: NDArray[np.float32], gyro_cam: Array) -> dict[str, tuple[float, float]]:
    """
    Return, per camera axis, the correlation and slope of predicted against gyro rotation.

    ``relative`` ``[N, 6]`` holds predicted relative poses, ``gyro_cam`` ``[N, 3]`` the
    integrated gyro in camera axes. The slope is the least-squares fit of prediction on gyro
    (1: the same size).
    """
    out = {}
    for a, axis in enumerate(('x', 'y', 'z')):
        p, g = relative[:, 3 + a].astype(np.float64), gyro_cam[:, a]
        pc, gc = p - p.mean(), g - g.mean()
        var_g, var_p = float((gc * gc).sum()), float((pc * pc).sum())
        cov = float((pc * gc).sum())
        corr = cov / np.sqrt(var_g * var_p) if var_g * var_p > 0 else float('nan')
        slope = cov / var_g if var_g > 0 else float('nan')
        out[axis] = (float(corr), float(slope))
    return out


def mean_motion_baseline(seq: SequenceSteps, mean6: list[float]) -> tuple[Metrics, Array]:
    """Metrics and trajectory of repeating ``mean6`` at every step."""
    rel = np.tile(np.asarray(mean6, dtype=np.float32), (seq.steps, 1))
    traj = trajectory(rel, seq.poses[0])
    return evaluate(seq.poses, traj), traj


def imu_only_baseline(root: Path, sequence: str) -> tuple[Metrics, Array]:
    """Strapdown IMU integration from the true initial state (see the module doc)."""
    seq = read_odometry_sequence(root, sequence)
    assert seq.poses is not None and seq.imu_mat is not None
    imu = read_vsvio_imu(seq.imu_mat, seq.frames)
    src = open_source(root, sequence=sequence)
    t_cam_imu = se3_inverse(src.t_base_cam)  # base_link is the IMU
    gt = seq.poses.poses_w_cam
    t_s = seq.t_ns.astype(np.float64) * 1e-9
    imu_poses = gt @ t_cam_imu  # [N, 4, 4] T_w_imu
    vel = (imu_poses[1, :3, 3] - imu_poses[0, :3, 3]) / (t_s[1] - t_s[0])
    samples = np.where(np.isfinite(imu), imu, 0.0)  # a dropout integrates as zero
    per = (imu.shape[0] - 1) // (seq.frames - 1)  # samples per frame step
    dt_s = np.repeat(np.diff(t_s) / per, per)  # [(N - 1) per]
    poses = strapdown(imu_poses[0], vel, samples[: dt_s.size], dt_s)[::per]  # [N, 4, 4]
    traj = poses @ se3_inverse(t_cam_imu)  # T_w_cam
    return evaluate(gt, traj), traj


@dataclass
class EvalReport:
    """Everything ``xirvio eval --model`` reports."""

    rows: dict[str, dict[str, tuple[float, float]]]  # seq -> metric -> (mean, std)
    choices: dict[str, dict[str, float]]  # seq -> critic/last/oracle -> t_rel (first repeat)
    baselines: dict[str, dict[str, float]]  # seq -> imu_only/mean_motion -> t_rel
    iteration_t_rel: dict[str, list[float]]
    iteration_ms: list[float]
    iteration_counts: list[int]
    weights: dict[str, dict[str, float]]  # seq -> flow weight on degraded / clean steps
    selected: dict[str, list[int]]
    choices_r: dict[str, dict[str, float]] = field(default_factory=dict)  # as choices, r_rel
    baselines_r: dict[str, dict[str, float]] = field(default_factory=dict)  # as baselines
    gyro: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)  # see below
    gyro_truth: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    #: seq -> step / position / rotation -> NEES summary (a calibrated model, first repeat)
    consistency: dict[str, dict[str, Consistency]] = field(default_factory=dict)

    def lines(self) -> list[str]:
        """Return the paper-style table, then the comparisons."""
        out = ['seq     t_rel [%]        r_rel [deg/100m]   t_rmse [m]        r_rmse [deg]']
        for seq, row in self.rows.items():
            cells = [f'{row[k][0]:7.2f} ± {row[k][1]:5.2f}' for k in ('t_rel', 'r_rel')]
            cells += [f'{row[k][0]:7.4f} ± {row[k][1]:6.4f}' for k in ('t_rmse', 'r_rmse')]
            out.append(f'{seq:<6}  ' + '   '.join(cells))
        out.append('t_rel [%] by iteration choice and baselines (first repeat):')
        for seq in self.choices:
            c, b = self.choices[seq], self.baselines.get(seq, {})
            out.append(
                f'  {seq:<6} critic {c["critic"]:6.2f}  last {c["last"]:6.2f}  '
                f'oracle {c["oracle"]:6.2f}  | IMU only {b.get("imu_only", float("nan")):8.2f}'
                f'  mean motion {b.get("mean_motion", float("nan")):7.2f}'
            )
        out.append('r_rel [deg/100m] by iteration choice and baselines (first repeat):')
        for seq in self.choices_r:
            c, b = self.choices_r[seq], self.baselines_r.get(seq, {})
            out.append(
                f'  {seq:<6} critic {c["critic"]:6.2f}  last {c["last"]:6.2f}  '
                f'oracle {c["oracle"]:6.2f}  | IMU only {b.get("imu_only", float("nan")):8.2f}'
                f'  mean motion {b.get("mean_motion", float("nan")):7.2f}'
            )
        if self.gyro:
            out.append(
                'rotation against the integrated gyro per camera axis (correlation, slope; '
                'critic-selected, first repeat):'
            )
        for seq, g in self.gyro.items():
            cells = [f'{a}: {g[a][0]:.4f}, {g[a][1]:.3f}' for a in ('x', 'y', 'z')]
            out.append(f'  {seq:<6} ' + '   '.join(cells))
            truth = self.gyro_truth.get(seq)
            if truth:
                cells = [f'{a}: {truth[a][0]:.4f}, {truth[a][1]:.3f}' for a in ('x', 'y', 'z')]
                out.append(f'  {"":<6} ' + '   '.join(cells) + '   (the ground truth)')
        for seq, w in self.weights.items():
            out.append(
                f'  {seq}: mean flow weight {w["flow_degraded"]:.3f} on '
                f'{int(w["degraded_steps"])} degraded steps, {w["flow_clean"]:.3f} on clean ones'
            )
        if self.consistency:
            out.append(
                'covariance consistency (NEES of the calibrated uncertainty; first repeat):'
            )
        for seq, cons in self.consistency.items():
            out += [f'  {seq:<6} ' + c.line(what) for what, c in cons.items()]
        return out


@dataclass(frozen=True)
class EvalModel:
    """A model loaded once for evaluation, with what its file says about its training."""

    network: Xirvio  # eager (a checkpoint), or the scripted network of an exported file
    config: dict[str, Any]  # the model configuration (flow_backend, flow_input_hw, iterations)
    flow_preset: str  # the DIS preset of its flow cache
    mean_motion: list[float] | None  # the training data's mean step (checkpoints only)
    calibration: Calibration | None = None  # the fitted uncertainty, when the file has one


def load_model(path: Path) -> EvalModel:
    """Load a checkpoint, or the network inside an exported ``.ts`` file (checked), once."""
    if path.suffix == '.ts':
        from xirvio_ros.modelfile.load import load_exported

        module, meta = load_exported(path)
        preset = meta['flow_backend'].get('preset', 'medium')
        return EvalModel(module.model, meta['config'], preset, None, _calibration(meta, path))
    from xirvio_ros.learning.checkpoint import model_from_checkpoint

    model, ckpt = model_from_checkpoint(path)
    preset = ckpt['train'].get('dis_preset', 'medium')
    cal = _calibration({'uncertainty': ckpt.get('calibration')}, path)
    return EvalModel(model, ckpt['config'], preset, ckpt.get('target_mean'), cal)


def _calibration(meta: dict[str, Any], path: Path) -> Calibration | None:
    values = meta.get('uncertainty')
    return None if not values else Calibration.from_meta(values, f'{path}: uncertainty')


def load_eval_items(
    model: EvalModel,
    roots: list[Path],
    sequences: list[str],
    cache_dir: Path | None = None,
    progress: bool = True,
) -> list[tuple[str, SequenceSteps, Path | None]]:
    """
    Read the named sequences of the odometry-layout ``roots`` as :func:`run_eval`'s ``items``.

    Flows are computed (or read from ``cache_dir``) with the flow settings ``model`` was trained
    with. Roots are taken in order and their sequences in name order; a sequence is labelled by
    its name, or with several roots by ``ROOT_FOLDER/NAME``.

    Raises
    ------
    XirvioError
        When one of ``sequences`` is complete under no root, naming what is missing
        (:func:`~xirvio_ros.kitti.odometry.require_sequences`), or a root is not an odometry
        layout.

    """
    from xirvio_ros.kitti.odometry import require_sequences
    from xirvio_ros.learning.flowcache import FlowSettings
    from xirvio_ros.learning.windows import list_sequences, load_sequence

    require_sequences(roots, sequences)  # before any work: every name asked for is scored
    cfg = model.config
    settings = FlowSettings.of_model(cfg, model.flow_preset)
    items: list[tuple[str, SequenceSteps, Path | None]] = []
    for root in roots:
        for name in list_sequences(root):
            if name in sequences:
                seq = load_sequence(root, name, settings, cache_dir=cache_dir, progress=progress)
                items.append((name if len(roots) == 1 else f'{root.name}/{name}', seq, root))
    if not items:
        raise XirvioError(f'none of the sequences {" ".join(sequences)} found under --data')
    return items


def run_eval(
    model: EvalModel | Path,
    items: list[tuple[str, SequenceSteps, Path | None]],
    out: Path,
    iterations: int = 16,
    repeats: int = DEFAULT_REPEATS,
    iteration_counts: tuple[int, ...] = (1, 2, 4, 8, 16),
    mean_motion: list[float] | None = None,
    beta: float = 10.0,
    overwrite: bool = False,
    inputs: tuple[str | Path, ...] = (),
) -> EvalReport:
    """
    Evaluate ``model`` (loaded, or a path to load); write plots, pose files and the report.

    ``items`` holds ``(label, sequence, odometry root or None)``; the root enables the IMU-only
    baseline. Each sequence runs ``repeats`` times (noise seeds 0, 1, ...): the table gives the
    mean and the standard deviation over them.

    The folder ``out`` is written whole or not at all (built under a temporary name, marked as
    eval's and renamed at the end: a stopped run leaves nothing). It may not exist, unless
    empty, or with ``overwrite`` an earlier output of eval; nor be, contain or sit inside
    ``inputs`` (the data roots, the model, the flow cache).
    """
    from xirvio_ros.files.folders import atomic_dir
    from xirvio_ros.files.ownership import owned_by

    loaded = load_model(model) if isinstance(model, Path) else model
    mark = owned_by(EVAL_TOOL, 'an evaluation folder')
    with atomic_dir(
        out, overwrite, inputs=inputs, replaceable=mark, tool=EVAL_TOOL, empty_ok=True
    ) as work:
        return _eval_into(
            loaded, items, work, iterations, repeats, iteration_counts, mean_motion, beta
        )


#: The mark of eval's output folder (:func:`xirvio_ros.files.ownership.not_owned`).
EVAL_TOOL = 'eval'


def _eval_into(
    loaded: EvalModel,
    items: list[tuple[str, SequenceSteps, Path | None]],
    out: Path,
    iterations: int,
    repeats: int,
    iteration_counts: tuple[int, ...],
    mean_motion: list[float] | None,
    beta: float,
) -> EvalReport:
    """Run :func:`run_eval`'s evaluation, writing into the (temporary) folder ``out``."""
    from xirvio_ros.files import plots
    from xirvio_ros.kitti.poses import write_poses

    network = loaded.network
    (out / 'results').mkdir(exist_ok=True)
    rep = EvalReport({}, {}, {}, {}, [], list(iteration_counts), {}, {})
    loss, score = {}, {}
    ms_by_count: dict[int, list[float]] = {c: [] for c in iteration_counts}
    for label, seq, root in items:
        vis = encode_visual(network, seq.flows)
        runs = [
            evaluate_sequence(network, seq, iterations, seed=r, beta=beta, visual=vis)
            for r in range(repeats)
        ]
        first = runs[0]
        rep.rows[label] = {
            k: (
                float(np.mean([getattr(r.metrics['critic'], k) for r in runs])),
                float(np.std([getattr(r.metrics['critic'], k) for r in runs])),
            )
            for k in ('t_rel', 'r_rel', 't_rmse', 'r_rmse')
        }
        rep.choices[label] = {k: m.t_rel for k, m in first.metrics.items()}
        rep.choices_r[label] = {k: m.r_rel for k, m in first.metrics.items()}
        rep.selected[label] = first.selected_hist.tolist()
        if loaded.calibration is not None:
            rep.consistency[label] = sequence_consistency(loaded.calibration, seq, first)
        name = label.replace('/', '_')  # ROOT/NAME with several roots: one file name
        write_poses(out / 'results' / f'{name}.txt', first.trajectories['critic'])
        base: dict[str, float] = {}
        base_r: dict[str, float] = {}
        paths = {'ground truth': seq.poses, 'XIRVIO (critic)': first.trajectories['critic']}
        if root is not None:
            imu_m, imu_traj = imu_only_baseline(root, seq.sequence)
            base['imu_only'] = imu_m.t_rel
            base_r['imu_only'] = imu_m.r_rel
            paths['IMU only'] = imu_traj
            gyro = gyro_in_camera(root, seq.sequence, seq)[: first.relative.shape[0]]
            rep.gyro[label] = gyro_follow(first.relative, gyro)
            truth = seq.targets[: gyro.shape[0]].astype(np.float32)
            rep.gyro_truth[label] = gyro_follow(truth, gyro)
        if mean_motion is not None:
            mm, mm_traj = mean_motion_baseline(seq, mean_motion)
            base['mean_motion'] = mm.t_rel
            base_r['mean_motion'] = mm.r_rel
            paths['mean motion'] = mm_traj
        rep.baselines[label] = base
        rep.baselines_r[label] = base_r
        view = {k: v for k, v in paths.items() if k != 'IMU only'}
        plots.plot_trajectories(out / f'trajectory_{name}.png', f'sequence {label}', view)
        speed = np.linalg.norm(seq.targets[:, :3], axis=1) / np.diff(seq.t_ns * 1e-9)
        flags = seq.degraded_visual[: first.weights_per_step.shape[0]]
        plots.plot_policy(
            out / f'policy_{name}.png',
            f'policy weights along sequence {label}',
            seq.poses,
            first.weights_per_step,
            speed[: flags.size],
            flags,
        )
        if flags.any():
            w = first.weights_per_step[:, 0]
            rep.weights[label] = {
                'flow_degraded': float(w[flags].mean()),
                'flow_clean': float(w[~flags].mean()),
                'degraded_steps': float(flags.sum()),
            }
        loss[label], score[label] = first.iteration_loss, first.iteration_score
        rep.iteration_t_rel[label] = []
        for count in iteration_counts:
            r = evaluate_sequence(network, seq, count, seed=0, beta=beta, visual=vis)
            rep.iteration_t_rel[label].append(r.metrics['critic'].t_rel)
            ms_by_count[count].append(r.ms_per_window)
    rep.iteration_ms = [float(np.mean(ms_by_count[c])) for c in iteration_counts]
    plots.plot_iterations(
        out / 'iterations.png', list(iteration_counts), rep.iteration_t_rel, rep.iteration_ms
    )
    plots.plot_per_iteration(out / 'per_iteration.png', loss, score)
    import json

    (out / 'report.json').write_text(json.dumps(_plain(rep), indent=1))
    (out / 'report.txt').write_text('\n'.join(rep.lines()) + '\n')
    return rep


def _plain(rep: EvalReport) -> dict[str, object]:
    from dataclasses import asdict

    return asdict(rep)
