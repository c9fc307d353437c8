"""Parameter validation shared by every model (and, through them, every FMU).

Errors name the parameter, the value and the valid range, e.g.::

    ParameterError: k = -1 N/m is out of range: valid is k >= 0 N/m
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any


class ParameterError(ValueError):
    """A model parameter or input outside its physical range."""

    def __init__(self, name: str, value: Any, valid: str, unit: str = ""):
        self.name, self.value, self.valid, self.unit = name, value, valid, unit
        u = f" {unit}" if unit and unit != "1" else ""
        super().__init__(f"{name} = {value!r}{u} is out of range: valid is {valid}")


def describe_range(name: str, lo: float | None, hi: float | None, lo_open: bool = False,
                   hi_open: bool = False, unit: str = "") -> str:
    u = f" {unit}" if unit and unit != "1" else ""
    if lo is not None and hi is not None:
        return f"{lo:g}{u} {'<' if lo_open else '<='} {name} {'<' if hi_open else '<='} {hi:g}{u}"
    if lo is not None:
        return f"{name} {'>' if lo_open else '>='} {lo:g}{u}"
    if hi is not None:
        return f"{name} {'<' if hi_open else '<='} {hi:g}{u}"
    return f"a finite {name}"


def check_value(name: str, value: Any, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False, unit: str = "",
                integer: bool = False) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite number inside the range."""
    valid = describe_range(name, lo, hi, lo_open, hi_open, unit)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)  # numpy scalars
        except (TypeError, ValueError):
            raise ParameterError(name, value, "a number: " + valid, unit) from None
    if integer and value != int(value):
        raise ParameterError(name, value, "an integer: " + valid, unit)
    if not math.isfinite(value):
        raise ParameterError(name, value, valid, unit)
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise ParameterError(name, value, valid, unit)
    if hi is not None and (value > hi or (hi_open and value == hi)):
        raise ParameterError(name, value, valid, unit)


def spec(default: Any, unit: str, description: str, lo: float | None = None,
         hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
         kind: str = "real") -> Any:
    """A dataclass field carrying unit, description and valid range in its metadata.

    ``kind`` is "real", "integer" or "boolean". The metadata is the single source of truth from which
    the FMU variables (unit, min, max), the scenario files and the docs are derived.
    """
    meta = dict(unit=unit, description=description, lo=lo, hi=hi, lo_open=lo_open,
                hi_open=hi_open, kind=kind)
    return dataclasses.field(default=default, metadata=meta)


def parameter_fields(cls_or_obj: Any) -> tuple[dataclasses.Field, ...]:
    """The fields of a dataclass that are parameters: those made with :func:`spec` (and passed to
    ``__init__``). The one rule for which fields become FMU parameters, CLI options and docs rows."""
    return tuple(f for f in dataclasses.fields(cls_or_obj) if f.metadata and f.init)


def parameter_names(cls_or_obj: Any) -> tuple[str, ...]:
    """The names of :func:`parameter_fields`, in declaration order."""
    return tuple(f.name for f in parameter_fields(cls_or_obj))


def validate_dataclass(obj: Any, skip: Any = ()) -> None:
    """Check every field of a dataclass built from :func:`spec` fields (except those in ``skip``)."""
    for f in parameter_fields(obj):
        m = f.metadata
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        if m["kind"] == "boolean":
            if not isinstance(value, (bool, int)) or value not in (0, 1, True, False):
                raise ParameterError(f.name, value, "true or false")
            continue
        check_value(f.name, value, m["lo"], m["hi"], m["lo_open"], m["hi_open"], m["unit"],
                    integer=m["kind"] == "integer")
