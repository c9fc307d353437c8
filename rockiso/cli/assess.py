"""``rockiso assess``: a scenario's isolator over a whole sea state: several seeds, hours each."""
from __future__ import annotations

import sys
from pathlib import Path

from .batch import add_batch_options, batch_options
from .params import add_rao_option, case_scenario, finite_float, folder, warn_travel_limit, whole_number
from ..errors import RockisoError


def add_ensemble_options(p, seeds_default: int, what: str) -> None:
    """The options ``assess`` and ``design`` share: duration, seeds, step, sets, the batch's options."""
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..analysis.assess import DEFAULT_STEP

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
    add_rao_option(p)
    p.add_argument("--fmu-dir", type=folder, metavar="DIR", help="folder the FMUs are built into (see rockiso run)")
    add_batch_options(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")


def register(subparsers) -> None:
    # imported here, not at the top: start-up time (the command line imports every command's module)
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


def ensemble(args):
    """The Ensemble of ``--duration``, ``--seeds`` and ``--step``."""
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..analysis.assess import Ensemble

    return Ensemble(args.duration, args.seeds, args.step)


def scenario_and_out(args, command: str):
    """The scenario ``assess`` or ``design`` runs, bound to its FMUs (``--fmu-dir``), its checked
    output folder (default results/<command>-<scenario>: a folder, or nothing yet, whose nearest
    ancestor is writable) and the batch's options."""
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..files import check_writable_folder
    from ..run import prepare
    from ..scenario.archive import safe_file_name

    scn = case_scenario(args.scenario, args.rao)
    out = Path(args.out) if args.out else Path("results") / f"{command}-{safe_file_name(scn.name)}"
    options = batch_options(args, out)
    if out.exists() and not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder")
    check_writable_folder(out, f"--out {out}")
    return prepare(scn, fmu_dir=args.fmu_dir), out, options


def run(args) -> int:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..analysis.assess import assess
    from ..files import json_bytes

    warn_travel_limit(args.travel_limit)
    bound, out, options = scenario_and_out(args, "assess")
    # an interruption (SweepInterrupted) is the command line's: rockiso.cli says what was kept, 130/143
    a = assess(bound, ensemble=ensemble(args), sets=args.set, travel_limit_deg=args.travel_limit,
               options=options)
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
