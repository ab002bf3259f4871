"""Errors raised by the data layer."""

from __future__ import annotations

__all__ = ["DataError"]


class DataError(ValueError):
    """Bad or inconsistent input data (file, manifest, column, value).

    The message is a single line naming the file and the problem, so the command-line
    interface can print it as is (exit code 2) without a traceback.
    """
