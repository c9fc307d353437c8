"""``rockiso frf``: stepped-sine frequency response of the co-simulated isolator FMU."""
from __future__ import annotations

import math
import sys
from pathlib import Path

from .params import check_out_folder, folder, finite_float, whole_number
from ..errors import RockisoError


def _positive_int(text: str) -> int:
    import argparse

    v = whole_number(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: valid is a whole number >= 1")
    return v


def register(sub) -> None:
    p = sub.add_parser(
        "frf", help="frequency response of the isolator FMU: stepped-sine sweeps up and down",
        description="Sweep the QzsIsolator FMU, driven by SeaWave, through frequency with stepped "
        "sines, upward and downward in parallel (two processes): each frequency is held until the "
        "first harmonic of phi settles, then measured over whole periods; the state carries on "
        "through a phase-continuous change. Prints the first-harmonic transmissibility "
        "|phi_1|/|theta_1| [dB] and phase [deg] of both directions, the linearised model's Bode and "
        "the jump frequencies; --json prints one JSON object instead; --out DIR writes frf.json, "
        "frf.csv and frf.png (both sweeps, the python-control Bode of the linearised model and, for "
        "the reduced model, the averaging branches of Eq. 18).")
    p.add_argument("--model", choices=("full", "reduced"), default="full",
                   help="full mechanism (default) or the reduced Eq. (17)")
    p.add_argument("--amplitude", type=finite_float, required=True, metavar="DEG",
                   help="base (theta) amplitude [deg]")
    p.add_argument("--f-min", type=finite_float, default=0.05, metavar="HZ",
                   help="lowest frequency [Hz] (default 0.05)")
    p.add_argument("--f-max", type=finite_float, default=0.5, metavar="HZ",
                   help="highest frequency [Hz] (default 0.5)")
    p.add_argument("--points", type=_positive_int, default=20, metavar="N",
                   help="number of frequencies, both ends included (default 20)")
    p.add_argument("--spacing", choices=("log", "linear"), default="log",
                   help="frequency spacing (default log: a constant ratio per step)")
    p.add_argument("--set", action="append", default=[], metavar="isolator.PARAM=VALUE",
                   help="an isolator parameter, e.g. --set isolator.c_t=0.3 (repeatable)")
    p.add_argument("--eq18", type=finite_float, default=None, metavar="ZETA",
                   help="with --model reduced: make it the paper's nondimensional Eq. (18) with damping "
                        "ratio ZETA and lambda_bar = (2.2, -0.18, 0.08) on w0 = 2 pi rad/s, so that the "
                        "frequency in Hz is Omega (sets I_phi = 0.358, c = 0, mu = 0, c_t and "
                        "lambda1..3; --set options still apply after it)")
    g = p.add_argument_group("protocol")
    g.add_argument("--steps-per-period", type=_positive_int, default=100, metavar="N",
                   help="communication steps per period (default 100)")
    g.add_argument("--max-periods", type=_positive_int, default=300, metavar="N",
                   help="periods held at most before a frequency is flagged as not settled "
                        "(default 300)")
    g.add_argument("--tolerance", type=finite_float, default=1e-4, metavar="REL",
                   help="steady state: relative change of the first harmonic per period "
                        "(default 1e-4)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=folder, metavar="DIR", help="write frf.json, frf.csv and frf.png into DIR")
    p.add_argument("--fmu-dir", type=folder, metavar="DIR", help="folder the FMUs are built into (as for 'rockiso run')")
    p.set_defaults(func=run)


class _Progress:
    """One status line on a terminal: where each sweep is."""

    def __init__(self) -> None:
        self.state: dict[str, str] = {}
        self.on = sys.stderr.isatty()

    def __call__(self, direction, done, total, f, periods, settled) -> None:
        if not self.on:
            return
        self.state[direction] = f"{direction} {done}/{total} ({f:.4g} Hz, {periods} periods" \
                                f"{'' if settled else ', NOT settled'})"
        sys.stderr.write("\r" + "   ".join(self.state[d] for d in ("up", "down") if d in self.state)
                         + " " * 8)
        sys.stderr.flush()

    def close(self) -> None:
        if self.on and self.state:
            sys.stderr.write("\n")
            sys.stderr.flush()


#: frf's result set: the plot and the files' fixed part, and per frequency its rows in frf.json and
#: frf.csv (two directions, a few hundred bytes each)
FRF_BYTES, FRF_POINT_BYTES = 1 << 20, 4096


def run(args) -> int:
    from ..analysis.frf import run_frf
    from ..models.stepped_sine import SweepProtocol
    from ..models.validation import ParameterError

    sets = list(args.set)
    if args.eq18 is not None:
        from ..analysis.frf import eq18_sets

        if args.model != "reduced":
            raise RockisoError("--eq18 makes the reduced model Eq. (18): it needs --model reduced")
        if not 0 <= args.eq18 <= 10:
            raise RockisoError(f"--eq18 = {args.eq18:g} is out of range: valid is a damping ratio 0 <= zeta <= 10")
        sets = eq18_sets(args.eq18) + sets
        label = (f"Eq. (18): zeta = {args.eq18:g}, lambda_bar = (2.2, -0.18, 0.08), w0 = 2 pi rad/s "
                 f"(f [Hz] = Omega), Theta = {math.radians(args.amplitude):.4g} rad"
                 + (f"; {' '.join(args.set)}" if args.set else ""))
    else:
        label = ""
    from ..models.excitation import MAX_ANGLE, MAX_FREQUENCY
    from ..models.harmonic_experiment import MAX_PERIOD
    from ..scenario.model import MAX_STEPS

    if not 0 < args.amplitude <= math.degrees(MAX_ANGLE):
        raise RockisoError(f"--amplitude = {args.amplitude:g} deg is out of range: valid is 0 deg < amplitude <= "
                           f"{math.degrees(MAX_ANGLE):g} deg")
    for option, f in (("--f-min", args.f_min), ("--f-max", args.f_max)):
        if not 1.0 / MAX_PERIOD <= f <= MAX_FREQUENCY:
            raise RockisoError(f"{option} = {f:g} Hz is out of range: valid is {1.0 / MAX_PERIOD:g} Hz <= f <= "
                               f"{MAX_FREQUENCY:g} Hz (rocking periods {1.0 / MAX_FREQUENCY:g} s to {MAX_PERIOD:g} s)")
    if args.steps_per_period < 8:
        raise RockisoError(f"--steps-per-period = {args.steps_per_period}: valid is a whole number >= 8")
    most = args.points * args.max_periods * args.steps_per_period
    if most > MAX_STEPS:
        raise RockisoError(f"--points {args.points} x --max-periods {args.max_periods} x --steps-per-period "
                           f"{args.steps_per_period} = {most:.4g} steps at most per sweep, more than the limit "
                           f"of {MAX_STEPS:.0e} steps a run")
    try:
        proto = SweepProtocol(steps_per_period=args.steps_per_period, max_periods=args.max_periods,
                              tolerance=args.tolerance)
    except ParameterError as exc:
        raise RockisoError(f"--{exc.name.replace('_', '-')}: {exc}") from None
    out = Path(args.out) if args.out else None
    if out is not None:
        check_out_folder(out, need=FRF_BYTES + args.points * FRF_POINT_BYTES,
                         what=f"frf.json, frf.csv and frf.png of {args.points} frequencies")
    progress = _Progress()
    try:
        res = run_frf(math.radians(args.amplitude), model=args.model, f_min=args.f_min, f_max=args.f_max,
                      points=args.points, spacing=args.spacing, sets=sets, protocol=proto,
                      fmu_dir=args.fmu_dir, progress=progress, label=label)
    finally:
        progress.close()
    if out is not None:
        try:
            paths = res.write(out)
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write the results: {exc.strerror or exc}") from None
    if args.json:
        sys.stdout.write(res.json_bytes().decode())
    else:
        print(res.text())
        if out is not None:
            print("wrote " + ", ".join(str(p) for p in paths.values()))
    sys.stdout.flush()
    return 0
