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

import numpy as np
import pytest
from xirvio_ros.core.errors import XirvioError
from xirvio_ros.synth.degrade import (
    CAMERA_KINDS,
    Degradation,
    degrade_image,
    degrade_imu,
    degraded_frames,
    parse_degradation,
    random_degradations,
    read_sidecar,
    write_sidecar,
)


@pytest.fixture
def image():
    return np.random.default_rng(0).integers(0, 255, size=(32, 48, 3), dtype=np.uint8)


def test_parse():
    assert parse_degradation('blur:5-9:0.5') == Degradation('blur', 5, 9, 0.5)
    assert parse_degradation('dark:1-2').strength == 1.0
    for bad in ('glare:1-2', 'dark:5', 'dark:5-2', 'dark:1-2:3', 'dark:a-b'):
        with pytest.raises(XirvioError, match='degradation|range|strength'):
            parse_degradation(bad)


@pytest.mark.parametrize('kind', CAMERA_KINDS)
def test_camera_kinds_change_only_their_frames(kind, image):
    degs = [Degradation(kind, 3, 4)]
    last = np.full_like(image, 7)
    assert degrade_image(degs, 2, image, last, 0) is image
    out = degrade_image(degs, 3, image, last, 0)
    assert out.shape == image.shape and not np.array_equal(out, image)
    if kind == 'blackout':
        assert out.max() == 0
    if kind == 'frozen':
        assert np.array_equal(out, last)
    if kind == 'dark':
        assert out.mean() < image.mean() * 0.3


def test_imu_spikes_and_dropouts():
    imu = np.zeros((101, 6))
    out, keep = degrade_imu(
        [Degradation('imu_spike', 2, 3), Degradation('imu_dropout', 6, 7)], imu, 0
    )
    assert np.count_nonzero(np.abs(out).max(axis=1) > 1.0) == 2  # samples 20 and 30
    assert np.array_equal(np.nonzero(~keep)[0], np.arange(60, 71))


def test_imu_degradations_at_30_hz_take_the_samples_nearest_the_frames():
    imu = np.zeros((101, 6))
    degs = [Degradation('imu_spike', 2, 4), Degradation('imu_dropout', 6, 9)]
    out, keep = degrade_imu(degs, imu, 0, samples_per_frame=10 / 3)
    # Frames 2..4 at 66.7, 100 and 133.3 ms: samples 7, 10 and 13, one spike each.
    assert np.nonzero(np.abs(out).max(axis=1) > 1.0)[0].tolist() == [7, 10, 13]
    assert np.array_equal(np.nonzero(~keep)[0], np.arange(20, 31))  # frames 6..9: 200..300 ms


def test_sidecar_round_trip(tmp_path):
    degs = random_degradations(np.random.default_rng(1), 100, 6)
    assert len(degs) == 6 and all(0 < d.start_frame <= d.end_frame < 100 for d in degs)
    write_sidecar(tmp_path / 'd.json', degs, 100)
    back, frames = read_sidecar(tmp_path / 'd.json')
    assert back == degs and frames == 100
    mask = degraded_frames(back, 100, 'camera')
    assert mask.sum() == len(
        {f for d in degs if d.modality == 'camera' for f in range(d.start_frame, d.end_frame + 1)}
    )
    (tmp_path / 'bad.json').write_text('{"frames": 3}')
    with pytest.raises(XirvioError, match='not a valid degradations sidecar'):
        read_sidecar(tmp_path / 'bad.json')
