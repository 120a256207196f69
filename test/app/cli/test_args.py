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

"""Option ranges and the one error path of the command line."""

import argparse
import io

import pytest
from xirvio_ros.app.cli.args import run_command, subcommand_options, TRACEBACK_ENV
from xirvio_ros.core.errors import XirvioError


def _args(func):
    return argparse.Namespace(command='synth', func=func)


def _raise(exc):
    def func(args):
        raise exc

    return func


@pytest.mark.parametrize(
    ('exc', 'message'),
    [
        (PermissionError(13, 'Permission denied', '/x/y'), '/x/y: Permission denied'),
        (OSError(28, 'No space left on device'), 'No space left on device'),
        (
            XirvioError('bad.txt line 3: expected 12 numbers\nsecond line'),
            'bad.txt line 3: expected 12 numbers',
        ),
    ],
)
def test_every_error_is_one_line_and_exit_1(capsys, exc, message):
    assert run_command(_args(_raise(exc))) == 1
    assert capsys.readouterr().err == f'xirvio synth: error: {message}\n'


def test_an_internal_error_is_one_line_that_says_how_to_see_more(capsys):
    assert run_command(_args(_raise(KeyError('k')))) == 1
    err = capsys.readouterr().err
    assert err.startswith("xirvio synth: error: internal error KeyError: 'k' (please report it")
    assert f'{TRACEBACK_ENV}=1' in err and err.count('\n') == 1


def test_an_internal_error_shows_its_traceback_on_request(monkeypatch):
    monkeypatch.setenv(TRACEBACK_ENV, '1')
    with pytest.raises(KeyError):
        run_command(_args(_raise(KeyError('k'))))


def test_a_closed_pipe_ends_quietly(capsys, monkeypatch):
    monkeypatch.setattr('sys.stdout', io.StringIO())  # no descriptor: the test's stdout stays
    assert run_command(_args(_raise(BrokenPipeError(32, 'Broken pipe')))) == 141
    assert capsys.readouterr().err == ''


def test_subcommand_options_lists_every_option_of_every_subcommand():
    parser = argparse.ArgumentParser(prog='tool')
    parser.add_argument('--top')  # the parser's own: not a subcommand's
    sub = parser.add_subparsers(dest='command')
    one = sub.add_parser('one')
    one.add_argument('source')
    one.add_argument('-n', '--count', type=int)
    sub.add_parser('two')
    listed = [(name, strings, action.dest) for name, strings, action in subcommand_options(parser)]
    assert listed == [
        ('one', ('-h', '--help'), 'help'),
        ('one', (), 'source'),
        ('one', ('-n', '--count'), 'count'),
        ('two', ('-h', '--help'), 'help'),
    ]
