"""Value literals of the SSP/FMI types (in .ssv files and on the command line) and the ``--set`` syntax."""
from __future__ import annotations

import math
import re

from ..errors import RockisoError

__all__ = ["parse_value", "parse_double", "parse_int", "value_as_number", "format_value", "parse_set", "INT32_MIN",
           "INT32_MAX", "int32_problem"]

#: An FMI 2 Integer is a C int: fmi2SetInteger would silently wrap anything outside (2**32 + 1 -> 1).
INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1


def int32_problem(value: int) -> str | None:
    """Why ``value`` cannot be an FMI 2 Integer (outside 32 bits), or None."""
    if INT32_MIN <= value <= INT32_MAX:
        return None
    return f"outside the 32-bit range of an FMI 2 Integer, {INT32_MIN}..{INT32_MAX}"


# The lexical spaces of XML Schema 1.0 part 2 (what SSP's .ssv values are): xs:double (3.2.5; its
# INF and NaN are refused below as not finite) and xs:int (3.3.17), digits [0-9] only, after
# collapsing XML's four whitespace characters. Python's float() and int() also take "1_000",
# non-ASCII digits ("٢٠٠") and Unicode spaces, which no SSP tool reads as a number.
_XML_SPACE = " \t\r\n"
_DOUBLE_RE = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?", re.ASCII)
_INT_RE = re.compile(r"[+-]?[0-9]+", re.ASCII)


def parse_double(text: str) -> float:
    """A finite xs:double; raises ValueError("not a finite number (xs:double) ...") otherwise."""
    t = text.strip(_XML_SPACE)
    if not _DOUBLE_RE.fullmatch(t):
        raise ValueError("not a finite number (an xs:double such as 150, -1.5 or 2e-3: digits 0-9, "
                         "no underscores)")
    v = float(t)
    if not math.isfinite(v):
        raise ValueError("not a finite number (beyond the range of a double)")
    return v


def parse_int(text: str) -> int:
    """An xs:int (32 bits); raises ValueError otherwise."""
    t = text.strip(_XML_SPACE)
    if not _INT_RE.fullmatch(t):
        raise ValueError("not an integer (an xs:int such as 3 or -12: digits 0-9, no underscores)")
    v = int(t)
    why = int32_problem(v)
    if why:
        raise ValueError(why)
    return v


def parse_value(type_: str, text: str) -> float | int | bool | str:
    """Parse an XML/CLI literal for an SSP/FMI type; raises ValueError with a reason."""
    if type_ == "Real":
        return parse_double(text)
    if type_ == "Integer":
        return parse_int(text)
    if type_ == "Boolean":
        t = text.strip(_XML_SPACE).lower()
        if t in ("true", "1"):
            return True
        if t in ("false", "0"):
            return False
        raise ValueError("not a boolean (true, false, 1 or 0)")
    return text


def value_as_number(text: str) -> float:
    """A parameter value's text as a number for tables and plots: a Real or Integer as its value, a
    Boolean as 1 or 0, anything else (a String) NaN."""
    try:
        return parse_double(text)
    except ValueError:
        pass
    t = text.strip(_XML_SPACE).lower()
    return {"true": 1.0, "false": 0.0}.get(t, math.nan)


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


