"""``rockiso sweep``: one scenario over a grid of parameter values, in parallel."""
from __future__ import annotations

import sys
from pathlib import Path

from .run import add_scenario_options
from .params import folder, finite_float, whole_number
from ..errors import RockisoError
from ..progress import progress_bar
from ..quantities import display, is_angle
from ..sweep.options import DEFAULT_WORKER_TIMEOUT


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
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or a Dask cluster")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: a local cluster)")
    p.add_argument("--workers", type=whole_number, metavar="N", help="worker processes (default: the cores)")
    p.add_argument("--metric", metavar="OUTPUT:FIGURE",
                   help="what sweep.png shows, e.g. isolator.phi:steady_amplitude "
                        "(default: isolator.phi:reduction)")
    p.add_argument("--out", type=folder, metavar="DIR", help="output folder (default: results/sweep-<scenario>)")
    p.add_argument("--restart", action="store_true",
                   help="start over: run every case, replacing an earlier sweep.csv in DIR (default: resume it)")
    p.add_argument("--worker-timeout", type=finite_float, metavar="S", default=DEFAULT_WORKER_TIMEOUT,
                   help=f"stop (keeping the finished cases) when no worker has been alive for S seconds "
                        f"(default: {DEFAULT_WORKER_TIMEOUT:g})")
    p.set_defaults(func=run)


def _case_progress():
    """progress(done, total) for run_sweep, drawing rockiso's progress bar (on a terminal only)."""
    bar = {}

    def show(done: int, total: int) -> None:
        if "f" not in bar:
            bar["f"] = progress_bar(total, "cases")
        if bar["f"] is not None:
            bar["f"](done)
    return show


def _log(event) -> None:
    """What the user should hear while a sweep runs (the table comes at the end)."""
    if event.kind in ("retry", "resumed") or (event.kind == "failed" and "WorkerLost" in event.message):
        print(f"rockiso sweep: {event.message}", file=sys.stderr, flush=True)


def run(args) -> int:
    from . import INTERRUPTED
    from .. import signals
    from ..run import load
    from ..scenario.archive import safe_file_name
    from ..sweep.cases import parse_axis
    from ..sweep.options import SweepInterrupted
    from ..sweep.runner import run_sweep

    axes = [parse_axis(t) for t in args.param]
    if args.executor != "dask" and args.scheduler:
        raise RockisoError("--scheduler needs --executor dask")
    scn = load(args.scenario)
    out = Path(args.out) if args.out else Path("results") / f"sweep-{safe_file_name(scn.name)}"
    try:
        res = run_sweep(scn, axes, mode="zip" if args.zip else "grid", sets=args.set,
                        stop_time=args.stop_time, step=args.step, executor=args.executor,
                        workers=args.workers, scheduler=args.scheduler, fmu_dir=args.fmu_dir,
                        progress=_case_progress(), out=out, restart=args.restart, metric=args.metric,
                        worker_timeout=args.worker_timeout, on_event=_log)
    except SweepInterrupted as exc:
        print(f"rockiso sweep: {exc.message}", file=sys.stderr)
        return signals.EXIT_CODES.get(signals.received(), INTERRUPTED)  # 143 after SIGTERM
    metric = args.metric or res.default_metric()
    names = [a.name for a in axes]
    print(f"sweep of {res.scenario}: {len(res.rows)} cases, {res.executor} executor")
    print("  ".join(f"{n:>16s}" for n in names) + f"  {metric:>30s}")
    for r in res.rows:
        v = r.get(metric)
        if r["error"]:
            shown = "failed: " + r["error"]
        elif v is None:
            shown = "-"
        elif "reduction" in metric:
            shown = f"{100 * v:.2f} %"
        else:
            value, unit = display(v, res.metric_unit(metric))
            shown = f"{value:.4f} {unit}" if is_angle(res.metric_unit(metric)) else f"{value:.6g} {unit}".rstrip()
        print("  ".join(f"{r[n]:>16s}" for n in names) + f"  {shown:>30s}")
    print("wrote " + ", ".join(str(p) for p in res.paths.values()))
    if res.failed:
        print(f"rockiso sweep: error: {len(res.failed)} of {len(res.rows)} cases failed (see the "
              f"error column of {res.paths['sweep.csv']}; the same command runs them again)", file=sys.stderr)
        return 1
    return 0
