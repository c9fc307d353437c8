"""``rockiso assess``: a scenario's isolator over a whole sea state: several seeds, hours each."""
from __future__ import annotations

import sys
from pathlib import Path

from .params import finite_float, folder, whole_number
from ..errors import RockisoError


def add_ensemble_options(p, seeds_default: int, what: str) -> None:
    """The options ``assess`` and ``design`` share: duration, seeds, step, sets, executor, output."""
    from ..analysis.assess import DEFAULT_STEP
    from ..sweep.options import DEFAULT_WORKER_TIMEOUT

    p.add_argument("--duration", default="3h", metavar="T",
                   help="length of each run: seconds, or with a unit (10800, 180min, 3h; default 3h, one "
                        "short-term sea state); at least the sea's peak period")
    p.add_argument("--seeds", type=whole_number, default=seeds_default, metavar="N",
                   help=f"independent sea realisations (the SeaWave's seed: the scenario's own, then the "
                        f"next ones; default {seeds_default}{what})")
    p.add_argument("--step", type=finite_float, default=DEFAULT_STEP, metavar="H",
                   help=f"communication step [s] (default {DEFAULT_STEP:g}: ten times fewer steps than the "
                        f"scenarios' 10 ms, the reduction within 1e-3 points of 0.05 s)")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                   help="override a parameter, e.g. --set isolator.c_t=0.01 (repeatable)")
    p.add_argument("--fmu-dir", type=folder, metavar="DIR", help="folder the FMUs are built into (see rockiso run)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local worker processes (default) or a Dask cluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (default: a local cluster)")
    p.add_argument("--workers", type=whole_number, metavar="N", help="worker processes (default: the cores)")
    p.add_argument("--restart", action="store_true",
                   help="run every case again instead of resuming the sweep.csv in DIR")
    p.add_argument("--worker-timeout", type=finite_float, metavar="S", default=DEFAULT_WORKER_TIMEOUT,
                   help=f"stop when no worker has been alive for S seconds (default {DEFAULT_WORKER_TIMEOUT:g})")
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")


def register(subparsers) -> None:
    from ..analysis.assess import DEFAULT_SEEDS
    from ..scenario import DEFAULT_SCENARIO

    p = subparsers.add_parser(
        "assess", help="the isolator over a whole sea state: several seeds of hours each, and a verdict",
        description="Run SCENARIO (an irregular sea) --seeds times for --duration each, with independent "
                    "sea realisations, on worker processes or Dask, and report per platform angle the "
                    "distribution over the seeds of the rms reduction (full duration and first 600 s), the "
                    "maximum |psi| and |phi| (median, P90, most probable maximum from a Gumbel fit to block "
                    "maxima), the drift fraction (phi's variance below the sea's band), how long two runs "
                    "1e-9 rad apart agree, and a verdict: holds, degrades or drifts. Writes DIR/assess.json, "
                    "assess.csv (one row per seed), assess.md, assess.png and the sweep's sweep.csv, kept seed "
                    "by seed: run again, it resumes.")
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help=f"scenario name, folder or .ssp (default: {DEFAULT_SCENARIO})")
    add_ensemble_options(p, DEFAULT_SEEDS, ": enough for a stable median and a P10/P90 inside the seeds' range")
    from ..analysis.assess import DEFAULT_TRAVEL_LIMIT_DEG

    p.add_argument("--travel-limit", type=finite_float, default=DEFAULT_TRAVEL_LIMIT_DEG, metavar="DEG",
                   help=f"the mechanism's travel [deg]: how many seeds take max |psi| beyond it, and the "
                        f"fitted probability that one sea state does (default {DEFAULT_TRAVEL_LIMIT_DEG:g})")
    p.add_argument("--out", type=folder, metavar="DIR", help="output folder (default: results/assess-<scenario>)")
    p.set_defaults(func=run)


def ensemble_kwargs(args) -> dict:
    from .sweep import _case_progress, _log

    if args.executor != "dask" and args.scheduler:
        raise RockisoError("--scheduler needs --executor dask")
    return dict(duration=args.duration, seeds=args.seeds, sets=args.set, step=args.step, executor=args.executor,
                workers=args.workers, scheduler=args.scheduler, fmu_dir=args.fmu_dir, restart=args.restart,
                progress=_case_progress(), on_event=_log, worker_timeout=args.worker_timeout)


def scenario_and_out(args, command: str):
    """The scenario ``assess`` or ``design`` runs and its checked output folder (default
    results/<command>-<scenario>): a folder, or nothing yet, whose nearest ancestor is writable."""
    from ..files import check_writable_folder
    from ..run import load
    from ..scenario.archive import safe_file_name

    scn = load(args.scenario)
    out = Path(args.out) if args.out else Path("results") / f"{command}-{safe_file_name(scn.name)}"
    if out.exists() and not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder")
    check_writable_folder(out, f"--out {out}")
    return scn, out


def run(args) -> int:
    from ..analysis.assess import assess
    from ..sweep.options import SweepInterrupted
    from ..files import json_bytes
    from . import INTERRUPTED

    kw = ensemble_kwargs(args)
    scn, out = scenario_and_out(args, "assess")
    try:
        a = assess(scn, out=out, travel_limit_deg=args.travel_limit, **kw)
    except SweepInterrupted as exc:
        print(f"rockiso assess: {exc.message}", file=sys.stderr)
        return INTERRUPTED
    if args.json:
        sys.stdout.write(json_bytes(a.summary()).decode() + "\n")
    else:
        print(a.markdown().split("\nMethods:")[0].rstrip())
        print("wrote " + ", ".join(str(p) for p in a.paths.values()))
    if a.failed:
        print(f"rockiso assess: error: {len(a.failed)} of {len(a.rows)} seeds failed (see {out / 'assess.csv'}; "
              f"the same command runs them again)", file=sys.stderr)
        return 1
    return 0
