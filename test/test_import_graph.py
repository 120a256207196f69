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


"""The package's import graph: no circles below the entry points, lazy imports included."""

import ast
from pathlib import Path


PACKAGE = Path(__file__).resolve().parents[1] / 'xirvio_ros'
#: The ROS entry points (the node and its launcher) sit above everything; the rest is library.
ENTRY_POINTS = {'xirvio_ros.node', 'xirvio_ros.vio_node', 'xirvio_ros.cli'}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob('*.py'):
        name = '.'.join(path.relative_to(PACKAGE.parent).with_suffix('').parts)
        out[name.removesuffix('.__init__')] = path
    return out


def _graph() -> dict[str, set[str]]:
    """Return module -> the project modules it imports anywhere (function bodies too)."""
    mods = _modules()
    graph = {}
    for name, path in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or '').startswith('xirvio_ros'):
                for alias in node.names:
                    full = f'{node.module}.{alias.name}'
                    deps.add(full if full in mods else node.module)
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith('xirvio_ros')}
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """Return one import circle of ``graph`` (empty when there is none)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(v: str) -> list[str]:
        state[v] = 1
        path.append(v)
        for w in sorted(graph[v]):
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


def test_library_has_no_import_circle():
    graph = _graph()
    library = {k: v - ENTRY_POINTS for k, v in graph.items() if k not in ENTRY_POINTS}
    assert _cycle(library) == []


def test_export_runtime_and_training_have_their_lower_homes():
    graph = _graph()
    assert 'xirvio_ros.device' in graph['xirvio_ros.runtime.engine']
    assert not {m for m in graph['xirvio_ros.export'] if m.startswith('xirvio_ros.train')}
    assert not {m for m in graph['xirvio_ros.train.loop'] if m.startswith('xirvio_ros.runtime')}


def test_the_check_finds_a_circle():
    assert _cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert _cycle({'a': {'b'}, 'b': set()}) == []
