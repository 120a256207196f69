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
The training loop behind ``xirvio train``: the joint stage, then the critic stage.

The joint stage runs :meth:`~xirvio_ros.learning.train.trainer.Trainer.train_step` until the step,
epoch or time limit; with ``critic_stage`` > 0 the critic stage follows
(:mod:`xirvio_ros.learning.train.critic_stage`) and, under a time limit, the joint stage ends early
by the stage's estimated time, so that both fit. A checkpoint is written every
``checkpoint_every`` steps of either stage and at the end; a run resumed after the critic stage
began continues the stage and never trains the generator again.

Outputs in the run folder: ``ckpt.pt`` (latest, resumable), ``log.csv`` and
``critic_stage.csv`` (:mod:`xirvio_ros.learning.train.logs`), TensorBoard events when
``tensorboard`` is installed. One run at a time in a folder; under ``torchrun`` rank 0 writes. The
folder is created, and marked as train's (:data:`RUN_FILES`,
:func:`xirvio_ros.files.ownership.write_manifest`), only when the first step completes: a run
stopped before that leaves nothing. A new run needs a new or empty folder, or one of train's
without ``ckpt.pt``; ``--resume`` continues one.

Last, the model's uncertainty is calibrated on the held-out validation windows
(:func:`xirvio_ros.learning.calibrate.calibrate`) and stored in the checkpoint; ``xirvio export``
writes it into the model file, where the runtime reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from pathlib import Path
import time
from typing import Any

from tqdm import tqdm
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.lock import run_lock
from xirvio_ros.files.ownership import not_owned, read_manifest, write_manifest
from xirvio_ros.learning.checkpoint import (
    checkpoint_config,
    init_checkpoint,
    load_weights,
    read_checkpoint,
)
from xirvio_ros.learning.train.config import TrainConfig
from xirvio_ros.learning.train.critic_stage import stage_changes, stage_reserve_s
from xirvio_ros.learning.train.distributed import init_distributed, world
from xirvio_ros.learning.train.logs import RunLog, StageLog
from xirvio_ros.learning.train.recipes import FROM_MODEL
from xirvio_ros.learning.train.trainer import load_data, model_config, Trainer
from xirvio_ros.learning.windows import split_validation, WindowSet


#: The mark of train's run folders, and what train writes there (``/``: a folder it owns).
TOOL = 'train'
RUN_FILES = ('ckpt.pt', 'log.csv', 'critic_stage.csv', 'tensorboard/')


@dataclass(frozen=True)
class TrainSummary:
    """What a run did."""

    out: Path
    steps: int
    windows: int
    seconds: float
    last: dict[str, float]
    stage_steps: int = 0
    calibration: str = ''

    def lines(self) -> list[str]:
        """Human-readable report."""
        rate = self.seconds / max(self.steps, 1)
        last = (
            '  last step: '
            + ', '.join(
                f'{k} {self.last[k]:.4g}'
                for k in ('loss_pose', 'loss_adv', 'loss_c', 'critic_rank')
                if k in self.last
            )
            if self.last
            else '  no step taken: the run had reached its stop (raise --max-steps or --epochs)'
        )
        stage = f' and {self.stage_steps} critic-stage steps' if self.stage_steps else ''
        return [
            f'trained {self.steps} steps{stage} on {self.windows} windows in {self.seconds:.0f}'
            f' s ({rate:.2f} s/step); checkpoint {self.out / "ckpt.pt"}',
            last,
            *([f'  {self.calibration}'] if self.calibration else []),
        ]


def train(cfg: TrainConfig, resume: bool = False) -> TrainSummary:
    """Train (or, with ``resume``, continue) the run in ``cfg.out``; one run there at a time."""
    init_distributed()
    with run_lock(cfg.out, enabled=world()[0] == 0):
        return _train(cfg, resume)


