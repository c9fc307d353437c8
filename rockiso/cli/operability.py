"""``rockiso operability``: the share of the time a payload stays within its limits over a scatter
diagram, with the isolator and rigidly mounted."""
from __future__ import annotations

import sys
import time

from ..errors import RockisoError
from .batch import add_batch_options, batch_options, event_log
from .params import add_rao_option, case_scenario, finite_float, folder, warn_travel_limit, whole_number


def register(subparsers) -> None:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..analysis.operability import (COARSE, DEFAULT_MAX_DECK_ROLL_DEG, DEFAULT_SEEDS, DEFAULT_TRAVEL_PROBABILITY,
                                        LIMITS)
    from ..analysis.assess import DEFAULT_STEP, DEFAULT_TRAVEL_LIMIT_DEG
    from ..analysis.scatter import BUNDLED_NAME
    from ..scenario import DEFAULT_SCENARIO

    p = subparsers.add_parser(
        "operability", help="the share of the time the payload stays within its limits over a scatter diagram",
        description="Run every sea state of a wave scatter diagram (--scatter) with --seeds realisations of "
                    "--duration each (per heading with --headings), on worker processes or Dask (resumable), "
                    "and report per cell the short-term statistics of deck and payload and whether the payload "
                    "stays within every --limit (and the travel, --travel-probability), with the isolator and "
                    "rigidly mounted; the operability is the share of the time it does. Writes "
                    "DIR/operability.json, .csv (one row per cell), .md, .png (the scatter diagram marked) "
                    "and the sweep's sweep.csv, kept case by case: run again, it resumes. Prints the study's "
                    "cost before it starts (docs/operability.md).")
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help=f"scenario name, folder or .ssp with an irregular sea (default: {DEFAULT_SCENARIO})")
    p.add_argument("--scatter", default=BUNDLED_NAME, metavar="FILE",
                   help=f"the wave scatter diagram: a CSV (Hs rows x Tz or Tp columns, docs/operability.md) from "
                        f"any folder, or '{BUNDLED_NAME}' (default: NDBC 44007 off Maine, 82,805 sea states)")
    p.add_argument("--limit", action="append", default=[], metavar="NAME=VALUE",
                   help="a limit of the payload (repeatable; at least one): " + ", ".join(
                       f"{k} ({what}, {unit})" for k, (what, unit) in LIMITS.items()))
    p.add_argument("--travel-probability", type=finite_float, default=DEFAULT_TRAVEL_PROBABILITY, metavar="P",
                   help=f"the largest probability that a sea state takes |psi| beyond --travel-limit for the cell "
                        f"to count as operable with the isolator (default {DEFAULT_TRAVEL_PROBABILITY:g}: the 3 h "
                        f"maximum's 90 %% fractile within the travel)")
    p.add_argument("--travel-limit", type=finite_float, default=DEFAULT_TRAVEL_LIMIT_DEG, metavar="DEG",
                   help=f"the mechanism's travel [deg] (default {DEFAULT_TRAVEL_LIMIT_DEG:g})")
    p.add_argument("--max-deck-roll", type=finite_float, default=DEFAULT_MAX_DECK_ROLL_DEG, metavar="DEG",
                   help=f"the deck's most probable roll beyond which a cell is reported beyond the RAO's linear "
                        f"range (default {DEFAULT_MAX_DECK_ROLL_DEG:g})")
    p.add_argument("--duration", default="3h", metavar="T",
                   help="the sea state's duration, which the maxima and the travel's probability are stated over "
                        "(10800, 180min, 3h; default 3h)")
    p.add_argument("--run-duration", metavar="T",
                   help="the length of each run, if shorter than --duration (the maxima then by Rice's formula "
                        "from the run's sigma and zero-up-crossing period)")
    p.add_argument("--seeds", type=whole_number, default=DEFAULT_SEEDS, metavar="N",
                   help=f"sea realisations per cell (default {DEFAULT_SEEDS})")
    p.add_argument("--coarse", action="store_true",
                   help=f"a first look: {COARSE['seeds']} seeds of {COARSE['run_duration'] / 60:g} min a cell "
                        f"(docs/operability.md states its error against the full study)")
    p.add_argument("--gamma", default="scenario", metavar="G",
                   help="the JONSWAP peak enhancement of every cell: 'scenario' (default), 'dnv' (DNV-RP-C205's "
                        "gamma(Hs, Tp)) or a number; a Tz column is turned into Tp with it")
    p.add_argument("--headings", metavar="DEG,...|all",
                   help="wave headings [deg] to run every cell at, e.g. 90,135, or 'all': every heading of the "
                        "ship's RAO table; default: the scenario's own")
    add_rao_option(p)
    p.add_argument("--step", type=finite_float, default=DEFAULT_STEP, metavar="H",
                   help=f"communication step [s] (default {DEFAULT_STEP:g})")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                   help="override a parameter, e.g. --set isolator.c_t=0.01 (repeatable)")
    p.add_argument("--fmu-dir", type=folder, metavar="DIR", help="folder the FMUs are built into (see rockiso run)")
    add_batch_options(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of tables")
    p.add_argument("--out", type=folder, metavar="DIR",
                   help="output folder (default: results/operability-<scenario>-<scatter>)")
    p.set_defaults(func=run)


def _headings(text):
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..scenario.values import parse_double

    if text is None:
        return None
    if str(text).strip() == "all":
        return "all"
    out = []
    for part in str(text).split(","):
        try:
            v = parse_double(part)
        except ValueError as exc:
            raise RockisoError(f"--headings {text!r}: {part.strip()!r} is not a number ({exc}); valid is a list of "
                               f"headings in deg, e.g. 90,135") from None
        if not -360 <= v <= 360:
            raise RockisoError(f"--headings {text!r}: {v:g}; valid is -360 <= heading <= 360 deg")
        out.append(float(v))
    if len(set(out)) != len(out):
        raise RockisoError(f"--headings {text!r}: a heading is given twice")
    return tuple(out)


def _gamma(text):
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..scenario.values import parse_double

    if text in ("scenario", "dnv"):
        return text
    try:
        return float(parse_double(text))
    except ValueError:
        raise RockisoError(f"--gamma {text!r}: valid is 'scenario', 'dnv' or a number 1 <= gamma <= 7") from None


def eta_progress(stream=None, every: float = 10.0):
    """progress(done, total) telling the cases done, the time elapsed and an estimate of what remains
    (from the rate of the cases this run finished, not the resumed ones): a line every ``every`` s,
    and the last one."""
    out = stream or sys.stderr
    state = {"t0": None, "done0": 0, "last": -1e9}

    def show(done: int, total: int) -> None:
        now = time.monotonic()
        if state["t0"] is None:
            state["t0"], state["done0"] = now, done
        if done < total and now - state["last"] < every:
            return
        state["last"] = now
        elapsed = now - state["t0"]
        ran = done - state["done0"]
        left = "" if ran <= 0 or done >= total else \
            f", about {_clock(elapsed / ran * (total - done))} left"
        out.write(f"rockiso operability: {done} of {total} cases done, {_clock(elapsed)} elapsed{left}\n")
        out.flush()
    return show


def _clock(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600} h {s % 3600 // 60:02d} min" if s >= 3600 else f"{s // 60} min {s % 60:02d} s"


def run(args) -> int:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from pathlib import Path

    from ..analysis.assess import parse_duration
    from ..analysis.operability import COARSE, Criteria, Study, operability, parse_limits
    from ..analysis.scatter import read_scatter
    from ..files import check_writable_folder, json_bytes
    from ..run import prepare
    from ..scenario.archive import safe_file_name

    limits = parse_limits(args.limit)
    criteria = Criteria(travel_probability=args.travel_probability, travel_limit_deg=args.travel_limit,
                        max_deck_roll_deg=args.max_deck_roll, **limits).checked()
    scatter = read_scatter(args.scatter)
    seeds, run_duration = args.seeds, args.run_duration
    if args.coarse:
        if run_duration is not None:
            raise RockisoError("--coarse sets the runs' length; give --coarse or --run-duration, not both")
        seeds, run_duration = COARSE["seeds"], COARSE["run_duration"]
    study = Study(duration=parse_duration(args.duration),
                  run_duration=None if run_duration is None else parse_duration(run_duration, "--run-duration"),
                  seeds=seeds, step=args.step, gamma=_gamma(args.gamma), headings=_headings(args.headings)).checked()
    warn_travel_limit(args.travel_limit)
    scn = case_scenario(args.scenario, args.rao)
    out = Path(args.out) if args.out else \
        Path("results") / f"operability-{safe_file_name(scn.name)}-{safe_file_name(scatter.name)}"
    options = batch_options(args, out)
    options = type(options)(**{**options.__dict__, "progress": eta_progress(), "events": event_log("operability")})
    if out.exists() and not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder")
    check_writable_folder(out, f"--out {out}")

    def cost(estimate) -> None:
        print(f"rockiso operability: {estimate.line()}", file=sys.stderr, flush=True)

    # an interruption (SweepInterrupted) is the command line's: rockiso.cli says what was kept, 130/143
    op = operability(prepare(scn, fmu_dir=args.fmu_dir), scatter, criteria, study=study, sets=args.set,
                     options=options, cost=cost)
    if args.json:
        sys.stdout.write(json_bytes(op.summary()).decode() + "\n")
    else:
        print(op.markdown().split("\nMethods:")[0].rstrip())
        print("wrote " + ", ".join(str(p) for p in op.paths.values()))
    failed = [c for c in op.cells if c.status == "failed"]
    if failed:
        print(f"rockiso operability: error: {len(failed)} of {len(op.cells)} cells could not be simulated (see "
              f"{out / 'operability.md'}; the same command runs their failed seeds again)", file=sys.stderr)
        return 1
    return 0
