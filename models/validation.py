"""Parameter validation shared by every model (and, through them, every FMU).

Errors name the parameter, the value and the valid range, e.g.::

    ParameterError: k = -1 N/m is out of range: valid is k >= 0 N/m
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


class ParameterError(ValueError):
    """A model parameter or input outside its physical range."""

    def __init__(self, name: str, value: Any, valid: str, unit: str = ""):
        self.name, self.value, self.valid, self.unit = name, value, valid, unit
        u = f" {unit}" if unit and unit != "1" else ""
        super().__init__(f"{name} = {value!r}{u} is out of range: valid is {valid}")


class DerivedValueError(ParameterError):
    """A value derived from parameters that cannot be computed, or comes out non-finite: the message
    names what was derived, the parameters it came from (with the values that differ from the
    defaults) and why, e.g.::

        joint_load cannot be derived from the masses and the geometry (statics); given l1 = 5e-324 m:
        the equations are singular (no unique solution)
    """

    def __init__(self, name: str, sources: str, why: str, given: str = ""):
        self.name, self.value, self.valid, self.unit = name, None, why, ""
        self.sources, self.given = sources, given
        ValueError.__init__(self, f"{name} cannot be derived from {sources}"
                                  f"{f'; given {given}' if given else ''}: {why}")


class LimitError(ParameterError):
    """A computation refused, or stopped, at one of the documented limits that keep every run bounded
    in time and memory (a number of steps, samples, periods or evaluations); the message gives the
    figure and the limit."""

    def __init__(self, name: str, message: str):
        self.name, self.value, self.valid, self.unit = name, None, message, ""
        ValueError.__init__(self, message)


def numerical_reason(exc: BaseException) -> str:
    """What a numerical exception means, in words (not the library's internal text)."""
    name = type(exc).__name__
    if name == "LinAlgError":
        return "the equations are singular (no unique solution)"
    if isinstance(exc, OverflowError):
        return "the numbers overflow"
    if isinstance(exc, ZeroDivisionError):
        return "a division by zero"
    if isinstance(exc, ArithmeticError):
        return str(exc) or name
    if "math domain" in str(exc):
        return "a math function got an argument outside its domain (an infinite or invalid intermediate value)"
    return f"{str(exc) or name}"


def describe_values(obj: Any, names: Any) -> str:
    """``"l1 = 0.001 m, m0 = 40 kg"`` for the spec fields ``names`` of ``obj`` that differ from their
    defaults (the values a user gave, which a derived-value error should point at)."""
    out = []
    fields = {f.name: f for f in parameter_fields(obj)}
    for n in names:
        f = fields.get(n)
        if f is None:
            continue
        v = getattr(obj, n)
        if f.default is not dataclasses.MISSING and f.default is not None and v == f.default:
            continue
        if f.default is None and n in getattr(obj, "_derived", ()):
            continue
        u = f.metadata.get("unit", "")
        out.append(f"{n} = {v!r}{' ' + u if u and u != '1' else ''}")
    return ", ".join(out)


def derive(name: str, sources: str, obj: Any, source_names: Any, fn, *args):
    """``fn(*args)``, with a numerical failure (or a non-finite result) turned into a
    :class:`DerivedValueError` naming ``name``, its ``sources`` and the values given among
    ``source_names`` of ``obj``."""
    try:
        with np.errstate(all="ignore"):  # the failure is reported below, not as a RuntimeWarning
            value = fn(*args)
    except ParameterError:
        raise
    except (ArithmeticError, ValueError) as exc:
        raise DerivedValueError(name, sources, numerical_reason(exc), describe_values(obj, source_names)) from None
    if not _all_finite(value):
        raise DerivedValueError(name, sources, "the result is not finite", describe_values(obj, source_names))
    return value


def _all_finite(value: Any) -> bool:
    try:
        return bool(np.all(np.isfinite(np.asarray(value, dtype=float))))
    except (TypeError, ValueError):
        return True  # not numbers (e.g. a dict of them is checked by the caller)


def describe_range(name: str, lo: float | None, hi: float | None, lo_open: bool = False,
                   hi_open: bool = False, unit: str = "", integer: bool = False) -> str:
    u = f" {unit}" if unit and unit != "1" else ""

    def f(x):
        return str(int(x)) if integer else f"{x:g}"  # integer bounds exactly (2147483647)

    if lo is not None and hi is not None:
        return f"{f(lo)}{u} {'<' if lo_open else '<='} {name} {'<' if hi_open else '<='} {f(hi)}{u}"
    if lo is not None:
        return f"{name} {'>' if lo_open else '>='} {f(lo)}{u}"
    if hi is not None:
        return f"{name} {'<' if hi_open else '<='} {f(hi)}{u}"
    return f"a finite {name}"


def check_value(name: str, value: Any, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False, unit: str = "",
                integer: bool = False) -> None:
    """Raise :class:`ParameterError` unless ``value`` is a finite number inside the range. (The
    range is put in words only for an error: a run checks a few hundred values.)"""
    def valid() -> str:
        return describe_range(name, lo, hi, lo_open, hi_open, unit, integer)

    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)  # numpy scalars
        except (TypeError, ValueError):
            raise ParameterError(name, value, "a number: " + valid(), unit) from None
    if not math.isfinite(value):  # first: int(nan) would raise a bare ValueError (stop_law = nan)
        raise ParameterError(name, value, valid(), unit)
    if integer and value != int(value):
        raise ParameterError(name, value, "an integer: " + valid(), unit)
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise ParameterError(name, value, valid(), unit)
    if hi is not None and (value > hi or (hi_open and value == hi)):
        raise ParameterError(name, value, valid(), unit)


