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
Fixtures of the fault-injection suite: a tiny checkpoint, its exported model, a bag, a raw day.

Every input is made here, small: the shared 12-frame synthetic sequence, one training step of
XIRVIO-tiny, and a 4-frame synthetic raw drive per test that damages it.
"""

from pathlib import Path
import shutil

import pytest
from xirvio_ros.app.cli import main


@pytest.fixture(scope='session')
def flow_cache(tmp_path_factory) -> Path:
    """Return a flow cache folder shared by the suite."""
    return tmp_path_factory.mktemp('faults_cache')


@pytest.fixture(scope='session')
def fault_ckpt(synth_odometry, flow_cache, tmp_path_factory) -> Path:
    """Return the ``ckpt.pt`` of one training step of XIRVIO-tiny on the synthetic sequence."""
    from xirvio_ros.learning.train.config import TrainConfig
    from xirvio_ros.learning.train.loop import train

    run = tmp_path_factory.mktemp('faults_run') / 'run'
    cfg = TrainConfig(data=[synth_odometry], out=run, batch=2, iterations=2, max_steps=1,
                      progress=False, cache_dir=flow_cache)  # fmt: skip
    train(cfg)
    return run / 'ckpt.pt'


@pytest.fixture(scope='session')
def fault_model(fault_ckpt, tmp_path_factory) -> Path:
    """Return ``fault_ckpt`` exported to TorchScript."""
    from xirvio_ros.learning.export import export_checkpoint

    path = tmp_path_factory.mktemp('faults_model') / 'tiny.ts'
    export_checkpoint(fault_ckpt, path)
    return path


@pytest.fixture(scope='session')
def fault_bag(synth_bag) -> Path:
    """Return the synthetic sequence as a bag (the shared ``synth_bag``)."""
    return synth_bag


@pytest.fixture(scope='session')
def small_raw_day(tmp_path_factory) -> Path:
    """Return a 4-frame synthetic raw day (32x64); copy it before damaging it."""
    from xirvio_ros.synth.sequence import SynthConfig, synthesize

    out = tmp_path_factory.mktemp('faults_raw') / 'raw'
    synthesize(SynthConfig(frames=4, height=32, width=64, layout='raw'), out, progress=False)
    return out / '2011_09_26'


@pytest.fixture
def raw_drive_copy(small_raw_day, tmp_path) -> Path:
    """Return a writable copy of ``small_raw_day``; returns its ``_sync`` drive folder."""
    day = tmp_path / 'src' / small_raw_day.name
    shutil.copytree(small_raw_day, day)
    return day / '2011_09_26_drive_0001_sync'


class Cli:
    """Run ``xirvio`` in this process and check how it ended."""

    def __init__(self, capsys: pytest.CaptureFixture[str]) -> None:
        self.capsys = capsys

    def __call__(self, *args: object) -> tuple[int, str, str]:
        """Return the exit status, stdout and stderr of ``xirvio ARGS``."""
        rc = main([str(a) for a in args])
        cap = self.capsys.readouterr()
        return rc, cap.out, cap.err

    def fails(self, *args: object, match: str = '') -> str:
        """Run, expect exit 1 with one line on stderr containing ``match``; return the line."""
        rc, _, err = self(*args)
        assert rc == 1, (rc, err)
        assert len(err.strip().splitlines()) == 1, err
        assert 'Traceback' not in err, err
        assert match in err, err
        return err.strip()

    @staticmethod
    def tree(root: Path) -> dict[str, bytes]:
        """Return every file under ``root`` with its content (to show that nothing changed)."""
        files = sorted(p for p in root.rglob('*') if p.is_file())
        return {str(p.relative_to(root)): p.read_bytes() for p in files}


@pytest.fixture
def xirvio(capsys) -> Cli:
    """Return a runner of ``xirvio`` subcommands (see :class:`Cli`)."""
    return Cli(capsys)
