"""``rockiso run``: run a scenario and write results.csv, summary.json and plot.png."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .params import add_rao_option, case_scenario, duration, folder, finite_float, whole_number
from ..errors import RockisoError
from ..files import check_writable_folder
from ..engines import DEFAULT_ENGINE, ENGINES, get_engine
from ..scenario import DEFAULT_SCENARIO
from ..run import auto_tolerance, check_tolerance, prepare, run_to_folder, wants_auto_step
from ..scenario.archive import safe_file_name
from ..build import built_fmus


def _step(text: str):
    if text == "auto":
        return text
    try:
        return finite_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r}: a step in seconds (an xs:double), or auto") from None


def add_scenario_options(p: argparse.ArgumentParser, auto_step: bool = False) -> None:
    """The options ``run`` and ``export`` share: experiment and parameter overrides."""
    p.add_argument("--stop-time", type=duration, metavar="T",
                   help="stop time: seconds, or with a unit (600, 10min, 3h; default: the scenario's)")
    if auto_step:
        p.add_argument("--step", type=_step, metavar="H|auto",
                       help="communication step [s] (default: the scenario's), or auto: an "
                            "error-controlled step (our master, Jacobi) within each interval of the "
                            "output grid (--output-interval, default the scenario's step)")
    else:
        p.add_argument("--step", type=finite_float, metavar="H", help="communication step [s] (default: the scenario's)")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                   help="override a parameter, e.g. --set isolator.k=150 (repeatable)")
    add_rao_option(p)
    p.add_argument("--fmu-dir", type=folder, metavar="DIR",
                   help="folder the FMUs are built into, from the build cache (default: $ROCKISO_FMU_DIR, else "
                        "$ROCKISO_CACHE/scenario-fmus or ~/.cache/rockiso/scenario-fmus)")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="run a scenario (default: %s) and write results, summary and plot" % DEFAULT_SCENARIO,
        description="Co-simulate a scenario: SCENARIO is a name from 'rockiso list', a scenario folder "
                    "or an .ssp file. Writes DIR/results.csv, DIR/summary.json, DIR/plot.png.")
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help=f"scenario name, folder or .ssp (default: {DEFAULT_SCENARIO})")
    p.add_argument("--engine", choices=list(ENGINES), default=DEFAULT_ENGINE,
                   help="co-simulation engine: " + "; ".join(f"{e.name}: {e.description}" for e in ENGINES.values())
                        + f" (default: {DEFAULT_ENGINE})")
    add_scenario_options(p, auto_step=True)
    p.add_argument("--fmi", type=whole_number, choices=(2, 3), default=2,
                   help="run the project's FMUs as their FMI 2.0 builds (default) or their FMI 3.0 "
                        "builds (rockiso build --fmi 3; fmpy engine only); an .ssp runs the FMUs it holds")
    p.add_argument("--tolerance", type=finite_float, metavar="TOL",
                   help="with --step auto: the coupling error allowed, absolute in each connection's "
                        "unit (default: the scenario's rockisostep:AdaptiveStep annotation, else 1e-5)")
    p.add_argument("--output-interval", type=finite_float, metavar="S",
                   help="rows of results.csv every S seconds (a whole number of steps); with --step "
                        "auto the grid the steps land on")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--jacobi", dest="algorithm", action="store_const", const="jacobi",
                   help="all FMUs step in parallel from the same inputs (default, libcosim's)")
    g.add_argument("--gauss-seidel", dest="algorithm", action="store_const", const="gauss-seidel",
                   help="FMUs step one after the other in dependency order (fmpy engine)")
    p.set_defaults(algorithm="jacobi")
    p.add_argument("--out", type=folder, metavar="DIR", help="output folder (default: results/<scenario>)")
    p.set_defaults(func=run)


def run(args) -> int:
    get_engine(args.engine).check(args.algorithm)
    if args.tolerance is not None:  # before the scenario is bound (and its FMUs built)
        check_tolerance(args.tolerance)
    scenario = case_scenario(args.scenario, args.rao)
    auto = wants_auto_step(scenario, args.step)
    if args.tolerance is not None and not auto:
        raise RockisoError(f"--tolerance {args.tolerance!r}: only with --step auto")
    fmus = None
    if args.fmi == 3:
        if args.engine != "fmpy":
            raise RockisoError(f"--fmi 3 --engine {args.engine}: the {args.engine} engine runs FMI 2.0 "
                               f"FMUs only; use --engine fmpy")
        if scenario.is_archive:
            raise RockisoError(f"--fmi 3: {args.scenario} is an .ssp, which runs the FMUs it holds; "
                               f"export it with 'rockiso export --fmi 3' for FMI 3.0 ones")

        fmus = built_fmus(args.fmu_dir, fmi=3, names={c.model_identifier for c in scenario.components})
    bound = prepare(scenario, stop_time=args.stop_time,
                    step=args.output_interval if auto else args.step, sets=args.set,
                    fmus=fmus, fmu_dir=args.fmu_dir)
    tolerance = auto_tolerance(bound, args.tolerance) if auto else None
    output_interval = None if auto else args.output_interval
    out = Path(args.out) if args.out else Path("results") / safe_file_name(bound.scenario.name)
    if out.exists() and not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder")
    # the results are staged beside --out and swapped in: its parent must be writable
    check_writable_folder(out.resolve().parent, f"--out {out}")
    results = run_to_folder(bound, out, engine=args.engine, algorithm=args.algorithm, progress=True,
                            output_interval=output_interval, tolerance=tolerance)
    print(results.markdown())
    print("wrote " + ", ".join(str(out / name) for name in ("results.csv", "summary.json", "plot.png")))
    sys.stdout.flush()
    return 0