def _train(cfg: TrainConfig, resume: bool) -> TrainSummary:
    out = Path(cfg.out)
    ckpt_path = out / 'ckpt.pt'
    if ckpt_path.exists() and not resume:
        raise XirvioError(f'{ckpt_path} exists; pass --resume to continue, or another --out')
    if not resume:
        _check_new_run(out)
    if cfg.init is not None and cfg.recipe in FROM_MODEL and not resume:
        cfg = adopt_model_settings(cfg, init_checkpoint(cfg.init))
    elif resume and cfg.recipe in FROM_MODEL and ckpt_path.is_file():  # the run's own settings
        cfg = adopt_model_settings(cfg, read_checkpoint(ckpt_path))
    data, val = split_validation(load_data(cfg), cfg.val_fraction)
    _check_batch(cfg, len(data))
    if resume:
        trainer = _resumed(cfg, data, val, ckpt_path)
    elif cfg.init is not None:
        trainer = _initialised(cfg, data, val, Path(cfg.init))
    else:
        trainer = Trainer(cfg, data, model_config(cfg, data), val)
    began = time.perf_counter()
    row = _joint_stage(cfg, trainer, ckpt_path, began, fresh=not resume)
    if cfg.critic_stage > trainer.state.stage_step:
        trainer.state.joint_done = True
    _start_output(out, trainer.rank == 0)  # a run that took no joint step has none yet
    trainer.save(ckpt_path)
    stage_row = _critic_stage(cfg, trainer, ckpt_path, began)
    note = _calibrate(cfg, trainer, ckpt_path)
    return TrainSummary(
        out, trainer.state.step, len(data), time.perf_counter() - began, row or stage_row,
        trainer.state.stage_step, note,
    )  # fmt: skip


def _check_new_run(out: Path) -> None:
    """Refuse a new run in a folder holding anything train did not write (or a foreign mark)."""
    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir():
        raise XirvioError(f'{out} is a file, not a folder; choose another --out')
    reason = not_owned(out, TOOL, 'a run folder')
    if reason is not None:
        raise XirvioError(
            f'{out} is {reason}; a new run needs a new or empty --out (--resume continues a '
            'run there), so choose another --out (or remove it yourself if nothing there is '
            'needed)'
        )


def _start_output(out: Path, enabled: bool) -> None:
    """Create the run folder and mark it as train's (once; rank 0 only)."""
    if not enabled:
        return
    out.mkdir(parents=True, exist_ok=True)
    mark = read_manifest(out)
    if mark is None or mark['tool'] != TOOL or mark['files'] != sorted(RUN_FILES):
        write_manifest(out, TOOL, RUN_FILES)


def _calibrate(cfg: TrainConfig, trainer: Trainer, ckpt_path: Path) -> str:
    """Fit the uncertainty on the validation part of every sequence; return a report line."""
    from xirvio_ros.learning.calibrate import calibrate
    from xirvio_ros.learning.evaluate import EvalModel

    if trainer.rank != 0 or cfg.val_fraction <= 0:
        return 'uncertainty: not calibrated (no validation windows: --val-fraction 0)'
    model = trainer.model.module if hasattr(trainer.model, 'module') else trainer.model
    model.eval()
    evalm = EvalModel(model, trainer.model_cfg.to_dict(), cfg.dis_preset, None)
    items = [(s.name, s, None) for s in trainer.data.sequences]
    try:
        cal = calibrate(evalm, items, fraction=cfg.val_fraction)
    except XirvioError as exc:
        return f'uncertainty: not calibrated ({exc})'
    trainer.calibration = cal.to_meta()
    trainer.save(ckpt_path)
    return (
        f'uncertainty: calibrated on {cal.steps} held-out steps of {cal.pieces} sequences '
        f'(scale std {cal.scale_std:.3f}, rotation bias std {cal.rotation_bias_std_rad:.1e} '
        'rad a step)'
    )


