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


"""Each subpackage names its public API in __all__, and tests and experiments use only it."""

import ast
import importlib
from pathlib import Path
import pkgutil

import pytest
import xirvio_ros


ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(xirvio_ros.__file__).resolve().parent


def _packages() -> list[str]:
    found = pkgutil.walk_packages(xirvio_ros.__path__, 'xirvio_ros.')
    return ['xirvio_ros'] + sorted(m.name for m in found if m.ispkg)


def _is_module(name: str) -> bool:
    parts = name.split('.')
    path = PACKAGE.parent.joinpath(*parts)
    return path.with_suffix('.py').exists() or (path / '__init__.py').exists()


def _face_of(module: str) -> str:
    """Return the package whose __all__ names what ``module`` holds (itself for a package)."""
    parts = module.split('.')
    if (PACKAGE.parent.joinpath(*parts) / '__init__.py').exists():
        return module
    return '.'.join(parts[:-1])


def _private_uses(path: Path) -> list[str]:
    """Return every name imported from xirvio_ros that its package does not make public."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom) or not (node.module or '').startswith(
            'xirvio_ros'
        ):
            continue
        public = set(importlib.import_module(_face_of(node.module)).__all__)
        for alias in node.names:
            if alias.name in public or _is_module(f'{node.module}.{alias.name}'):
                continue
            bad.append(f'{path.relative_to(ROOT)}:{node.lineno}: {node.module}.{alias.name}')
    return bad


@pytest.mark.parametrize('package', _packages())
def test_every_package_names_its_api_and_every_name_resolves(package):
    module = importlib.import_module(package)
    assert module.__all__, f'{package}/__init__.py has no __all__'
    assert [n for n in module.__all__ if not hasattr(module, n)] == []
    assert [n for n in module.__all__ if n.startswith('_') and n != '__version__'] == []


def test_tests_and_experiments_import_only_public_names():
    files = sorted((ROOT / 'test').rglob('*.py')) + sorted((ROOT / 'experiments').rglob('*.py'))
    bad = [line for path in files for line in _private_uses(path)]
    assert bad == [], 'import only what a package lists in __all__:\n' + '\n'.join(bad)


def test_the_check_finds_a_private_name(tmp_path):
    probe = ROOT / 'test' / '_probe_private_import.py'
    probe.write_text(
        'from xirvio_ros.core.geometry import se3_exp, _left_jacobian\n'
        'from xirvio_ros.core import geometry\n'
    )
    try:
        assert _private_uses(probe) == [
            'test/_probe_private_import.py:1: xirvio_ros.core.geometry._left_jacobian'
        ]
    finally:
        probe.unlink()
