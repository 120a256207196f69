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
Fault class: lost output. ``--overwrite`` replaces only its own tool's marked output.

Also: no output is, holds or sits inside an input or another output of the command, and a run
stopped by a signal leaves nothing it did not finish (issue 20).
"""

import json
import os
from pathlib import Path
import shutil
import signal
import threading
import time

import pytest
from xirvio_ros.app.signals import Terminated
from xirvio_ros.files.ownership import MANIFEST


SYNTH = ['synth', '--frames', 2, '--size', '32x64', '--quiet', '--out']


def _kitti_root(root: Path) -> Path:
    """Write a user's KITTI odometry root (images and poses, no xirvio mark)."""
    seq = root / 'sequences' / '00'
    (seq / 'image_2').mkdir(parents=True)
    (seq / 'image_2' / '000000.png').write_bytes(b'\x89PNG the user image')
    (seq / 'calib.txt').write_text('P0: 1 0 0 0 0 1 0 0 0 0 1 0\n')
    (root / 'poses').mkdir()
    (root / 'poses' / '00.txt').write_text('1 0 0 0 0 1 0 0 0 0 1 0\n')
    return root


def _raw_root(root: Path) -> Path:
    """Write a user's KITTI raw root (a day with a drive, no xirvio mark)."""
    drive = root / '2011_09_26' / '2011_09_26_drive_0001_sync' / 'image_02' / 'data'
    drive.mkdir(parents=True)
    (drive / '0000000000.png').write_bytes(b'\x89PNG the user image')
    (root / '2011_09_26' / 'calib_cam_to_cam.txt').write_text('the user calib\n')
    return root


@pytest.mark.parametrize('make', [_kitti_root, _raw_root], ids=['odometry', 'raw'])
def test_synth_overwrite_never_replaces_a_kitti_root(xirvio, tmp_path, make):
    root = make(tmp_path / 'K')
    before = xirvio.tree(root)
    line = xirvio.fails(*SYNTH, root, '--overwrite', match='not a KITTI layout written by')
    assert MANIFEST in line and 'remove it' in line  # an older output: what to do
    assert xirvio.tree(root) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['K']


def test_synth_overwrite_replaces_its_own_output_only_while_it_holds_nothing_else(
    xirvio, tmp_path
):
    out = tmp_path / 'out'
    assert xirvio(*SYNTH, out)[0] == 0
    assert json.loads((out / MANIFEST).read_text())['tool'] == 'synth'
    assert xirvio(*SYNTH, out, '--overwrite')[0] == 0  # a re-run, as the demo does
    (out / 'sequences' / '00' / 'notes.txt').write_text('mine\n')
    xirvio.fails(*SYNTH, out, '--overwrite', match='it holds sequences/00/notes.txt')
    assert (out / 'sequences' / '00' / 'notes.txt').read_text() == 'mine\n'


def test_kitti2bag_overwrite_never_deletes_files_beside_a_metadata_yaml(
    xirvio, synth_odometry, tmp_path
):
    project = tmp_path / 'project'
    project.mkdir()
    (project / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    (project / 'thesis.tex').write_text('years of work\n')
    before = xirvio.tree(project)
    xirvio.fails('kitti2bag', synth_odometry, '-o', project, '--overwrite', '--quiet',
                 match='not a rosbag2 folder written by xirvio kitti2bag')  # fmt: skip
    assert xirvio.tree(project) == before


def test_one_tool_never_replaces_another_tools_output(xirvio, synth_odometry, tmp_path):
    out = tmp_path / 'out'
    assert xirvio(*SYNTH, out)[0] == 0
    before = xirvio.tree(out)
    xirvio.fails('kitti2bag', synth_odometry, '-o', out, '--overwrite', '--quiet',
                 match='marked as written by xirvio synth')  # fmt: skip
    assert xirvio.tree(out) == before


def test_replay_overwrite_never_replaces_a_kitti2bag_bag(xirvio, fault_bag, fault_model, tmp_path):
    converted = tmp_path / 'converted'
    shutil.copytree(fault_bag, converted)
    before = xirvio.tree(converted)
    replay = ['replay', fault_bag, '--model', fault_model, '--quiet', '--plots', tmp_path / 'p']
    xirvio.fails(*replay, '-o', converted, '--overwrite',
                 match='marked as written by xirvio kitti2bag')  # fmt: skip
    assert xirvio.tree(converted) == before
    mine = tmp_path / 'mine'
    assert xirvio(*replay, '-o', mine)[0] == 0
    assert xirvio(*replay, '-o', mine, '--overwrite', '--plots', tmp_path / 'q')[0] == 0


def test_export_and_calibrate_never_replace_another_torchscript_file(
    xirvio, fault_ckpt, fault_model, synth_odometry, tmp_path
):
    import torch

    other = tmp_path / 'other.ts'
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), str(other))
    before = other.read_bytes()
    xirvio.fails('export', fault_ckpt, '-o', other, '--overwrite',
                 match='not an exported xirvio model')  # fmt: skip
    calibrate = ['calibrate', fault_model, '--data', synth_odometry, '--seqs', '00', '--quiet']
    xirvio.fails(*calibrate, '-o', other, '--overwrite', match='not an exported xirvio model')
    assert other.read_bytes() == before
    mine = tmp_path / 'mine.ts'
    shutil.copy(fault_model, mine)  # an xirvio model file: its own mark is its xirvio.json
    assert xirvio('export', fault_ckpt, '-o', mine, '--overwrite')[0] == 0


