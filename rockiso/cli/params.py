"""Shared argparse helpers: isolator parameters from the command line, described by their specs."""
from __future__ import annotations

import argparse
import dataclasses
import math
import warnings
from pathlib import Path

from ..errors import RockisoError, RockisoWarning
from ..models.qzs_params import DERIVED, IsolatorParameters
from ..models.validation import ParameterError
from ..scenario.values import parse_double, parse_int
from ..files import PROBE_BYTES, check_writable_folder
from ..models.harmonic_experiment import MAX_RUN_PERIODS
from ..analysis.assess import parse_duration
from ..case import with_rao
from ..run import load

#: The parameters the physics commands (statics, simulate) take as options: the load height (h, or
#: dh from the critical height of the payload), the spring, and the payload itself.
STATIC_OPTIONS = ("h", "dh", "k", "m0", "Iz0")
DAMPING_OPTIONS = ("c", "c_t", "c_paper", "mu")


def finite_float(text: str) -> float:
    """An option's number, read as .ssv values are (a finite xs:double: no "1_000", no "٢٠٠")."""
    try:
        return parse_double(text)
    except ValueError as exc:
        why = str(exc)
        if text.strip().lower().lstrip("+-") not in _NON_FINITE and "beyond the range" not in why:
            why = why.replace("not a finite number", "not a number", 1)  # 'abc' is no number at all
        raise argparse.ArgumentTypeError(f"{text!r} is {why}") from None


#: what float() reads as a non-finite number: a number, but not a finite one
_NON_FINITE = ("nan", "inf", "infinity")


def whole_number(text: str) -> int:
    """An option's whole number (an xs:int)."""
    try:
        return parse_int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is {exc}") from None


def parameter_help(name: str) -> str:
    """``description [unit] (default ...)`` from the field's spec, so the help never restates a
    default that the dataclass could change."""
    field = next(f for f in dataclasses.fields(IsolatorParameters) if f.name == name)
    m = field.metadata
    unit = f" [{m['unit'].replace('.', ' ')}]" if m["unit"] not in ("", "1") else ""
    if name in DERIVED or field.default is None:
        default = f"derived: {getattr(IsolatorParameters(), name):.6g}"
    else:
        default = f"{field.default:g}"
    return f"{m['description']}{unit} (default {default})"


def add_isolator_arguments(parser: argparse.ArgumentParser, damping: bool = True) -> None:
    g = parser.add_argument_group("isolator parameters (SI units)")
    for name in STATIC_OPTIONS + (DAMPING_OPTIONS if damping else ()):
        g.add_argument(f"--{name.replace('_', '-')}", type=finite_float, default=None,
                       metavar=name.upper().replace("_", ""), dest=name, help=parameter_help(name))


def isolator_params(args: argparse.Namespace) -> IsolatorParameters:
    names = STATIC_OPTIONS + DAMPING_OPTIONS
    kw = {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
    try:
        return IsolatorParameters(**kw)
    except ParameterError as exc:
        raise RockisoError(f"--{exc.name.replace('_', '-')}: {exc}") from None


def folder(text: str) -> str:
    """An option's folder or file name: not empty (``--out ""`` is no folder, not the default one)."""
    if not text.strip() or "\0" in text:
        raise argparse.ArgumentTypeError(f"{text!r} is no folder name: give a path, or leave the option out "
                                         f"for its default")
    return text


def check_out_folder(out, option: str = "--out", need: int | None = None, what: str = "the results") -> None:
    """Refuse, before any work, an output folder that is a file or cannot be created or written (its
    nearest existing ancestor is not writable, or its disk is full, or has less than ``need`` bytes
    free for ``what``)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RockisoError(f"{option} {out}: exists and is not a folder")
    check_writable_folder(out, f"{option} {out}", need or PROBE_BYTES, what)


def check_periods(periods: int, option: str = "--periods") -> None:
    """A number of periods of the paper's harmonic protocol: 8 (3 ramp periods, the last 5 measured)
    to the monolithic run's limit."""
    if not 8 <= periods <= MAX_RUN_PERIODS:
        raise RockisoError(f"{option} = {periods} is out of range: valid is 8 <= periods <= {MAX_RUN_PERIODS} "
                           f"(3 ramp periods, then the last 5 measured; at most the monolithic run's limit)")


def check_count(value: int | None, option: str, lo: int, hi: int, what: str = "") -> None:
    """A whole-number option within [lo, hi] (None: its default)."""
    if value is not None and not lo <= value <= hi:
        raise RockisoError(f"{option} = {value} is out of range: valid is a whole number {lo} <= N <= {hi}"
                           + (f" ({what})" if what else ""))


def duration(text: str) -> float:
    """A time option in seconds, or with a unit as ``assess --duration`` takes it (600, 600s, 10min, 3h)."""
    try:
        return parse_duration(text)
    except RockisoError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a time: valid is a positive number of seconds, "
                                         f"or with a unit (600, 600s, 10min, 3h)") from None


def add_rao_option(parser: argparse.ArgumentParser) -> None:
    """``--rao FILE``: the ship's roll RAO from any folder (rockiso.case.with_rao)."""
    parser.add_argument("--rao", type=folder, metavar="FILE",
                        help="the ship's roll RAO for the scenario's sea, from any folder: a CSV table "
                             "whose header declares its units (omega_rad_s, frequency_hz or period_s; "
                             "heading_deg; roll_amplitude_rad_per_m or _deg_per_m; roll_phase_deg or "
                             "_rad) or a Capytaine NetCDF dataset (.nc, with the rao extra); sets the "
                             "sea's roll_model = 2 and carries the file into its FMU")


def case_scenario(spec, rao=None):
    """The scenario ``spec`` names (rockiso.run.load), with the ship's RAO of ``--rao`` if given."""
    scn = load(spec)
    return with_rao(scn, rao) if rao else scn


def warn_travel_limit(value: float, option: str = "--travel-limit") -> None:
    """A travel limit below 1 deg is almost surely a value in radians: say so (the run goes on)."""
    if isinstance(value, (int, float)) and math.isfinite(value) and 0 < value < 1.0:
        warnings.warn(RockisoWarning(f"{option} {value:g}: the limit is in degrees, and {value:g} deg is a "
                                     f"travel no isolator has (did you mean {math.degrees(value):.3g} deg, "
                                     f"{value:g} rad?)"), stacklevel=2)
