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


"""The package's layers hold: every import edge, function-local ones included, follows LAYERS."""

import ast
from pathlib import Path

import pytest
import xirvio_ros
from xirvio_ros import LAYERS, ROS_LAYERS


PACKAGE = Path(xirvio_ros.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob('*.py'):
        name = '.'.join(path.relative_to(PACKAGE.parent).with_suffix('').parts)
        out[name.removesuffix('.__init__')] = path
    return out


MODULES = set(_modules())

#: ROS 2 Python packages (not wheels of this project): only the ros layer may import them.
ROS_PACKAGES = (
    'rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs', 'diagnostic_msgs',
    'rcl_interfaces', 'builtin_interfaces', 'rosgraph_msgs', 'tf2_ros', 'tf2_msgs',
)  # fmt: skip


def _imports(path: Path) -> set[str]:
    """Return every module name ``path`` imports anywhere (absolute names)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            raise AssertionError(f'{path}: relative import; write xirvio_ros.X (the layer check)')
        if isinstance(node, ast.ImportFrom) and node.module:
            subs = {f'{node.module}.{a.name}' for a in node.names}
            names |= subs
            if not subs <= MODULES:  # `from package import submodule` imports the submodule
                names.add(node.module)
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
    return names


def _graph() -> dict[str, set[str]]:
    """Return module -> the project modules it imports."""
    mods = _modules()
    return {
        name: {d for d in _imports(path) if d in mods and d != name} for name, path in mods.items()
    }


def _layer_of(module: str) -> str:
    """Return the layer of ``xirvio_ros.X[.Y]``: its folder ``X``."""
    parts = module.split('.')
    if len(parts) == 1:
        return 'core'  # the package's own __init__: the version and this table
    for layer, _ in LAYERS:
        if parts[1] == layer:
            return layer
    raise AssertionError(f'{module} is in no layer of xirvio_ros.LAYERS: add its folder to one')


def _folder_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """
    Return the edges between siblings of one parent that the module edges make.

    ``a.b.c -> a.d.e`` is the edge ``a.b -> a.d`` (siblings under ``a``); a package's own
    ``__init__`` (its public face, which names what its children hold) makes no edge to its
    children. So a circle through two folders of one parent is a circle here even when no two
    modules import each other.
    """
    packages = {m for m, path in _modules().items() if path.name == '__init__.py'}
    out: dict[str, set[str]] = {}
    for src, deps in graph.items():
        for dst in deps:
            a, b = src.split('.'), dst.split('.')
            common = 0
            while common < min(len(a), len(b)) and a[common] == b[common]:
                common += 1
            if common == len(a) and src in packages:
                continue  # a face naming its own children
            if (
                common == len(b)
                and dst in packages
                and dst != 'xirvio_ros'
                and a[-1] != '__main__'
            ):
                raise AssertionError(
                    f'{src} imports its own package face {dst}: import the module'
                )
            if common >= min(len(a), len(b)):
                continue
            out.setdefault('.'.join(a[: common + 1]), set()).add('.'.join(b[: common + 1]))
    return out


def _violations(graph: dict[str, set[str]]) -> list[str]:
    allowed = {layer: {layer, *below} for layer, below in LAYERS}
    bad = []
    for module, deps in sorted(graph.items()):
        own = _layer_of(module)
        for dep in sorted(deps):
            if _layer_of(dep) not in allowed[own]:
                bad.append(f'{module} ({own}) imports {dep} ({_layer_of(dep)})')
    return bad


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """Return one import circle of ``graph`` (empty when there is none)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(v: str) -> list[str]:
        state[v] = 1
        path.append(v)
        for w in sorted(graph.get(v, ())):
            if state.get(w) == 1:
                return path[path.index(w) :] + [w]  # noqa: E203
            if w not in state and (found := visit(w)):
                return found
        state[v] = 2
        path.pop()
        return []

    for v in sorted(graph):
        if v not in state and (found := visit(v)):
            return found
    return []


def test_layers_table_is_ordered():
    seen: set[str] = set()
    for layer, below in LAYERS:
        assert set(below) <= seen, f'{layer} may import a layer above it: {set(below) - seen}'
        seen.add(layer)


def test_every_import_follows_the_layers():
    assert _violations(_graph()) == []


def test_package_has_no_import_circle():
    assert _cycle(_graph()) == []


def test_no_circle_between_folders():
    assert _cycle(_folder_graph(_graph())) == []


def test_every_folder_is_a_layer_and_every_module_in_a_folder():
    top = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / '__init__.py').exists()}
    assert top == {layer for layer, _ in LAYERS}
    loose = {p.name for p in PACKAGE.glob('*.py')} - {'__init__.py'}
    assert loose == set(), f'modules loose in xirvio_ros/: {sorted(loose)}'


def test_rclpy_and_ros_messages_only_in_the_ros_layer():
    ros = {
        name: sorted({i.split('.')[0] for i in _imports(path)} & set(ROS_PACKAGES))
        for name, path in _modules().items()
    }
    ros = {name: pkgs for name, pkgs in ros.items() if pkgs}
    assert 'rclpy' in ros['xirvio_ros.ros.node']  # the check sees what the node imports
    assert {m: p for m, p in ros.items() if _layer_of(m) not in ROS_LAYERS} == {}


def test_the_checks_find_a_circle_and_a_bad_edge():
    assert _cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert _cycle({'a': {'b'}, 'b': set()}) == []
    edge = {'xirvio_ros.runtime.engine': {'xirvio_ros.model.xirvio'}}
    assert _violations(edge) == [
        'xirvio_ros.runtime.engine (runtime) imports xirvio_ros.model.xirvio (model)'
    ]
    with pytest.raises(AssertionError, match='in no layer'):
        _layer_of('xirvio_ros.nowhere')
    folders = {
        'xirvio_ros.learning.evaluate': {'xirvio_ros.learning.train.trainer'},
        'xirvio_ros.learning.train.loop': {'xirvio_ros.learning.evaluate'},
    }
    assert _cycle(_graph() | folders) == []  # no two modules import each other
    assert _cycle(_folder_graph(folders)) == [
        'xirvio_ros.learning.evaluate',
        'xirvio_ros.learning.train',
        'xirvio_ros.learning.evaluate',
    ]
