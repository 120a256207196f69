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
``xirvio replay --plots DIR``: the replay's plots folder, whole or not at all.

The folder is marked as replay's, so that a later run replaces it and nothing else
(:func:`check_plots`); the figures are :func:`xirvio_ros.files.plots.plot_replay`'s.
"""

from __future__ import annotations

from pathlib import Path

from xirvio_ros.bag.summary import ReplaySummary
from xirvio_ros.files.checks import check_output
from xirvio_ros.files.folders import atomic_dir
from xirvio_ros.files.ownership import owned_by


PLOTS_TOOL = 'replay --plots'


def check_plots(
    plots: str | Path, overwrite: bool = False, inputs: tuple[str | Path, ...] | list = ()
) -> None:
    """
    Check the ``--plots`` folder before any work: the ownership rule of every output folder.

    An empty or missing folder is fine, and so is an earlier replay's plots folder (the plots
    are regenerated every run: it is replaced without ``overwrite``, as before); any other
    folder is refused, with ``overwrite`` too.

    Raises
    ------
    XirvioError
        As :func:`xirvio_ros.files.checks.check_output`.

    """
    overwrite = overwrite or _is_earlier_plots(Path(plots))
    check_output(plots, overwrite, inputs, replaceable=_earlier_plots, empty_ok=True)


def _is_earlier_plots(path: Path) -> bool:
    return path.is_dir() and _earlier_plots(path) is None


#: What replay writes into its plots folder (a folder of only these, unmarked, is an older
#: replay's: its names are the mark).
PLOT_NAMES = frozenset({'replay_trajectory.png', 'replay_policy.png'})


def _earlier_plots(path: Path) -> str | None:
    """Return why ``--overwrite`` may not replace the plots folder ``path`` (None: it may)."""
    reason = owned_by(PLOTS_TOOL, 'a plots folder')(path)
    if reason is not None and path.is_dir():
        names = {p.name for p in path.iterdir()}
        if names <= PLOT_NAMES and all((path / n).is_file() for n in names):
            return None
    return reason


def write_plots(
    plots: str | Path,
    summary: ReplaySummary,
    overwrite: bool = False,
    inputs: tuple[str | Path, ...] | list = (),
) -> Path:
    """
    Write the plots of ``summary`` into the folder ``plots``, whole or not at all; return it.

    The folder is built under a temporary name and marked as replay's, so that a later run
    replaces it (and only it: :func:`check_plots`).
    """
    from xirvio_ros.files.plots import plot_replay

    overwrite = overwrite or _is_earlier_plots(Path(plots))
    with atomic_dir(
        plots, overwrite, inputs=inputs, replaceable=_earlier_plots, tool=PLOTS_TOOL,
        empty_ok=True,
    ) as work:  # fmt: skip
        plot_replay(work, summary)
    return Path(plots)
