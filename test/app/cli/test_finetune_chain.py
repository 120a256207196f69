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

"""A user's whole chain, through the command: bag, training data, fine-tune, export, replay."""

from xirvio_ros.app.cli import main
from xirvio_ros.modelfile.load import read_metadata


def test_a_recording_becomes_a_fine_tuned_model_that_replays(
    synth_bag, tiny_model, tmp_path, capsys
):
    data, run, model = tmp_path / 'data', tmp_path / 'run', tmp_path / 'mine.ts'
    assert main(['bag2kitti', str(synth_bag), '-o', str(data), '--model', str(tiny_model),
                 '--quiet']) == 0  # fmt: skip
    assert sorted(p.name for p in (data / 'sequences').iterdir()) == ['00']
    args = ['train', '--recipe', 'finetune', '--init', str(tiny_model), '--data', str(data),
            '--out', str(run), '--max-steps', '2', '--batch', '2', '--critic-stage', '2',
            '--cache', str(tmp_path / 'flows'), '--quiet']  # fmt: skip
    assert main(args) == 0
    assert main(['export', str(run / 'ckpt.pt'), '-o', str(model)]) == 0
    _, meta = read_metadata(model)
    _, base = read_metadata(tiny_model)
    assert meta['config'] == base['config']  # the model's own settings, fine-tuned
    assert meta['training']['steps'] == 2
    capsys.readouterr()
    assert main(['replay', str(synth_bag), '--model', str(model), '--quiet']) == 0  # 0: estimates
    first = capsys.readouterr().out.splitlines()[0]
    assert 'estimates' in first and ': 0 estimates' not in first
