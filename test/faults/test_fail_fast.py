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

"""Fault class: inconsistent. The output is checked before any work; export needs --overwrite."""


def test_replay_existing_output_fails_before_reading_anything(xirvio, tmp_path):
    (tmp_path / 'out').mkdir()
    # Neither the bag nor the model exists: the existing output is what must be reported.
    xirvio.fails('replay', tmp_path / 'no-bag', '--model', tmp_path / 'no.ts', '-o',
                 tmp_path / 'out', '--quiet', match='already exists')  # fmt: skip


def test_kitti2bag_existing_output_fails_before_reading_the_source(xirvio, tmp_path):
    (tmp_path / 'bag').mkdir()
    xirvio.fails('kitti2bag', tmp_path / 'no-source', '-o', tmp_path / 'bag', '--quiet',
                 match='already exists')  # fmt: skip


def test_synth_existing_output_fails_before_reading_the_trajectory(xirvio, tmp_path):
    (tmp_path / 'seq').mkdir()
    xirvio.fails('synth', '--trajectory', tmp_path / 'no-poses.txt', '--out', tmp_path / 'seq',
                 '--quiet', match='already exists')  # fmt: skip


def test_export_follows_the_overwrite_rule(xirvio, fault_ckpt, fault_model, tmp_path):
    out = tmp_path / 'm.ts'
    out.write_bytes(fault_model.read_bytes())
    before = out.stat()
    xirvio.fails('export', fault_ckpt, '-o', out, match='pass --overwrite')
    after = out.stat()  # export reads the file to name it, so only its access time may move
    assert (after.st_ino, after.st_size, after.st_mtime_ns) == (
        before.st_ino,
        before.st_size,
        before.st_mtime_ns,
    )
    assert out.read_bytes() == fault_model.read_bytes()
    rc, printed, _ = xirvio('export', fault_ckpt, '-o', out, '--overwrite')
    assert rc == 0 and 'wrote' in printed and out.stat().st_ino != before.st_ino  # replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ['m.ts']  # no .m.ts.tmp left
    notes = tmp_path / 'notes.ts'
    notes.write_text('not a model\n')
    xirvio.fails('export', fault_ckpt, '-o', notes, '--overwrite', match='not an exported')
    assert notes.read_text() == 'not a model\n'


def test_second_train_on_the_same_folder_fails_at_once(xirvio, synth_odometry, tmp_path):
    from xirvio_ros.files.lock import run_lock

    run = tmp_path / 'run'
    with run_lock(run):  # as a first `xirvio train --out run` holds it
        xirvio.fails('train', '--data', synth_odometry, '--out', run, '--quiet',
                     match='in use by another run')  # fmt: skip
    assert not run.exists() and list(tmp_path.iterdir()) == []
