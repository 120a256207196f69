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
Helpers that more than one fault class uses: damaged bags and models, and how a run ends.

- :func:`rewrite_bag` copies a bag with a change to its messages; :func:`altered_model` saves
  a model file with other metadata (:func:`with_value` changes one key of it).
- :func:`run_replay` and :func:`replay_fails` run ``xirvio replay`` in this process (through
  the ``xirvio`` fixture); :func:`run_xirvio` runs ``xirvio`` in a child process, where a crash
  cannot take the tests down.
- :func:`eval_command` is the argument list of ``xirvio eval`` on a model.
"""

import json
from pathlib import Path
import subprocess
import sys

from rosbags.rosbag2 import StoragePlugin, Writer
import torch
from xirvio_ros.bag.reader import bag_topics, iter_raw
from xirvio_ros.messages import typestore as ts
from xirvio_ros.modelfile.load import METADATA_NAME, read_metadata


#: The folder of the ``xirvio`` executable of this Python.
BIN = Path(sys.executable).parent


# Bags --------------------------------------------------------------------------------------


def rewrite_bag(src: Path, dst: Path, change) -> Path:
    """
    Copy the bag ``src`` to ``dst`` with ``change(topic, index, raw) -> raw`` on every message.

    ``index`` counts the topic's messages from 0; ``change`` returns the CDR bytes to write.
    """
    have = bag_topics(src)
    counts: dict[str, int] = {}
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            t: writer.add_connection(
                t, i.msgtype, typestore=ts.TYPESTORE, offered_qos_profiles=i.qos
            )
            for t, i in have.items()
        }
        for topic, _, t_log, raw in iter_raw(src):
            index = counts.get(topic, 0)
            counts[topic] = index + 1
            writer.write(conns[topic], t_log, change(topic, index, raw))
    return dst


# Model files -------------------------------------------------------------------------------


def altered_model(src: Path, dst: Path, meta) -> Path:
    """Save the module of ``src`` to ``dst`` with ``meta`` as its metadata (any JSON value)."""
    module, _ = read_metadata(src)
    torch.jit.save(module, str(dst), _extra_files={METADATA_NAME: json.dumps(meta)})
    return dst


def with_value(meta: dict, key: str, value) -> dict:
    """Return ``meta`` with ``key`` (``a.b`` for nested) set to ``value`` (None: removed)."""
    out = json.loads(json.dumps(meta))
    *parents, last = key.split('.')
    inner = out
    for part in parents:
        inner = inner[part]
    if value is None:
        del inner[last]
    else:
        inner[last] = value
    return out


# Runs --------------------------------------------------------------------------------------


def run_replay(xirvio, bag: Path, model: Path, tmp_path: Path) -> tuple[int, str, str]:
    """Run ``xirvio replay`` of ``bag`` with ``model`` (output and plots under ``tmp_path``)."""
    return xirvio('replay', bag, '--model', model, '-o', tmp_path / 'out', '--quiet',
                  '--plots', tmp_path / 'plots')  # fmt: skip


def replay_fails(xirvio, bag, model, tmp_path, *parts: str) -> str:
    """Replay ``bag``; expect one error line (no warning) that holds each of ``parts``."""
    rc, _, err = run_replay(xirvio, bag, model, tmp_path)
    assert rc == 1, err
    line = err.strip()
    assert len(line.splitlines()) == 1, err  # one line: no numpy warning either
    assert 'internal error' not in line, line
    for part in parts:
        assert part in line, line
    return line


def run_xirvio(*args: object, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run ``xirvio ARGS`` in a child process (a crash there cannot take the tests down)."""
    cmd = [str(BIN / 'xirvio'), *(str(a) for a in args)]
    return subprocess.run(
        cmd, capture_output=True, text=True, errors='surrogateescape', timeout=timeout
    )


def eval_command(
    model: Path, data: Path, cache: Path, out: Path, *seqs: str
) -> tuple[object, ...]:
    """Return the arguments of ``xirvio eval`` of ``model`` on ``seqs`` of ``data``, one repeat."""
    return ('eval', '--model', model, '--data', data, '--out', out, '--repeats', 1, '--quiet',
            '--cache', cache, '--seqs', *seqs)  # fmt: skip
