"""Value literals of the SSP/FMI types (in .ssv files and on the command line) and the ``--set`` syntax."""
from __future__ import annotations

import math
import re

from ..errors import RockisoError
from ..models.xsd_numbers import INT32_MAX, INT32_MIN, int32_problem, parse_double, parse_int

__all__ = ["parse_value", "parse_double", "parse_int", "value_as_number", "format_value", "parse_set", "INT32_MIN",
           "INT32_MAX", "int32_problem"]

# The one number reader (rockiso.models.xsd_numbers: xs:double, xs:int), which the models and the
# FMUs use too.
_XML_SPACE = " \t\r\n"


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


# the component: any name a scenario may give one (anything but a dot: rockiso.scenario.reader), so
# that every component that runs can be --set (and swept, assessed) by its name
_SET_RE = re.compile(r"^([^.]+)\.([A-Za-z_][\w.\[\]]*)=(.*)$", re.DOTALL)


def parse_set(text: str) -> tuple[str, str, str]:
    """Split ``component.parameter=value``; raise RockisoError for anything else."""
    m = _SET_RE.match(text.strip())
    if not m or not m.group(3).strip():
        raise RockisoError(f"--set {text!r}: expected component.parameter=value, e.g. --set isolator.k=150")
    return m.group(1), m.group(2), m.group(3).strip()


