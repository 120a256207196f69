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
The one error type the project's libraries raise.

Every message says what was wrong and how to fix the input; command-line tools catch
:class:`XirvioError`, print its message as one line and exit with status 1.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


class XirvioError(Exception):
    """Bad input or configuration, with a message that says how to fix it."""


def at_line(path: str | Path, line_no: int, problem: str) -> XirvioError:
    """
    Build an error that names a file and a 1-based line number.

    Parameters
    ----------
    path
        The file that holds the bad line.
    line_no
        1-based line number.
    problem
        What was wrong and what was expected there.

    Returns
    -------
        The error, ready to raise.

    """
    return XirvioError(f'{path}:{line_no}: {problem}')


#: How many names a message lists before it says how many more there are.
LISTED = 8


def listed(names: Iterable[object], limit: int = LISTED) -> str:
    """Return ``a, b, c and 17 more``: names for a one-line message, at most ``limit`` of them."""
    items = [str(n) for n in names]
    if len(items) <= limit:
        return ', '.join(items)
    return f'{", ".join(items[:limit])} and {len(items) - limit} more'
