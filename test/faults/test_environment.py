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
Fault class: the environment (issue 34, item 7). What a shell, a container or cron gives.

``xirvio replay`` in a child process with ``HOME`` unset, ``TMPDIR`` a file, ``XIRVIO_CACHE``
naming a file (the native kernel cannot be built: TorchScript runs G_T's iterations), and a
non-UTF-8 locale (``LC_ALL=C`` without Python's UTF-8 mode) with a non-ASCII output name: each
exits 0 with its summary, or 1 with one line, never a traceback.
"""

import os
from pathlib import Path
import subprocess

from faultkit import BIN
import pytest


pytestmark = pytest.mark.slow

#: A C locale that Python does not turn into UTF-8 (PEP 538 and 540 off).
C_LOCALE = {'LC_ALL': 'C', 'LANG': 'C', 'PYTHONUTF8': '0', 'PYTHONCOERCECLOCALE': '0'}


def _replay(bag: Path, model: Path, out: Path, env: dict[str, str | None]):
    full = dict(os.environ)
    for key, value in env.items():
        if value is None:
            full.pop(key, None)
        else:
            full[key] = value
    cmd = [str(BIN / 'xirvio'), 'replay', str(bag), '--model', str(model), '-o', str(out),
           '--plots', str(out.parent / 'plots'), '--quiet']  # fmt: skip
    return subprocess.run(cmd, capture_output=True, timeout=120, env=full)


def _ok(done) -> str:
    out = done.stdout.decode('utf-8', 'replace')
    err = done.stderr.decode('utf-8', 'replace')
    assert done.returncode == 0, err
    assert 'Traceback' not in err, err
    assert ' estimates' in out, out
    return out


def test_home_unset_tmpdir_a_file_a_c_locale_and_a_non_ascii_output_name(
    synth_bag, tiny_model, tmp_path
):
    # One child for three faults of separate paths (the cache folder, temporary files, the
    # encoding of file names): any one of them failing fails the run.
    tmp = tmp_path / 'tmp'
    tmp.write_text('x')
    env = {'HOME': None, 'XDG_CACHE_HOME': None, 'TMPDIR': str(tmp), **C_LOCALE}
    out = tmp_path / 'résultat'
    _ok(_replay(synth_bag, tiny_model, out, env))
    assert (out / 'metadata.yaml').is_file()


def test_xirvio_cache_naming_a_file_falls_back_to_torchscript(synth_bag, tiny_model, tmp_path):
    cache = tmp_path / 'cache'
    cache.write_text('not a folder')
    out = _ok(_replay(synth_bag, tiny_model, tmp_path / 'o', {'XIRVIO_CACHE': str(cache)}))
    assert 'torchscript' in out.lower() or 'TorchScript' in out, out
    assert cache.read_text() == 'not a folder'


def test_a_c_locale_and_a_missing_non_ascii_bag_is_one_line(tiny_model, tmp_path):
    done = _replay(tmp_path / 'sac_à_dos', tiny_model, tmp_path / 'o', C_LOCALE)
    err = done.stderr.decode('utf-8', 'replace').strip()
    assert done.returncode == 1, err
    assert len(err.splitlines()) == 1 and 'Traceback' not in err, err
    assert 'sac_' in err, err
