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

"""Where vio_node's default model is found."""

from pathlib import Path

import pytest
from xirvio_ros.errors import XirvioError
from xirvio_ros.shipped import default_model_path, model_dirs


ROOT = Path(__file__).resolve().parents[1]


def test_a_checkout_finds_its_models_folder(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)  # as with the pip wheels only
    assert model_dirs()[-1] == ROOT / 'models'
    assert default_model_path('README.md') == ROOT / 'models' / 'README.md'


def test_an_installed_share_folder_comes_first(monkeypatch, tmp_path: Path) -> None:
    share = tmp_path / 'share'
    (share / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (share / 'ament_index' / 'resource_index' / 'packages' / 'xirvio_ros').write_text('')
    (share / 'xirvio_ros' / 'models').mkdir(parents=True)
    (share / 'xirvio_ros' / 'models' / 'm.ts').write_bytes(b'x')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert default_model_path('m.ts') == share / 'xirvio_ros' / 'models' / 'm.ts'


def test_no_model_says_where_it_looked() -> None:
    with pytest.raises(XirvioError, match='model_path:=PATH') as err:
        default_model_path('none.ts')
    assert str(ROOT / 'models') in str(err.value)