def adopt_model_settings(cfg: TrainConfig, ckpt: dict[str, Any]) -> TrainConfig:
    """Return ``cfg`` with the variant, flow and view of the model it fine-tunes (``ckpt``)."""
    model = ckpt['config']
    view = tuple(model.get('view_hw') or (0, 0))
    return replace(
        cfg,
        variant=str(model['variant']),
        flow=str(model['flow_backend']),
        flow_hw=tuple(model['flow_input_hw']),
        view_hw=view if view != (0, 0) else None,
        dis_preset=str(ckpt.get('train', {}).get('dis_preset') or cfg.dis_preset),
    )


def _initialised(cfg: TrainConfig, data: WindowSet, val: WindowSet | None, init: Path) -> Trainer:
    """
    Return a new run's trainer whose networks are those of the checkpoint ``init`` (a fine-tune).

    The model configuration is the checkpoint's (its IMU normalisation and start-pose prior
    stay; ``rotation_iterations`` may be given anew); the flows of this run must be those it
    was trained on, so its flow settings must be this run's.
    """
    ckpt = init_checkpoint(init)  # a checkpoint or an exported model file
    model_cfg = checkpoint_config(ckpt, init)
    mine = model_config(cfg, data)
    options = {'flow_backend': '--flow', 'flow_input_hw': '--flow-size', 'variant': '--variant'}
    for key, option in {**options, 'view_hw': "the recipe's view_hw"}.items():
        if getattr(model_cfg, key) != getattr(mine, key):
            raise XirvioError(
                f'--init {init}: its model has {key} {getattr(model_cfg, key)}, this run '
                f'{getattr(mine, key)}; give the same {option} (or train from new weights)'
            )
    if cfg.rotation_iterations is not None:  # the networks' shapes do not depend on it
        model_cfg = model_cfg.with_(rotation_iterations=cfg.rotation_iterations)
    trainer = Trainer(cfg, data, model_cfg, val)
    load_weights(trainer.model, ckpt, init)
    return trainer


def _resumed(cfg: TrainConfig, data: WindowSet, val: WindowSet | None, ckpt_path: Path) -> Trainer:
    """Return the trainer restored from ``ckpt_path``, warning of a changed critic stage."""
    ckpt = read_checkpoint(ckpt_path)
    trainer = Trainer(cfg, data, checkpoint_config(ckpt, ckpt_path), val)
    try:
        trainer.load(ckpt)
    except (KeyError, RuntimeError, TypeError, ValueError) as exc:  # another version's state
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise XirvioError(
            f'{ckpt_path}: cannot resume from it ({first}); it was written by xirvio '
            f'{ckpt.get("package_version", "unknown")}'
        ) from exc
    if trainer.rank == 0:
        for note in stage_changes(ckpt.get('train', {}), cfg.to_dict(), trainer.state.stage_step):
            print(f'warning: {ckpt_path} is {note}', flush=True)
    return trainer


def _joint_stage(
    cfg: TrainConfig, trainer: Trainer, ckpt_path: Path, began: float, fresh: bool = False
) -> dict[str, float]:
    """Train until the stop, the time limit less the critic stage's, or a begun stage."""
    out, enabled = ckpt_path.parent, trainer.rank == 0
    log = RunLog(out, enabled, fresh, on_open=lambda: _start_output(out, enabled))
    stop = _stop_step(cfg, trainer)
    deadline = began + cfg.minutes * 60 if cfg.minutes else math.inf
    bar = tqdm(
        total=None if cfg.minutes else stop,  # a time limit: show steps and rate, not an ETA
        initial=trainer.state.step,
        desc='train',
        unit='step',
        disable=not cfg.progress or trainer.rank != 0,
    )
    row: dict[str, float] = {}
    try:
        # Once the critic stage has begun the generator is final: it is not trained on.
        while (
            not trainer.state.joint_done
            and trainer.state.step < stop
            and time.perf_counter() < deadline - _stage_reserve_s(cfg, trainer)
        ):
            terms = trainer.train_step()
            row = {
                'step': trainer.state.step,
                'epoch': trainer.state.epoch,
                'lr': trainer.opt_g.param_groups[0]['lr'],
                **terms,
                'seconds': time.perf_counter() - began,
            }
            row['val_pose'] = trainer.end_step(terms['loss_pose'])
            log.write(row)
            _check_finite(terms, row['step'], ckpt_path)
            bar.update(1)
            left = f'{max(deadline - time.perf_counter(), 0) / 60:.1f} min' if cfg.minutes else ''
            bar.set_postfix(
                pose=f'{terms["loss_pose"]:.4f}', critic=f'{terms["loss_c"]:.3f}', left=left
            )
            if trainer.state.step % cfg.checkpoint_every == 0:
                trainer.save(ckpt_path)
    finally:
        bar.close()
        log.close()
    return row


