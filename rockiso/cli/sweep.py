"""``rockiso sweep``: one scenario over a grid of parameter values, in parallel."""
from __future__ import annotations

import sys
from pathlib import Path

from .batch import add_batch_options, batch_options
from .params import case_scenario, folder
from .run import add_scenario_options
from ..run import prepare
from ..scenario.archive import safe_file_name
from ..sweep.cases import make_cases, parse_axis
from ..sweep.runner import run_sweep
from ..sweep.store import check_out


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="run a scenario over a grid of parameter values (process pool or Dask)",
        description="Run SCENARIO once per case: every combination of the --param values (or, with "
                    "--zip, the i-th value of each together). Writes DIR/sweep.csv (one row per case: "
                    "the swept values and each output's steady amplitude, rms, peak and reduction), "
                    "DIR/sweep.json and DIR/sweep.png (--metric against the first --param). sweep.csv "
                    "grows case by case as they finish; the same command run again resumes, running "
                    "only the cases missing or failed there. A case whose worker dies is run once more, "
                    "then recorded as failed. Exit code 0: every case ran; 1: some failed; 2: an error "
                    "(nothing ran, or the workers were gone); 130: interrupted (Ctrl-C), 143: terminated (SIGTERM).")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario name, folder or .ssp")
    p.add_argument("--param", action="append", default=[], required=True,
                   metavar="COMPONENT.PARAMETER=V1,V2,...|START:STOP:COUNT",
                   help="a swept parameter, e.g. --param isolator.k=100,200,300,400 (repeatable)")
    p.add_argument("--zip", action="store_true", help="pair the axes' values instead of the full grid")
    add_scenario_options(p)
    add_batch_options(p)
    p.add_argument("--metric", metavar="OUTPUT:FIGURE",
                   help="what sweep.png shows, e.g. isolator.phi:steady_amplitude "
                        "(default: isolator.phi:reduction)")
    p.add_argument("--out", type=folder, metavar="DIR", help="output folder (default: results/sweep-<scenario>)")
    p.set_defaults(func=run)


def run(args) -> int:
    axes = [parse_axis(t) for t in args.param]
    mode = "zip" if args.zip else "grid"
    scn = case_scenario(args.scenario, args.rao)
    out = Path(args.out) if args.out else Path("results") / f"sweep-{safe_file_name(scn.name)}"
    options = batch_options(args, out)
    check_out(out)  # what can be checked before the FMUs are built, first
    make_cases(axes, mode)
    bound = prepare(scn, stop_time=args.stop_time, step=args.step, sets=args.set, fmu_dir=args.fmu_dir)
    # an interruption (SweepInterrupted) is the command line's: rockiso.cli says what was kept, 130/143
    res = run_sweep(bound, axes, mode=mode, metric=args.metric, options=options)
    print(res.markdown())
    print("wrote " + ", ".join(str(p) for p in res.paths.values()))
    if res.failed:
        print(f"rockiso sweep: error: {len(res.failed)} of {len(res.rows)} cases failed (see the "
              f"error column of {res.paths['sweep.csv']}; the same command runs them again)", file=sys.stderr)
        return 1
    return 0
