"""The one error type the project's libraries raise.

Every message says what was wrong and how to fix the input; command-line tools catch
:class:`XirvioError`, print its message as one line and exit with status 1.
"""

from __future__ import annotations

from pathlib import Path


class XirvioError(Exception):
    """Bad input or configuration, with a message that says how to fix it."""


def at_line(path: str | Path, line_no: int, problem: str) -> XirvioError:
    """Build an error that names a file and a 1-based line number.

    Args:
        path: The file that holds the bad line.
        line_no: 1-based line number.
        problem: What was wrong and what was expected there.

    Returns:
        The error, ready to raise.
    """
    return XirvioError(f"{path}:{line_no}: {problem}")
