"""Numbers read as XML Schema reads them: the one reader of every number rockiso takes as text.

An option on the command line, a value in an .ssv file or a ``--set``, a field of a table (a ship's
RAO), an attribute of a scenario: each is read here, so that what is a number is the same
everywhere. The lexical spaces are those of XML Schema 1.0 part 2 (what SSP's .ssv values are):
xs:double (3.2.5; its INF and NaN are refused as not finite) and xs:int (3.3.17, 32 bits), digits
[0-9] only, after collapsing XML's four whitespace characters. Python's float() and int() also take
``1_000``, non-ASCII digits (``٢٠٠``, ``９０``) and Unicode spaces, which no SSP tool reads as a
number; those are refused here with the reason.

Pure Python (no numpy): the FMUs bundle it with the models.
"""
from __future__ import annotations

import math
import re

__all__ = ["parse_double", "parse_int", "INT32_MIN", "INT32_MAX", "int32_problem"]

#: An FMI 2 Integer is a C int: fmi2SetInteger would silently wrap anything outside (2**32 + 1 -> 1).
INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1

_XML_SPACE = " \t\r\n"
_DOUBLE_RE = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?", re.ASCII)
_INT_RE = re.compile(r"[+-]?[0-9]+", re.ASCII)
#: the longest text read as a number (a double needs at most about 25 characters; a longer text of
#: digits is refused before Python's int() spends quadratic time on it)
MAX_NUMBER_CHARS = 1000


def int32_problem(value: int) -> str | None:
    """Why ``value`` cannot be an FMI 2 Integer (outside 32 bits), or None."""
    if INT32_MIN <= value <= INT32_MAX:
        return None
    return f"outside the 32-bit range of an FMI 2 Integer, {INT32_MIN}..{INT32_MAX}"


def parse_double(text: str) -> float:
    """A finite xs:double; raises ValueError("not a finite number (an xs:double ...)") otherwise."""
    t = text.strip(_XML_SPACE) if isinstance(text, str) else None
    if t is None or len(t) > MAX_NUMBER_CHARS or not _DOUBLE_RE.fullmatch(t):
        raise ValueError("not a finite number (an xs:double such as 150, -1.5 or 2e-3: digits 0-9, "
                         "no underscores)")
    v = float(t)
    if not math.isfinite(v):
        raise ValueError("not a finite number (beyond the range of a double)")
    return v


def parse_int(text: str) -> int:
    """An xs:int (32 bits); raises ValueError otherwise."""
    t = text.strip(_XML_SPACE) if isinstance(text, str) else None
    if t is None or len(t) > MAX_NUMBER_CHARS or not _INT_RE.fullmatch(t):
        raise ValueError("not an integer (an xs:int such as 3 or -12: digits 0-9, no underscores)")
    v = int(t)
    why = int32_problem(v)
    if why:
        raise ValueError(why)
    return v
