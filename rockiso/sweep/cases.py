"""The cases of a sweep: its axes (``component.parameter`` and values) and the cases they make, a
full grid or zipped, each a ``{component.parameter: value text}``."""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import RockisoError
from ..scenario import parse_value
from ..scenario.values import parse_int

__all__ = ["SweepAxis", "parse_axis", "make_cases", "case_sets", "describe_case", "MAX_CASES"]

#: The most cases one sweep runs (at a second a case, more than a day on one core): a larger grid
#: is refused before anything is built.
MAX_CASES = 100_000


@dataclass(frozen=True)
class SweepAxis:
    """One swept parameter: ``component.parameter`` and its values (as given, text)."""

    name: str
    values: tuple[str, ...]

    @property
    def component(self) -> str:
        return self.name.split(".", 1)[0]


def _number(axis: str, text: str) -> float:
    try:
        return parse_value("Real", text)
    except ValueError as exc:
        raise RockisoError(f"--param {axis}: {text!r} is {exc}") from None


def parse_axis(text: str) -> SweepAxis:
    """``comp.par=v1,v2,...`` or ``comp.par=start:stop:count`` (count values, both ends included)."""
    name, sep, rhs = text.partition("=")
    name = name.strip()
    if not sep or "." not in name or not name.split(".", 1)[0] or not name.split(".", 1)[1]:
        raise RockisoError(f"--param {text!r}: expected component.parameter=v1,v2,... or "
                           f"component.parameter=start:stop:count")
    rhs = rhs.strip()
    if ":" in rhs:
        parts = rhs.split(":")
        if len(parts) != 3:
            raise RockisoError(f"--param {text!r}: a range is start:stop:count")
        start, stop = _number(name, parts[0]), _number(name, parts[1])
        try:
            count = parse_int(parts[2])
        except ValueError:
            count = 0
        if count < 1:
            raise RockisoError(f"--param {text!r}: count = {parts[2]!r} is invalid: valid is a whole "
                               f"number >= 1")
        if count > MAX_CASES:
            raise RockisoError(f"--param {text!r}: count = {count} values; a sweep runs at most "
                               f"{MAX_CASES} cases")
        values = tuple(repr(float(v)) for v in np.linspace(start, stop, count))
    else:
        values = tuple(v.strip() for v in rhs.split(","))
        if "" in values and rhs:
            raise RockisoError(f"--param {text!r}: value {values.index('') + 1} of {len(values)} is "
                               f"empty; valid is v1,v2,... with a value between every two commas")
        values = tuple(v for v in values if v)
    if not values:
        raise RockisoError(f"--param {text!r}: no values")
    return SweepAxis(name, values)


def make_cases(axes: list[SweepAxis], mode: str = "grid") -> list[dict[str, str]]:
    """The cases as ``{component.parameter: value text}``: every combination (grid) or the i-th
    value of every axis together (zip: the axes must be equally long)."""
    if not axes:
        raise RockisoError("a sweep needs at least one --param")
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise RockisoError(f"--param: a parameter is swept twice ({', '.join(names)})")
    if mode == "grid":
        count = math.prod(len(a.values) for a in axes)
        if count > MAX_CASES:
            raise RockisoError(f"--param: {' x '.join(str(len(a.values)) for a in axes)} = {count} cases; "
                               f"a sweep runs at most {MAX_CASES}")
        combos = itertools.product(*(a.values for a in axes))
    elif mode == "zip":
        lengths = {len(a.values) for a in axes}
        if len(lengths) != 1:
            raise RockisoError("--zip needs axes of equal length; got " +
                               ", ".join(f"{a.name}: {len(a.values)}" for a in axes))
        count = len(axes[0].values)
        if count > MAX_CASES:
            raise RockisoError(f"--zip: {count} cases (one per value of each axis); a sweep runs at most "
                               f"{MAX_CASES}")
        combos = zip(*(a.values for a in axes))
    else:
        raise RockisoError(f"sweep mode {mode!r}: valid is 'grid' or 'zip'")
    return [dict(zip(names, c)) for c in combos]


def case_sets(case: dict[str, str], base_sets=()) -> list[str]:
    """The ``component.parameter=value`` texts of a case (after ``base_sets``)."""
    return list(base_sets) + [f"{k}={v}" for k, v in case.items()]


def describe_case(case: dict[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in case.items())
