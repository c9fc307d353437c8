"""``rockiso frf``: stepped-sine frequency response of the co-simulated isolator FMU."""
from __future__ import annotations

import math
import sys
from pathlib import Path

from .params import check_out_folder, folder, finite_float, whole_number
from ..errors import RockisoError
from ..analysis.frf_plan import check_amplitude, check_sweep_size, eq18_sets, frequencies
from ..models.stepped_sine import SweepProtocol
from ..models.validation import ParameterError


def register(sub) -> None:
    p = sub.add_parser(
        "frf", help="frequency response of the isolator FMU: stepped-sine sweeps up and down",
        description="Sweep the QzsIsolator FMU, driven by SeaWave, through frequency with stepped "
        "sines, upward and downward in parallel (two processes): each frequency is held until the "
        "first harmonic of phi has settled (three consecutive 10-period windows agree within "
        "--tolerance), then measured over the last window; a point that does not settle within "
        "--max-periods is flagged and left out of the jump detection. The state carries on through a "
        "phase-continuous change. Prints the first-harmonic transmissibility |phi_1|/|theta_1| [dB] "
        "and phase [deg] of both directions, the linearised model's Bode (where it is not zero), a "
        "linear isolator with the mechanism's inertia and inertial coupling matched at the base "
        "amplitude, and the jump frequencies inside the swept range; --json prints one JSON object "
        "instead; --out DIR writes frf.json, frf.csv and frf.png (both sweeps with their phase "
        "unwrapped, the python-control Bodes and, for the reduced model, the averaging branches of "
        "Eq. 18).")
    p.add_argument("--model", choices=("full", "reduced"), default="full",
                   help="full mechanism (default) or the reduced Eq. (17)")
    p.add_argument("--amplitude", type=finite_float, required=True, metavar="DEG",
                   help="base (theta) amplitude [deg]")
    p.add_argument("--f-min", type=finite_float, default=0.05, metavar="HZ",
                   help="lowest frequency [Hz] (default 0.05)")
    p.add_argument("--f-max", type=finite_float, default=0.5, metavar="HZ",
                   help="highest frequency [Hz] (default 0.5)")
    p.add_argument("--points", type=whole_number, default=20, metavar="N",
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
    d = SweepProtocol()
    g.add_argument("--steps-per-period", type=whole_number, default=d.steps_per_period, metavar="N",
                   help=f"communication steps per period (default {d.steps_per_period})")
    g.add_argument("--max-periods", type=whole_number, default=d.max_periods, metavar="N",
                   help="periods held at most before a frequency is flagged as not settled "
                        f"(default {d.max_periods})")
    g.add_argument("--tolerance", type=finite_float, default=d.tolerance, metavar="REL",
                   help=f"settled: the first harmonic of phi over the last {d.measure_periods} periods "
                        f"within REL of each of the {d.settle_windows - 1} windows of {d.measure_periods} "
                        f"periods before it (default {d.tolerance:g})")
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
    # imported here, not at the top: python-control, and matplotlib with it, for the linearised
    # reference (0.4 s of CPU) only when this command runs (every command's module is imported at
    # start-up)
    from ..analysis.frf import run_frf

    # every limit is the API's own check (frf_plan): the same numbers refused here and in run_frf
    amplitude = math.radians(args.amplitude)
    check_amplitude(amplitude)
    frequencies(args.f_min, args.f_max, args.points, args.spacing)
    sets = list(args.set)
    if args.eq18 is not None:
        if args.model != "reduced":
            raise RockisoError("--eq18 makes the reduced model Eq. (18): it needs --model reduced")
        sets = eq18_sets(args.eq18) + sets
        label = (f"Eq. (18): zeta = {args.eq18:g}, lambda_bar = (2.2, -0.18, 0.08), w0 = 2 pi rad/s "
                 f"(f [Hz] = Omega), Theta = {amplitude:.4g} rad"
                 + (f"; {' '.join(args.set)}" if args.set else ""))
    else:
        label = ""
    try:
        proto = SweepProtocol(steps_per_period=args.steps_per_period, max_periods=args.max_periods,
                              tolerance=args.tolerance)
    except ParameterError as exc:
        raise RockisoError(f"--{exc.name.replace('_', '-')}: {exc}") from None
    check_sweep_size(args.points, proto)
    out = Path(args.out) if args.out else None
    if out is not None:
        check_out_folder(out, need=FRF_BYTES + args.points * FRF_POINT_BYTES,
                         what=f"frf.json, frf.csv and frf.png of {args.points} frequencies")
    progress = _Progress()
    try:
        res = run_frf(amplitude, model=args.model, f_min=args.f_min, f_max=args.f_max,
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
        print(res.markdown())
        if out is not None:
            print("wrote " + ", ".join(str(p) for p in paths.values()))
    sys.stdout.flush()
    return 0
