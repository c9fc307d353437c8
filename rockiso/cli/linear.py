"""``rockiso linear``: a scenario's co-simulated isolator against linear references in python-control."""
from __future__ import annotations

import sys
from pathlib import Path

from .params import check_out_folder, folder, finite_float
from ..errors import RockisoError


#: linear's result set: 235 kB measured (paper-T3-A3, two plots), with room
LINEAR_BYTES = 1 << 20


def register(sub) -> None:
    p = sub.add_parser(
        "linear", help="compare a scenario's co-simulated isolator with linear models (python-control)",
        description="Run SCENARIO (fmpy engine) and feed its recorded theta(t) through python-control's "
        "forced_response of linear references built from the scenario's own isolator parameters, each "
        "labelled with what of the mechanism it keeps and drops: the linearised mechanism, the "
        "equivalent-linear (describing-function) model at the run's amplitude, a spring-damper with the "
        "mechanism's inertia and inertial coupling, and the bare spring-damper without the coupling (both "
        "with the static secant stiffness over the run's stroke). Prints, for the co-simulation and each "
        "model, the steady-state rms, reduction and rms error, and where each transfer is within 10 %% of "
        "the co-simulation's: at the one frequency of a harmonic base motion, or over the Welch bins whose "
        "coherence reaches 0.9 for a broadband one (bands never span a bin that does not). The steady half "
        "of the run must hold 4 whole periods of a harmonic or 8 periods of a broadband motion; a run too "
        "short is refused with the shortest stop time that works. --out DIR writes linear.json, "
        "time_series.png, transfer.png (Bode magnitude and phase, the coherence) and verdict.md.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario name, folder or .ssp")
    p.add_argument("--stop-time", type=finite_float, metavar="S", help="stop time [s] (default: the scenario's)")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                   help="override a parameter, e.g. --set isolator.c_t=0.3 (repeatable)")
    p.add_argument("--fmu-dir", type=folder, metavar="DIR", help="folder the FMUs are built into (as for 'rockiso run')")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=folder, metavar="DIR", help="write linear.json, time_series.png, transfer.png, verdict.md")
    p.set_defaults(func=run)


def run(args) -> int:
    # imported here, not at the top: python-control and matplotlib with it (0.4 s of CPU) only when
    # this command runs (the command line imports every command's module at start-up)
    from ..analysis.linear_compare import run_linear

    out = Path(args.out) if args.out else None
    if out is not None:
        check_out_folder(out, need=LINEAR_BYTES, what="linear.json and its plots")
    cmp = run_linear(args.scenario, stop_time=args.stop_time, sets=args.set, fmu_dir=args.fmu_dir,
                     progress=True)
    if out is not None:
        try:
            paths = cmp.write(out)
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write the results: {exc.strerror or exc}") from None
    if args.json:
        sys.stdout.write(cmp.json_text())
    else:
        print(cmp.markdown())
        if out is not None:
            print("wrote " + ", ".join(str(p) for p in paths.values()))
    sys.stdout.flush()
    return 0
