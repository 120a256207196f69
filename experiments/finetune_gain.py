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
The gain of a fine-tune: a model on a held-out drive before and after a user's own recording.

One experiment end to end (issue 32, item 3), each step's output kept under ``--out`` and
reused when the script is run again:

1. The data, as two bags of one rig: a training bag and a held-out bag (``--train-bag`` and
   ``--heldout-bag``); or ``--real ROOT``: a KITTI odometry root (``../shared/data/kitti/real``,
   KITTI 00 frames 0-199) through ``xirvio kitti2bag``, frames ``--train-frames`` (0:140) for
   training and ``--heldout-frames`` (140:200) held out; or ``--synthetic``: another robot,
   two drives of one rig (``xirvio synth --motion handheld``, a 4:3 ``hfov:65`` camera at
   192x256 and 20 Hz by default, seeds ``--train-seed`` and ``--heldout-seed``) through
   ``xirvio kitti2bag``: 240 s of walking (171 m) for training and 180 s (118 m) held out, long
   enough for t_rel and r_rel (KITTI's shortest segment is 100 m; at 160 s seed 12 walks 105 m,
   a handful of segments).
2. The training bag through ``xirvio bag2kitti`` at the model's frame interval: the data's
   frames, minutes of driving and metres are printed.
3. Before: the held-out bag replayed through ``--model`` (``xirvio replay``'s function, seed 0):
   t_rel / r_rel where the drive is long enough for KITTI's 100 m segments, t_rmse / r_rmse,
   the path-length error (%), the yaw error (deg: the estimate's heading change from the first
   to the last estimate less the truth's), ATE and the mean position NEES.
4. ``xirvio train --recipe finetune --init MODEL --data DATA --minutes BUDGET --cache ...``
   (``--checkpoint-every 10``; with ``--real`` ``--val-fraction 0.2``, so that the
   calibration has the 20 held-out steps it needs; ``--train-arg`` adds options); while it
   trains, its ``ckpt.pt`` is copied every ``--snapshot-minutes`` of training into
   ``snapshots/``. A snapshot is the generator at that moment with the joint stage's critic and
   no uncertainty calibration (the model publishes the Monte-Carlo spread, so its NEES is not
   the final one's); the final checkpoint has the critic stage and the calibration.
5. Every snapshot and the final checkpoint exported (``xirvio export``) and scored as in 3
   (each model's scores kept in ``OUT/scores/``: the replay of the 180 s synthetic drive, 1798
   estimates, took 10.6 min on this 2-core CPU while it was shared; a free one gave 58
   estimates in 3-5 s).

Printed: a table of the scores against fine-tune minutes and one Markdown row (before and
after) for the README and models/README.md. Written: ``OUT/finetune_gain.json`` (every
number) and the figure ``--figure`` (default ``docs/finetune_NAME.png``: the errors against
fine-tune minutes, the model before at 0). The fine-tune minutes are the training log's clock
(``log.csv``'s ``seconds``), which starts after the flow cache is built; the wall time of the
whole ``xirvio train`` (flows and calibration included) is printed beside it.

    python experiments/finetune_gain.py --real ../shared/data/kitti/real --out runs/gain_real
    python experiments/finetune_gain.py --synthetic --out runs/gain_walk
    python experiments/finetune_gain.py --train-bag A --heldout-bag B --out runs/gain_mine
"""

import argparse
import csv
import io
import json
import math
from pathlib import Path
import shutil
import subprocess
import sys
import time

import numpy as np
from xirvio_ros.bag.bag2kitti import Bag2KittiOptions, bag_to_kitti
from xirvio_ros.bag.kitti2bag import convert
from xirvio_ros.bag.replay import replay
from xirvio_ros.core.metrics import path_length_m
from xirvio_ros.files.atomic import write_bytes_atomic
from xirvio_ros.kitti.poses import read_poses
from xirvio_ros.kitti.sources import open_source, select_frames
from xirvio_ros.learning.checkpoint import read_checkpoint
from xirvio_ros.learning.export import export_checkpoint
from xirvio_ros.modelfile.load import read_metadata
from xirvio_ros.synth.sequence import SynthConfig, synthesize


ROOT = Path(__file__).resolve().parents[1]
RAW_DRIVE = Path('2011_09_26') / '2011_09_26_drive_0001_sync'
#: The scores of one model on the held-out bag, in the printed table's order.
SCORES = (
    't_rel', 'r_rel', 't_rmse', 'r_rmse', 'path_err_pct', 'yaw_err_deg', 'ate_m', 'nees_position'
)  # fmt: skip


def frame_range(text: str) -> tuple[int, int]:
    """``START:STOP`` as two integers (a Python slice of frames)."""
    first, _, stop = text.partition(':')
    return int(first), int(stop)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Return the command line's options."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument('--train-bag', type=Path, help='a training bag (with --heldout-bag)')
    source.add_argument('--real', type=Path, metavar='ROOT', help='a KITTI odometry root')
    source.add_argument('--synthetic', action='store_true', help='two drives of another robot')
    p.add_argument('--heldout-bag', type=Path, help='the held-out bag of --train-bag')
    p.add_argument('--out', type=Path, required=True, help='work folder (each step kept)')
    p.add_argument('--name', help='the experiment (default: real_kitti00, handheld or bags)')
    p.add_argument('--model', type=Path, default=ROOT / 'models' / 'xirvio_synth.ts')
    p.add_argument('--minutes', type=float, default=15.0, help='the fine-tune (default 15)')
    p.add_argument(
        '--snapshot-minutes', type=float, default=2.5, help='between snapshots (default 2.5)'
    )
    p.add_argument('--figure', type=Path, help='default docs/finetune_NAME.png')
    p.add_argument('--train-frames', type=frame_range, default=(0, 140), metavar='START:STOP')
    p.add_argument('--heldout-frames', type=frame_range, default=(140, 200), metavar='START:STOP')
    p.add_argument('--train-seconds', type=float, default=240.0, help='synthetic training drive')
    p.add_argument('--heldout-seconds', type=float, default=180.0, help='synthetic held out')
    p.add_argument('--fps', type=float, default=20.0, help="the synthetic rig's camera rate")
    p.add_argument('--size', type=int, nargs=2, default=[192, 256], metavar=('H', 'W'))
    p.add_argument('--camera', default='hfov:65', help="the synthetic rig's camera")
    p.add_argument('--motion', default='handheld', help="the synthetic rig's motion")
    p.add_argument('--train-seed', type=int, default=11)
    p.add_argument('--heldout-seed', type=int, default=12)
    p.add_argument(
        '--train-arg', action='append', default=[], metavar='ARG',
        help='one more argument to xirvio train, e.g. --train-arg=--batch=16 (repeatable)',
    )  # fmt: skip
    args = p.parse_args(argv)
    if (args.train_bag is None) != (args.heldout_bag is None):
        p.error('--train-bag and --heldout-bag go together')
    if args.name is None:
        args.name = 'real_kitti00' if args.real else 'handheld' if args.synthetic else 'bags'
    if args.figure is None:
        args.figure = ROOT / 'docs' / f'finetune_{args.name}.png'
    return args


def bag_of(source: Path, bag: Path, frames: tuple[int, int] | None = None) -> Path:
    """``xirvio kitti2bag SOURCE -o BAG [--frames START:STOP]`` once; return the bag."""
    if not bag.is_dir():
        first, stop = frames if frames is not None else (None, None)
        convert(select_frames(open_source(source), first, stop), bag, progress=False)
    return bag


def synthetic_drive(args: argparse.Namespace, seed: int, seconds: float, out: Path) -> Path:
    """Render one drive of the synthetic rig (raw layout) once; return its drive folder."""
    if not out.is_dir():
        cfg = SynthConfig(
            seconds=seconds, camera_hz=args.fps, seed=seed, layout='raw', motion=args.motion,
            height=args.size[0], width=args.size[1], camera=args.camera,
        )  # fmt: skip
        print(f'rendering {out} ({seconds:g} s at {args.fps:g} Hz, seed {seed})', flush=True)
        synthesize(cfg, out, progress=False)
    return out / RAW_DRIVE


def bags(args: argparse.Namespace) -> tuple[Path, Path]:
    """Return the training and the held-out bag of the chosen source (made once)."""
    out = args.out
    if args.train_bag is not None:
        return args.train_bag, args.heldout_bag
    if args.real is not None:
        return (
            bag_of(args.real, out / 'train_bag', args.train_frames),
            bag_of(args.real, out / 'heldout_bag', args.heldout_frames),
        )
    train = synthetic_drive(args, args.train_seed, args.train_seconds, out / 'train_raw')
    held = synthetic_drive(args, args.heldout_seed, args.heldout_seconds, out / 'heldout_raw')
    return bag_of(train, out / 'train_bag'), bag_of(held, out / 'heldout_bag')


def training_data(bag: Path, model: Path, out: Path) -> dict:
    """``xirvio bag2kitti BAG --model MODEL`` once; its frames, minutes and metres."""
    if not out.is_dir():
        interval_s = float(read_metadata(model)[1]['frame_interval_s'])
        options = Bag2KittiOptions(interval_ns=round(interval_s * 1e9))
        print('\n'.join(bag_to_kitti(bag, out, options, progress=False).lines()), flush=True)
    frames = metres = seconds = 0.0
    for pose_file in sorted((out / 'poses').glob('*.txt')):
        poses = read_poses(pose_file).poses_w_cam
        stamps = (out / 'sequences' / pose_file.stem / 'times.txt').read_text().split()
        frames += poses.shape[0]
        metres += path_length_m(poses)
        seconds += float(stamps[-1]) - float(stamps[0])
    return {'frames': int(frames), 'minutes': seconds / 60.0, 'metres': metres}


def heading_deg(poses: list[np.ndarray]) -> float:
    """Return the unwrapped heading change [deg] of base_link (x forward, z up) along ``poses``."""
    yaw = np.unwrap([np.arctan2(p[1, 0], p[0, 0]) for p in poses])
    return float(np.rad2deg(yaw[-1] - yaw[0]))


def path_and_yaw(summary) -> dict:
    """Estimated and true path length [m] and heading change [deg] at the estimates' stamps."""
    pts = [(t, p) for e in summary.estimates for t, p in (e.extra or [(e.t_ns, e.pose)])]
    stamps = np.array(sorted(summary.truth))
    est, gt = [np.eye(4)], [summary.truth[int(stamps[0])]]
    for t, pose in pts:
        est.append(pose)
        gt.append(summary.truth[int(stamps[np.argmin(np.abs(stamps - t))])])
    path, truth = (path_length_m(np.array([p[:3, 3] for p in x])) for x in (est, gt))
    yaw, truth_yaw = heading_deg(est), heading_deg(gt)
    return {
        'path_m': path, 'truth_m': truth, 'path_err_pct': 100.0 * (path - truth) / truth,
        'yaw_deg': yaw, 'truth_yaw_deg': truth_yaw, 'yaw_err_deg': yaw - truth_yaw,
    }  # fmt: skip


def scores(bag: Path, model: Path) -> dict:
    """Replay ``bag`` through ``model`` (seed 0) and return its scores."""
    began = time.perf_counter()
    summary = replay(bag, model, seed=0, progress=False)
    mt, pos = summary.metrics, summary.consistency.get('position')
    nan = float('nan')
    return {
        'estimates': len(summary.estimates),
        'segments': mt.segments if mt is not None else 0,
        't_rel': mt.t_rel if mt is not None else nan,
        'r_rel': mt.r_rel if mt is not None else nan,
        't_rmse': mt.t_rmse if mt is not None else nan,
        'r_rmse': mt.r_rmse if mt is not None else nan,
        'ate_m': summary.ate_m,
        'nees_position': pos.mean_nees if pos is not None else nan,
        'truth_length_m': summary.truth_length_m,
        'replay_s': time.perf_counter() - began,
        **path_and_yaw(summary),
    }


def cached_scores(out: Path, label: str, bag: Path, model: Path) -> dict:
    """:func:`scores`, kept in ``OUT/scores/LABEL.json`` while the bag and the model file stay."""
    path = out / 'scores' / f'{label}.json'
    key = {'bag': str(bag), 'model': str(model), 'model_mtime_ns': model.stat().st_mtime_ns}
    if path.is_file():
        kept = json.loads(path.read_text())
        if kept['key'] == key:
            return kept['scores']
    found = scores(bag, model)
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps({'key': key, 'scores': found}))
    return found


def train_command(args: argparse.Namespace, data: Path, run: Path) -> list[str]:
    """
    Return the ``xirvio train --recipe finetune`` command line.

    With ``--real``, ``--val-fraction 0.2`` unless a ``--train-arg`` gives one: the last 10 %
    of 140 frames are 12 held-out steps to calibrate on, 15 % are 19, and the calibration of the
    uncertainty needs 20.
    """
    given = any(a.startswith('--val-fraction') for a in args.train_arg)
    held_out = ['--val-fraction', '0.2'] if args.real is not None and not given else []
    return [
        sys.executable, '-m', 'xirvio_ros.app.cli', 'train', '--recipe', 'finetune',
        '--init', str(args.model), '--data', str(data), '--out', str(run),
        '--minutes', f'{args.minutes:g}', '--cache', str(args.out / 'flows'),
        '--checkpoint-every', '10', '--quiet', *held_out, *args.train_arg,
    ]  # fmt: skip


def train_with_snapshots(cmd: list[str], run: Path, snaps: Path, every_s: float) -> float:
    """Run ``cmd``; copy ``run/ckpt.pt`` every ``every_s`` of training; return its wall time."""
    snaps.mkdir(parents=True, exist_ok=True)
    print('$ ' + ' '.join(cmd), flush=True)
    began, last, count, copied = time.perf_counter(), None, 0, None
    proc = subprocess.Popen(cmd, cwd=ROOT)
    try:
        while proc.poll() is None:
            time.sleep(2.0)
            if last is None and (run / 'log.csv').is_file():
                last = time.perf_counter()  # the training clock starts with its first step
            ckpt = run / 'ckpt.pt'
            if last is None or time.perf_counter() - last < every_s or not ckpt.is_file():
                continue
            written = ckpt.stat().st_mtime_ns
            if written != copied:  # a checkpoint not copied yet (written whole, by a rename)
                count, copied = count + 1, written
                shutil.copyfile(ckpt, snaps / f'snap_{count:02d}.pt')
                last = time.perf_counter()
    except BaseException:
        proc.terminate()
        proc.wait()
        raise
    if proc.returncode != 0:
        raise SystemExit(f'xirvio train failed (exit {proc.returncode}); see its output above')
    return time.perf_counter() - began


def log_seconds(path: Path, key: str) -> dict[int, float]:
    """``{step: seconds}`` of a run's ``log.csv`` (``key`` 'step') or ``critic_stage.csv``."""
    if not path.is_file():
        return {}
    with path.open(newline='') as f:
        return {int(float(r[key])): float(r['seconds']) for r in csv.DictReader(f)}


def checkpoints(run: Path, snaps: Path) -> list[dict]:
    """Return the snapshots (one a step) and the final checkpoint, with fine-tune minutes."""
    seconds = log_seconds(run / 'log.csv', 'step')
    stage = log_seconds(run / 'critic_stage.csv', 'stage_step')
    final = read_checkpoint(run / 'ckpt.pt')['state']['step']
    out, seen = [], {final}
    for snap in sorted(snaps.glob('snap_*.pt')):
        step = read_checkpoint(snap)['state']['step']  # log.csv's row of step k says k - 1
        if step not in seen and step - 1 in seconds:
            seen.add(step)
            out.append({'label': snap.stem, 'ckpt': snap, 'step': step,
                        'minutes': seconds[step - 1] / 60.0})  # fmt: skip
    end_s = max([*seconds.values(), *stage.values(), 0.0])
    out.append({'label': 'final', 'ckpt': run / 'ckpt.pt', 'step': final, 'minutes': end_s / 60})
    return out


def fine_tune(args: argparse.Namespace, data: Path) -> tuple[list[dict], float]:
    """Train once (kept in ``OUT/run``); return the checkpoints and the wall time."""
    run, snaps, done = args.out / 'run', args.out / 'snapshots', args.out / 'train.json'
    if done.is_file():
        wall_s = json.loads(done.read_text())['wall_s']
    else:
        if run.exists():
            raise SystemExit(f'{run} is left from an unfinished run; remove it and {snaps}')
        cmd = train_command(args, data, run)
        wall_s = train_with_snapshots(cmd, run, snaps, args.snapshot_minutes * 60.0)
        done.write_text(json.dumps({'wall_s': wall_s, 'command': cmd}))
    return checkpoints(run, snaps), wall_s


def scored_checkpoints(args: argparse.Namespace, found: list[dict], held: Path) -> list[dict]:
    """Export each checkpoint once and score it on the held-out bag."""
    models = args.out / 'models'
    models.mkdir(exist_ok=True)
    rows = []
    for c in found:
        ts = models / f'{c["label"]}.ts'
        if not ts.is_file():
            export_checkpoint(c['ckpt'], ts)
        row = {'label': c['label'], 'step': c['step'], 'minutes': c['minutes'], 'model': str(ts)}
        rows.append({**row, **cached_scores(args.out, c['label'], held, ts)})
        print(table_line(rows[-1]), flush=True)
    return rows


def fmt(value: float, digits: int = 2) -> str:
    """Return ``value`` with ``digits`` decimals, or '-' when it is not a number."""
    return '-' if value is None or not math.isfinite(value) else f'{value:.{digits}f}'


TABLE_HEAD = (
    '| model | steps | minutes | t_rel [%] | r_rel [deg/100 m] | t_rmse [m] | r_rmse [deg] | '
    'path error [%] | yaw error [deg] | ATE [m] | position NEES |\n' + '| --- ' * 11 + '|'
)


def table_line(r: dict) -> str:
    """One row of the printed table."""
    return (
        f'| {r["label"]} | {r["step"]} | {r["minutes"]:.1f} | {fmt(r["t_rel"])} | '
        f'{fmt(r["r_rel"])} | {fmt(r["t_rmse"], 4)} | {fmt(r["r_rmse"], 4)} | '
        f'{fmt(r["path_err_pct"], 1)} | {fmt(r["yaw_err_deg"], 1)} | {fmt(r["ate_m"])} | '
        f'{fmt(r["nees_position"])} |'
    )


def gain_row(name: str, data: dict, before: dict, after: dict) -> str:
    """Return the Markdown row for the README: the data, and each error before -> after."""

    def pair(key: str, digits: int = 2, absolute: bool = False) -> str:
        a, b = before[key], after[key]
        a, b = (abs(a), abs(b)) if absolute else (a, b)
        ratio = f' ({b / a:.2f}x)' if math.isfinite(a) and math.isfinite(b) and a else ''
        return f'{fmt(a, digits)} -> {fmt(b, digits)}{ratio}'

    return (
        '| experiment | training data | fine-tune | t_rel [%] | r_rel [deg/100 m] | '
        'path error, abs. [%] | yaw error, abs. [deg] | ATE [m] | position NEES |\n'
        + '| --- ' * 9
        + '|\n'
        + f'| {name} | {data["frames"]} frames, {data["minutes"]:.1f} min, '
        f'{data["metres"]:.0f} m | {after["minutes"]:.1f} min, {after["step"]} steps | '
        f'{pair("t_rel")} | {pair("r_rel")} | {pair("path_err_pct", 1, True)} | '
        f'{pair("yaw_err_deg", 1, True)} | {pair("ate_m")} | {pair("nees_position")} |'
    )


def figure(path: Path, name: str, data: dict, rows: list[dict]) -> None:
    """Errors against fine-tune minutes (the model before at 0, the final one a star)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    panels = [('path_err_pct', '|path-length error| [%]'), ('yaw_err_deg', '|yaw error| [deg]'),
              ('ate_m', 'ATE [m]')]  # fmt: skip
    if any(math.isfinite(r['t_rel']) for r in rows):
        panels += [('t_rel', 't_rel [%]'), ('r_rel', 'r_rel [deg/100 m]')]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.0), squeeze=False)
    x = np.array([r['minutes'] for r in rows])
    for ax, (key, label) in zip(axes[0], panels, strict=True):
        y = np.abs([r[key] for r in rows])
        ax.plot(x[:-1], y[:-1], 'o-', color='tab:blue', label='before (0 min), snapshots')
        ax.plot(x[-1], y[-1], '*', color='tab:red', markersize=12, label='final')
        ax.set_xlabel('fine-tune [min]')
        ax.set_ylabel(label)
        top = np.nanmax(y) if np.isfinite(y).any() else 1.0
        ax.set_ylim(0, 1.15 * top if top > 0 else 1.0)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(
        f'{name}: {data["frames"]} training frames ({data["minutes"]:.1f} min, '
        f'{data["metres"]:.0f} m); held-out drive, seed 0', fontsize=10,
    )  # fmt: skip
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=110)
    plt.close(fig)
    write_bytes_atomic(final=path, data=buffer.getbuffer())


def main() -> None:
    args = parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    train_bag, held = bags(args)
    data = training_data(train_bag, args.model, args.out / 'train_data')
    print(
        f'training data: {data["frames"]} frames at the model\'s interval, '
        f'{data["minutes"]:.2f} min of driving, {data["metres"]:.1f} m', flush=True
    )  # fmt: skip
    print(TABLE_HEAD)
    before = {'label': 'before', 'step': 0, 'minutes': 0.0, 'model': str(args.model),
              **cached_scores(args.out, 'before', held, args.model)}  # fmt: skip
    print(table_line(before), flush=True)
    found, wall_s = fine_tune(args, args.out / 'train_data')
    rows = [before, *scored_checkpoints(args, found, held)]
    print(f'xirvio train: {wall_s / 60:.1f} min of wall time (flow cache and calibration in)')
    print(gain_row(args.name, data, before, rows[-1]))
    result = {'name': args.name, 'model': str(args.model), 'data': data, 'train_wall_s': wall_s,
              'heldout_bag': str(held), 'train_bag': str(train_bag), 'rows': rows}  # fmt: skip
    (args.out / 'finetune_gain.json').write_text(json.dumps(result, indent=1, default=str))
    figure(args.figure, args.name, data, rows)
    print(f'wrote {args.out / "finetune_gain.json"} and {args.figure}')


if __name__ == '__main__':
    main()
