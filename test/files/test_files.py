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

"""Atomic outputs, input checks, signals as interrupts, locks."""

import os
import signal

import pytest
from xirvio_ros.app.signals import signals_interrupt, Terminated
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.files.atomic import write_bytes_atomic
from xirvio_ros.files.checks import check_not_input
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.lock import run_lock
from xirvio_ros.files.text import read_text


def test_sigterm_in_the_block_is_an_interrupt_and_the_handler_comes_back():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated) as stop, signals_interrupt():
        os.kill(os.getpid(), signal.SIGTERM)
    assert stop.value.signum == signal.SIGTERM and isinstance(stop.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGTERM) is before


def test_an_ignored_sighup_stays_ignored():
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        with signals_interrupt():
            os.kill(os.getpid(), signal.SIGHUP)  # nohup: nothing happens
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, previous)


def test_atomic_dir_leaves_nothing_on_sigterm(tmp_path):
    """A command turns SIGTERM into an exception (app.signals); the folder is then not left."""
    with pytest.raises(Terminated), signals_interrupt(), atomic_dir(tmp_path / 'out') as work:
        (work / 'half.txt').write_text('half')
        os.kill(os.getpid(), signal.SIGTERM)
    assert list(tmp_path.iterdir()) == []


def test_a_link_to_an_input_is_the_input(tmp_path):
    (tmp_path / 'data').mkdir()
    (tmp_path / 'link').symlink_to(tmp_path / 'data')
    with pytest.raises(XirvioError, match='is the input'):
        check_not_input(tmp_path / 'link', [tmp_path / 'data'])
    check_not_input(tmp_path / 'other', [tmp_path / 'data'])


def test_write_bytes_atomic_leaves_no_temporary_file(tmp_path):
    write_bytes_atomic(tmp_path / 'a.bin', b'one')
    (tmp_path / 'b.bin').mkdir()
    with pytest.raises(XirvioError, match='b.bin: not written'):
        write_bytes_atomic(tmp_path / 'b.bin', b'two')  # a folder is in the way
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a.bin', 'b.bin']
    assert (tmp_path / 'a.bin').read_bytes() == b'one'


def test_binary_text_input_is_named(tmp_path):
    (tmp_path / 'times.txt').write_bytes(b'0.0\n\xff\xfe\n')
    with pytest.raises(XirvioError, match='times.txt: not a text file'):
        read_text(tmp_path / 'times.txt')


def test_run_lock_admits_one_run(tmp_path):
    with run_lock(tmp_path / 'run'):
        with pytest.raises(XirvioError, match='in use by another run'), run_lock(tmp_path / 'run'):
            pass
    with run_lock(tmp_path / 'run'):
        pass
    assert list(tmp_path.iterdir()) == []  # nothing is written near the run
