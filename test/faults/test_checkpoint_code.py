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

"""Fault class: code in a checkpoint. A crafted pickle is refused and none of it runs."""

from pathlib import Path
import pickle

import pytest
import torch


class _CreatesFile:
    """Unpickling this object would create the file ``path`` (as a crafted payload would)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (str(self.path), 'w'))


def _crafted(path: Path, marker: Path, legacy: bool) -> None:
    ckpt = {'format': 1, 'config': {}, 'train': {}, 'model': {}, 'state': {},
            'payload': _CreatesFile(marker)}  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    if legacy:
        with path.open('wb') as f:
            pickle.dump(ckpt, f)
    else:
        torch.save(ckpt, path)


@pytest.mark.parametrize('legacy', [False, True], ids=['zip', 'legacy-pickle'])
def test_crafted_checkpoint_is_refused_everywhere(
    xirvio, synth_odometry, flow_cache, tmp_path, legacy
):
    marker = tmp_path / 'created-by-the-checkpoint'
    run = tmp_path / 'run'
    ckpt = run / 'ckpt.pt'
    _crafted(ckpt, marker, legacy)
    uses = [
        ['train', '--data', synth_odometry, '--out', run, '--resume', '--batch', 2,
         '--max-steps', 1, '--cache', flow_cache, '--quiet'],
        ['export', ckpt, '-o', tmp_path / 'm.ts'],
        ['eval', '--model', ckpt, '--data', synth_odometry, '--seqs', '00', '--out',
         tmp_path / 'eval', '--cache', flow_cache, '--quiet'],
    ]  # fmt: skip
    for args in uses:
        xirvio.fails(*args, match='refused')
        assert not marker.exists(), f'{args[0]} ran code from the checkpoint'
    assert not (tmp_path / 'm.ts').exists()
