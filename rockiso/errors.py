"""Errors shown to users: one line that names the thing, the value and what is valid."""
from __future__ import annotations


class RockisoError(Exception):
    """An error caused by the user's input (a file, an argument, a parameter)."""


class BuildError(RockisoError):
    """An FMU source folder that cannot be built (rockiso.build and the native loader it compiles)."""


class RockisoWarning(UserWarning):
    """Something the user should know about a result that is still usable; the CLI shows it as
    one line (``rockiso COMMAND: warning: ...``)."""