EVAL = ['eval', '--seqs', '00', '--repeats', 1, '--quiet']


def _eval(fault_model, synth_odometry, flow_cache):
    return [*EVAL, '--model', fault_model, '--data', synth_odometry, '--cache', flow_cache]


def test_eval_never_writes_over_a_folder_it_did_not_write(
    xirvio, fault_model, synth_odometry, flow_cache, tmp_path
):
    method = tmp_path / 'my_method'
    (method / 'results').mkdir(parents=True)
    (method / 'results' / '00.txt').write_text('my results\n')
    (method / 'report.txt').write_text('my report\n')
    before = xirvio.tree(method)
    args = _eval(fault_model, synth_odometry, flow_cache)
    # not eval's: no flag would replace it, so none is offered
    xirvio.fails(*args, '--out', method, match='not an evaluation folder')
    xirvio.fails(*args, '--out', method, '--overwrite', match='not an evaluation folder')
    assert xirvio.tree(method) == before
    ours = tmp_path / 'ours'
    ours.mkdir()  # an empty folder holds nothing to lose
    assert xirvio(*args, '--out', ours)[0] == 0
    assert (ours / 'results' / '00.txt').is_file()
    xirvio.fails(*args, '--out', ours, match='pass --overwrite')
    assert xirvio(*args, '--out', ours, '--overwrite')[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ['my_method', 'ours']


def test_no_output_goes_inside_an_input(xirvio, fault_model, synth_odometry, flow_cache, tmp_path):
    data = tmp_path / 'D'
    shutil.copytree(synth_odometry, data)
    before = xirvio.tree(data)
    xirvio.fails('train', '--data', data, '--out', data / 'sequences' / 'run', '--batch', 2,
                 '--max-steps', 1, '--cache', flow_cache, '--quiet',
                 match='sits inside the input')  # fmt: skip
    xirvio.fails(*EVAL, '--model', fault_model, '--data', data, '--cache', flow_cache,
                 '--out', data / 'sequences' / '00', match='sits inside the input')  # fmt: skip
    xirvio.fails(*EVAL, '--model', fault_model, '--data', synth_odometry, '--cache', data,
                 '--out', data / 'ev', match='sits inside the input')  # fmt: skip
    assert xirvio.tree(data) == before


def test_replay_plots_never_go_into_its_output_bag(xirvio, fault_bag, fault_model, tmp_path):
    replay = ['replay', fault_bag, '--model', fault_model, '--quiet']
    out = tmp_path / 'OUT'
    xirvio.fails(*replay, '-o', out, '--plots', out, match='--out')
    xirvio.fails(*replay, '-o', out, '--plots', out / 'plots', match='contains --plots')
    xirvio.fails(*replay, '-o', out / 'bag', '--plots', out, match='sits inside --plots')
    assert list(tmp_path.iterdir()) == []


def test_replay_plots_folder_follows_the_ownership_rule(xirvio, fault_bag, fault_model, tmp_path):
    from xirvio_ros.bag.plots import write_plots
    from xirvio_ros.bag.replay import replay
    from xirvio_ros.core.errors import XirvioError

    summary = replay(fault_bag, fault_model, progress=False)
    mine = tmp_path / 'mine'
    mine.mkdir()
    (mine / 'replay_policy.png').write_bytes(b'an older replay plot')
    (mine / 'figure.png').write_bytes(b'the user plot')
    xirvio.fails('replay', fault_bag, '--model', fault_model, '--quiet', '--plots', mine,
                 '--overwrite', match='not a plots folder written by')  # fmt: skip
    with pytest.raises(XirvioError, match='not a plots folder written by'):
        write_plots(mine, summary, overwrite=True)
    assert xirvio.tree(mine) == {
        'figure.png': b'the user plot',
        'replay_policy.png': b'an older replay plot',
    }
    plots = tmp_path / 'plots'
    write_plots(plots, summary)
    assert {'replay_trajectory.png', 'replay_policy.png', MANIFEST} == {
        p.name for p in plots.iterdir()
    }
    # replay's own plots are regenerated every run: replaced without --overwrite, as before
    write_plots(plots, summary)
    write_plots(plots, summary, overwrite=True)
    (plots / MANIFEST).unlink()  # as an older replay left it: only its own two plots
    write_plots(plots, summary)
    (plots / 'notes.txt').write_text('mine')
    with pytest.raises(XirvioError, match='already exists and is not a plots folder'):
        write_plots(plots, summary)  # the user's file: never replaced, no flag offered
    assert (plots / 'notes.txt').read_text() == 'mine'


def test_train_stopped_before_its_first_step_leaves_nothing(
    xirvio, synth_odometry, flow_cache, tmp_path, monkeypatch
):
    from xirvio_ros.learning.train import trainer

    def stopped(*args, **kwargs):
        raise Terminated(signal.SIGTERM)

    run = tmp_path / 'run'
    train = ['train', '--data', synth_odometry, '--out', run, '--batch', 2, '--max-steps', 1,
             '--cache', flow_cache, '--quiet']  # fmt: skip
    for where in ('train_step', 'flow cache'):
        with monkeypatch.context() as patch:
            if where == 'train_step':
                patch.setattr(trainer.Trainer, 'train_step', stopped)
            else:
                patch.setattr(trainer, 'load_sequence', stopped)
            rc, _, err = xirvio(*train)
        assert rc == 128 + signal.SIGTERM and 'nothing half-written' in err, (where, err)
        assert list(tmp_path.iterdir()) == [], where


def test_a_new_run_needs_a_folder_of_its_own(xirvio, synth_odometry, flow_cache, tmp_path):
    from xirvio_ros.learning.train.config import TrainConfig
    from xirvio_ros.learning.train.loop import train

    project = tmp_path / 'project'
    project.mkdir()
    (project / 'thesis.tex').write_text('years of work\n')
    xirvio.fails('train', '--data', synth_odometry, '--out', project, '--batch', 2,
                 '--max-steps', 1, '--cache', flow_cache, '--quiet',
                 match='it holds thesis.tex')  # fmt: skip
    assert sorted(p.name for p in project.iterdir()) == ['thesis.tex']
    run = tmp_path / 'run'
    cfg = TrainConfig(data=[synth_odometry], out=run, batch=2, iterations=2, max_steps=1,
                      progress=False, cache_dir=flow_cache)  # fmt: skip
    train(cfg)
    assert json.loads((run / MANIFEST).read_text())['tool'] == 'train'
    (run / 'ckpt.pt').unlink()  # what the demo does before it trains again
    train(cfg)
    assert (run / 'log.csv').read_text().count('\n') == 2  # a new log: header and one step


def test_eval_stopped_after_a_sequence_leaves_nothing(
    xirvio, fault_model, synth_odometry, flow_cache, tmp_path
):
    # A real SIGTERM, sent once the run has written results/00.txt into its temporary folder.
    out = tmp_path / 'ev'
    written = threading.Event()

    def stop_after_the_first_sequence() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if any(tmp_path.glob('.ev.partial-*/ev/results/00.txt')):
                written.set()
                os.kill(os.getpid(), signal.SIGTERM)
                return
            time.sleep(0.002)

    watcher = threading.Thread(target=stop_after_the_first_sequence, daemon=True)
    watcher.start()
    rc, _, err = xirvio(*_eval(fault_model, synth_odometry, flow_cache), '--out', out)
    watcher.join(timeout=5)
    assert written.is_set(), 'the eval never wrote results/00.txt'
    assert rc == 128 + signal.SIGTERM, err
    assert list(tmp_path.iterdir()) == []


def test_a_link_planted_at_the_temporary_name_is_never_followed(tmp_path):
    from xirvio_ros.files.atomic import write_bytes_atomic

    victim = tmp_path / 'victim.txt'
    victim.write_text('precious')
    (tmp_path / '.model.ts.tmp').symlink_to(victim)  # the old, predictable temporary name
    write_bytes_atomic(tmp_path / 'model.ts', b'model bytes')
    assert victim.read_text() == 'precious'
    assert (tmp_path / 'model.ts').read_bytes() == b'model bytes'
    assert not (tmp_path / 'model.ts').is_symlink()
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ['.model.ts.tmp', 'model.ts', 'victim.txt']  # no temporary file left