#: What an angle, an angular rate and an angular acceleration of the rocking motion may be wherever
#: one enters a model from outside (an FMU input or output, an FMU state): half a turn, and rates far
#: beyond any rocking (the sea's largest, amplitude 90 deg at 10 Hz: 99 rad/s and 6.2e3 rad/s2). A
#: finite but larger value (1e300 rad) is a mistake or an attack, never a motion.
MAX_ANGLE_ABS = math.pi  # rad
MAX_RATE_ABS = 1.0e4  # rad/s
MAX_ACCELERATION_ABS = 1.0e8  # rad/s2
MOTION_LIMITS = {"rad": MAX_ANGLE_ABS, "rad/s": MAX_RATE_ABS, "rad/s2": MAX_ACCELERATION_ABS}
#: The largest start time an FMU takes (s, either sign): 317 years, where a double still resolves
#: 2 microseconds, so a run's steps do not vanish in the round-off of its time.
MAX_START_TIME_ABS = 1.0e10


def check_motion(name: str, value: float, unit: str, limit: float | None = None) -> None:
    """Raise :class:`ParameterError` unless ``value`` is finite and, for a unit of
    :data:`MOTION_LIMITS` (or with ``limit``), within +-limit."""
    if limit is None:
        limit = MOTION_LIMITS.get(unit)
    if not math.isfinite(value):
        raise ParameterError(name, value, "a finite value", unit)
    if limit is not None and math.isfinite(limit) and not -limit <= value <= limit:
        u = f" {unit}" if unit and unit != "1" else ""
        raise ParameterError(name, value, f"-{limit:g}{u} <= {name} <= {limit:g}{u}", unit)


def spec(default: Any, unit: str, description: str, lo: float | None = None,
         hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
         kind: str = "real") -> Any:
    """A dataclass field carrying unit, description and valid range in its metadata.

    ``kind`` is "real", "integer", "boolean" or "string" (a String parameter, e.g. a file name:
    ``lo``/``hi`` do not apply). The metadata is the single source of truth from which
    the FMU variables (unit, min, max), the scenario files and the docs are derived.
    """
    meta = dict(unit=unit, description=description, lo=lo, hi=hi, lo_open=lo_open,
                hi_open=hi_open, kind=kind)
    return dataclasses.field(default=default, metadata=meta)


def parameter_fields(cls_or_obj: Any) -> tuple[dataclasses.Field, ...]:
    """The fields of a dataclass that are parameters: those made with :func:`spec` (and passed to
    ``__init__``). The one rule for which fields become FMU parameters, CLI options and docs rows."""
    # from a list, not a generator: a tuple built from a generator is grown by resizing, and freed
    # it joins Python's free list of its final size, up to 2000 of them (0.7 MB for the FMUs, which
    # build these at every initialization: tests/test_leaks.py)
    return tuple([f for f in dataclasses.fields(cls_or_obj) if f.metadata and f.init])


def parameter_names(cls_or_obj: Any) -> tuple[str, ...]:
    """The names of :func:`parameter_fields`, in declaration order."""
    return tuple([f.name for f in parameter_fields(cls_or_obj)])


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
        if m["kind"] == "string":
            if not isinstance(value, str):
                raise ParameterError(f.name, value, "a text (String)")
            continue
        check_value(f.name, value, m["lo"], m["hi"], m["lo_open"], m["hi_open"], m["unit"],
                    integer=m["kind"] == "integer")
