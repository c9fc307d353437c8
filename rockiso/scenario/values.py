"""Value literals of the SSP/FMI types (in .ssv files and on the command line) and the ``--set`` syntax."""
from __future__ import annotations

import math
import re

from ..errors import RockisoError

__all__ = ["parse_value", "format_value", "parse_set"]


def parse_value(type_: str, text: str) -> float | int | bool | str:
    """Parse an XML/CLI literal for an SSP/FMI type; raises ValueError with a reason."""
    if type_ == "Real":
        try:
            v = float(text)
        except ValueError:
            raise ValueError("not a finite number") from None
        if not math.isfinite(v):
            raise ValueError("not a finite number")
        return v
    if type_ == "Integer":
        t = text.strip()
        if not re.fullmatch(r"[+-]?\d+", t):
            raise ValueError("not an integer")
        return int(t)
    if type_ == "Boolean":
        t = text.strip().lower()
        if t in ("true", "1"):
            return True
        if t in ("false", "0"):
            return False
        raise ValueError("not a boolean (true, false, 1 or 0)")
    return text


def format_value(type_: str, value) -> str:
    if type_ == "Real":
        return repr(float(value))
    if type_ == "Integer":
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


_SET_RE = re.compile(r"^([A-Za-z_][\w-]*)\.([A-Za-z_][\w.\[\]]*)=(.*)$")


def parse_set(text: str) -> tuple[str, str, str]:
    """Split ``component.parameter=value``; raise RockisoError for anything else."""
    m = _SET_RE.match(text.strip())
    if not m or not m.group(3).strip():
        raise RockisoError(f"--set {text!r}: expected component.parameter=value, e.g. --set isolator.k=150")
    return m.group(1), m.group(2), m.group(3).strip()


