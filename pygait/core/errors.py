"""The errors pygait raises for bad input, one class per kind of input.

Each message is a single line naming the input and the problem, so that the command line
can print it as is (exit code 2) without a traceback.
"""

from __future__ import annotations

__all__ = ["InputError", "DataError", "SubjectError", "ParameterError", "ResultError",
           "INPUT_ERRORS"]


class InputError(ValueError):
    """A bad argument or setting (a value out of range, an unknown name, a malformed
    specification)."""


class DataError(ValueError):
    """Bad or inconsistent input data (file, manifest, column, value)."""


class SubjectError(ValueError):
    """An impossible or inconsistent subject description."""


class ParameterError(ValueError):
    """Invalid plant parameters."""


class ResultError(ValueError):
    """A result file that is missing, unreadable or not a pygait walk result."""


#: The errors that mean bad input (``pygait`` exit code 2).
INPUT_ERRORS: tuple[type[ValueError], ...] = (InputError, DataError, SubjectError,
                                              ParameterError, ResultError)
