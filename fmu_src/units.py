"""Unit algebra for FMI 2 ``<UnitDefinitions>``: a unit string to base-unit exponents and a factor.

FMI 2 describes a unit by its exponents over the SI base units plus ``rad`` and a factor
(``<BaseUnit kg="1" m="1" s="-2"/>`` for N). The parameter specs carry units as strings such as
``N.s/m``, ``kg.m2``, ``rad/s2``; :func:`parse_unit` turns them into that form.
"""
from __future__ import annotations

import math

#: The base units of FMI 2's <BaseUnit>, in the order of the exponent vectors.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS: dict[str, tuple[tuple[int, ...], float]] = {
    "kg": ((1, 0, 0, 0, 0, 0, 0, 0), 1.0),
    "g": ((1, 0, 0, 0, 0, 0, 0, 0), 1e-3),
    "m": ((0, 1, 0, 0, 0, 0, 0, 0), 1.0),
    "mm": ((0, 1, 0, 0, 0, 0, 0, 0), 1e-3),
    "s": ((0, 0, 1, 0, 0, 0, 0, 0), 1.0),
    "A": ((0, 0, 0, 1, 0, 0, 0, 0), 1.0),
    "K": ((0, 0, 0, 0, 1, 0, 0, 0), 1.0),
    "rad": ((0, 0, 0, 0, 0, 0, 0, 1), 1.0),
    "deg": ((0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180.0),
    "N": ((1, 1, -2, 0, 0, 0, 0, 0), 1.0),
    "Pa": ((1, -1, -2, 0, 0, 0, 0, 0), 1.0),
    "J": ((1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    "W": ((1, 2, -3, 0, 0, 0, 0, 0), 1.0),
    "Hz": ((0, 0, -1, 0, 0, 0, 0, 0), 1.0),
    "V": ((1, 2, -3, -1, 0, 0, 0, 0), 1.0),
}
#: Unit strings that mean "no unit" (no ``unit`` attribute is written).
DIMENSIONLESS = ("", "1", "-")
#: Units with half-integer exponents (noise densities), which FMI 2's integer <BaseUnit> exponents
#: cannot state: declared as a <Unit> without <BaseUnit>.
NO_BASE_UNIT = ("rad/sqrt(Hz)", "rad/sqrt(s)")


def parse_unit(unit: str) -> tuple[tuple[int, ...], float]:
    """Exponents over :data:`BASE_UNITS` and factor of a unit like ``N.s/m``, ``kg.m2``, ``m2/s^3``.

    Products are written with ``.`` or ``*``, one ``/`` at most, exponents as trailing digits or ``^n``.
    Raises ValueError for an unknown symbol.
    """
    exps = [0] * len(BASE_UNITS)
    factor = 1.0
    num, _, den = unit.partition("/")
    for part, sign in ((num, 1), (den, -1)):
        for token in part.replace("*", ".").split("."):
            if token in ("", "1"):
                continue
            sym = token.rstrip("0123456789^-")
            power = token[len(sym):].lstrip("^") or "1"
            if sym not in _SYMBOLS or not power.lstrip("-").isdigit():
                raise ValueError(f"unit {unit!r}: unknown symbol {token!r} (known: {', '.join(_SYMBOLS)})")
            base, f = _SYMBOLS[sym]
            p = sign * int(power)
            exps = [e + p * b for e, b in zip(exps, base)]
            factor *= f ** p
    return tuple(exps), factor


def base_unit_attributes(unit: str) -> dict[str, str] | None:
    """The attributes of ``<BaseUnit>`` for ``unit`` (None for the :data:`NO_BASE_UNIT` ones)."""
    if unit in NO_BASE_UNIT:
        return None
    exps, factor = parse_unit(unit)
    attrs = {b: str(e) for b, e in zip(BASE_UNITS, exps) if e}
    if factor != 1.0:
        attrs["factor"] = repr(factor)
    return attrs
