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


"""Outputs survive races: the final rename replaces only what was there, and the tool's own."""

from pathlib import Path
import threading

import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.atomic import path_identity, write_bytes_atomic
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.ownership import read_manifest


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith('.'))


def test_an_output_that_appears_during_the_run_is_kept_and_the_run_refuses(tmp_path):
    out = tmp_path / 'out'
    with pytest.raises(XirvioError, match='out appeared while this run wrote'):
        with atomic_dir(out, tool='synth') as work:
            (work / 'result.txt').write_text('ours')
            out.mkdir()  # a user, or another run, made it meanwhile
            (out / 'theirs.txt').write_text('theirs')
    assert sorted(p.name for p in out.iterdir()) == ['theirs.txt']
    assert _leftovers(tmp_path) == []


def test_two_runs_into_one_output_the_first_wins_the_other_refuses(tmp_path):
    out = tmp_path / 'out'
    with pytest.raises(XirvioError, match='appeared while this run wrote'):
        with atomic_dir(out, tool='synth') as slow:
            (slow / 'a.txt').write_text('slow')
            with atomic_dir(out, tool='synth') as fast:
                (fast / 'a.txt').write_text('fast')
    assert (out / 'a.txt').read_text() == 'fast' and read_manifest(out)['tool'] == 'synth'
    assert _leftovers(tmp_path) == []


def test_a_file_added_to_the_output_while_it_is_overwritten_is_not_deleted(tmp_path):
    out = tmp_path / 'out'
    with atomic_dir(out, tool='kitti2bag') as work:
        (work / 'bag.mcap').write_text('first')
    with pytest.raises(XirvioError, match='out changed while this run wrote: it is now not'):
        with atomic_dir(out, overwrite=True, tool='kitti2bag') as work:
            (work / 'bag.mcap').write_text('second')
            (out / 'notes.txt').write_text('the user wrote this meanwhile')
    assert (out / 'notes.txt').read_text() == 'the user wrote this meanwhile'
    assert (out / 'bag.mcap').read_text() == 'first'
    assert _leftovers(tmp_path) == []


def test_overwrite_refuses_an_output_replaced_by_another_during_the_run(tmp_path):
    out = tmp_path / 'out'
    with atomic_dir(out, tool='replay') as work:
        (work / 'x').write_text('1')
    with pytest.raises(XirvioError, match='out was replaced while this run wrote'):
        with atomic_dir(out, overwrite=True, tool='replay') as work:
            (work / 'x').write_text('2')
            with atomic_dir(out, overwrite=True, tool='replay') as other:
                (other / 'x').write_text('3')
    assert (out / 'x').read_text() == '3'


def test_a_file_output_is_not_replaced_by_a_later_rename(tmp_path):
    out = tmp_path / 'model.ts'
    began = path_identity(out)
    out.write_bytes(b'another run')
    with pytest.raises(XirvioError, match='model.ts appeared while this run wrote'):
        write_bytes_atomic(out, b'ours', began)
    assert out.read_bytes() == b'another run' and _leftovers(tmp_path) == []
    began = path_identity(out)
    out.unlink()
    out.write_bytes(b'replaced')
    with pytest.raises(XirvioError, match='model.ts was replaced while this run wrote'):
        write_bytes_atomic(out, b'ours', began)
    write_bytes_atomic(out, b'ours', path_identity(out))  # still the same file: replaced
    assert out.read_bytes() == b'ours'


def test_concurrent_writers_of_one_file_one_wins(tmp_path):
    out = tmp_path / 'model.ts'
    began = path_identity(out)
    results: list[str] = []
    gate = threading.Barrier(4)

    def write(data: bytes) -> None:
        gate.wait()
        try:
            write_bytes_atomic(out, data, began)
            results.append('wrote')
        except XirvioError:
            results.append('refused')

    threads = [threading.Thread(target=write, args=(bytes([i]) * 1000,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(results) == ['refused', 'refused', 'refused', 'wrote']
    assert len(set(out.read_bytes())) == 1  # one writer's bytes, never a mix
