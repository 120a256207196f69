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

"""``xirvio calibrate``, and ``xirvio eval`` of the calibrated file (its consistency lines)."""

from pathlib import Path

import pytest
from xirvio_ros.app.cli import main
from xirvio_ros.modelfile.load import read_metadata


def test_calibrate_then_eval_reports_the_consistency(
    tiny_model, calibrated_model, tmp_path, capsys
) -> None:
    drive = calibrated_model.parent / 'odo'  # the fixture's 40-frame drive
    out = tmp_path / 'cal.ts'
    args = ['calibrate', str(tiny_model), '--data', str(drive), '--seqs', '00', '--quiet']
    assert main([*args, '--fraction', '1', '-o', str(out)]) == 0
    assert 'uncertainty fitted on 39 held-out steps of 1 sequences' in capsys.readouterr().out
    fitted = read_metadata(out)[1]['uncertainty']
    assert fitted == read_metadata(calibrated_model)[1]['uncertainty']
    assert main([*args, '--fraction', '1', '-o', str(out)]) == 1  # exists, no --overwrite
    assert 'exists' in capsys.readouterr().err
    # the default last 10 % of 39 steps is too little to fit: one line, nothing written
    assert main([*args, '-o', str(tmp_path / 'few.ts')]) == 1
    err = capsys.readouterr().err
    assert 'at least 20' in err and 'Traceback' not in err
    assert not (tmp_path / 'few.ts').exists()
    ev = ['eval', '--model', str(out), '--data', str(drive), '--seqs', '00', '--repeats', '1']
    assert main([*ev, '--out', str(tmp_path / 'ev'), '--quiet']) == 0
    text = capsys.readouterr().out
    assert 'covariance consistency' in text
    assert '00     position: NEES mean' in text and '00     step: NEES mean' in text


@pytest.mark.parametrize('fraction', ['0', '1.5', 'half'])
def test_bad_fraction_is_a_usage_error(tiny_model, tmp_path: Path, fraction: str, capsys) -> None:
    rc = main(['calibrate', str(tiny_model), '--data', str(tmp_path), '--seqs', '00',
               '--fraction', fraction, '-o', str(tmp_path / 'x.ts')])  # fmt: skip
    assert rc == 1  # the usage error, one line (as every error of xirvio)
    assert 'argument --fraction' in capsys.readouterr().err