#: The most of a time limit kept for the critic stage: a slow start (a loaded CPU) made the
#: estimated stage longer than a 15-minute fine-tune, which then trained 2 joint steps.
STAGE_SHARE_MAX = 0.25


def _stage_reserve_s(cfg: TrainConfig, trainer: Trainer) -> float:
    """Seconds the time limit keeps for what is left of the critic stage (at most a quarter)."""
    if not cfg.minutes:
        return 0.0
    left = cfg.critic_stage - trainer.state.stage_step
    return min(stage_reserve_s(left, trainer.stage_step_s), STAGE_SHARE_MAX * cfg.minutes * 60)


def _critic_stage(
    cfg: TrainConfig, trainer: Trainer, ckpt_path: Path, began: float
) -> dict[str, float]:
    """Run what is left of the critic stage, logging to ``critic_stage.csv``; its last terms."""
    row: dict[str, float] = {}
    if trainer.state.stage_step >= cfg.critic_stage:
        return row
    enabled = trainer.rank == 0
    bar = tqdm(
        total=cfg.critic_stage,
        initial=trainer.state.stage_step,
        desc='critic stage',
        unit='step',
        disable=not cfg.progress or not enabled,
    )
    log = StageLog(ckpt_path.parent / 'critic_stage.csv', trainer.state.stage_step, enabled)
    deadline = began + cfg.minutes * 60 if cfg.minutes else math.inf  # the stage stops there too
    try:
        while trainer.state.stage_step < cfg.critic_stage and time.perf_counter() < deadline:
            terms = trainer.critic_stage_step()
            row = {
                'stage_step': trainer.state.stage_step,
                **terms,
                'seconds': time.perf_counter() - began,
            }
            log.write(row)
            _check_finite(
                terms, trainer.state.stage_step, ckpt_path, 'critic-stage step',
                '--critic-stage-lr',
            )  # fmt: skip
            bar.update(1)
            if trainer.state.stage_step % cfg.checkpoint_every == 0:
                trainer.save(ckpt_path)
    finally:
        bar.close()
        log.close()
    trainer.save(ckpt_path)
    return row


def _stop_step(cfg: TrainConfig, trainer: Trainer) -> int:
    total = cfg.epochs * trainer.steps_per_epoch
    return min(total, cfg.max_steps) if cfg.max_steps is not None else total


def _check_batch(cfg: TrainConfig, windows: int) -> None:
    """Refuse a batch the data cannot fill (it would repeat windows, and grow memory with it)."""
    _, size = world()
    if cfg.batch > windows:
        raise XirvioError(
            f'--batch {cfg.batch} is more than the {windows} windows of the data; use --batch '
            f'{windows} or less, or add data'
        )
    if cfg.batch < size:
        raise XirvioError(f'--batch {cfg.batch} is less than the {size} processes; raise it')


def _check_finite(
    terms: dict[str, float], step: float, ckpt_path: Path, what: str = 'step', rate: str = '--lr'
) -> None:
    """Stop the run at a NaN or infinite loss, before it is saved over the last good state."""
    bad = [k for k, v in terms.items() if not math.isfinite(v)]
    if not bad:
        return
    kept = (
        f'{ckpt_path} keeps the last good state'
        if ckpt_path.is_file()
        else 'no checkpoint was written'
    )
    raise XirvioError(
        f'{what} {int(step)}: non-finite {", ".join(bad)}; training stopped and {kept} (lower '
        f'{rate}, or check the data and the checkpoint)'
    )
