"""How rockiso shows quantities: the one rule for angles, and which outputs a reduction is for.

Everything is computed in SI units (angles in rad); people read angles in degrees. A quantity is an
angle when its unit is ``rad`` (the unit the FMUs declare), whatever its name.
"""
from __future__ import annotations

import math

__all__ = ["ANGLE_UNIT", "is_angle", "display", "display_scale", "PLATFORM_ANGLES", "is_platform_angle",
           "show_fitted"]

ANGLE_UNIT = "rad"
#: Outputs whose reduction against the base angle is reported: the platform's angle, true and measured.
PLATFORM_ANGLES = ("phi", "phi_measured")


def is_angle(unit: str | None) -> bool:
    return unit == ANGLE_UNIT


def display_scale(unit: str | None) -> tuple[float, str]:
    """(factor, unit) to show a value of ``unit``: rad -> deg, anything else unchanged."""
    if is_angle(unit):
        return 180.0 / math.pi, "deg"
    return 1.0, unit or ""


def display(value: float, unit: str | None) -> tuple[float, str]:
    """A value as shown to people: angles in degrees."""
    scale, shown = display_scale(unit)
    return value * scale, shown


def is_platform_angle(column: str) -> bool:
    """``component.phi`` or ``component.phi_measured``: a column whose reduction is reported."""
    return column.rsplit(".", 1)[-1] in PLATFORM_ANGLES


def show_fitted(name: str, value: float) -> str:
    """An isolator parameter's value for titles and tables: h in mm, the others in SI."""
    if name == "h":
        return f"h = {1000 * value:.3f} mm"
    return f"{name} = {value:.4g}"
