"""Value literals of the SSP/FMI types (in .ssv files and on the command line) and the ``--set`` syntax."""
from __future__ import annotations

import math
import re

from ..errors import RockisoError

__all__ = ["parse_value", "format_value", "parse_set", "INT32_MIN", "INT32_MAX", "int32_problem"]

#: An FMI 2 Integer is a C int: fmi2SetInteger would silently wrap anything outside (2**32 + 1 -> 1).
INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1


def int32_problem(value: int) -> str | None:
    """Why ``value`` cannot be an FMI 2 Integer (outside 32 bits), or None."""
    if INT32_MIN <= value <= INT32_MAX:
        return None
    return f"outside the 32-bit range of an FMI 2 Integer, {INT32_MIN}..{INT32_MAX}"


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
        v = int(t)
        why = int32_problem(v)
        if why:
            raise ValueError(why)
        return v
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


