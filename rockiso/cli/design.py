"""``rockiso design``: the isolator parameters for which a sea state's assessment holds."""
from __future__ import annotations

import sys

from .params import finite_float, folder, warn_travel_limit
from ..analysis.design import (DEFAULT_DESIGN_SEEDS, DEFAULT_THRESHOLD, DEFAULT_TRAVEL_LIMIT_DEG,
                               DEFAULT_TRAVEL_PROBABILITY, design)
from ..scenario import DEFAULT_SCENARIO
from .assess import add_ensemble_options, ensemble, scenario_and_out
from ..files import json_bytes


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "design", help="search isolator parameters for which a whole sea state's assessment holds",
        description="Assess SCENARIO at every point of a grid of isolator parameters (--vary, repeatable: "
                    "isolator.dh is the load height as an offset h - h_c from the critical height, in m; any "
                    "other Real parameter of the isolator by its name) with --seeds sea realisations each. A "
                    "point is inside the region when, for every seed, the rms reduction over the first 600 s "
                    "and over --duration are at least --threshold, and the fitted probability that one sea state "
                    "takes |psi| beyond --travel-limit is at most --travel-probability. A recommended point on "
                    "the grid's edge says which way to extend the grid. "
                    "Writes DIR/design.json, design.csv (one row per design point), design.png (the map), "
                    "design.md (with the margin of the recommended design to the region's edge), "
                    "recommended.ssv (the isolator's parameter set) and scenario/ (the scenario with it), "
                    "and the sweep's sweep.csv, kept case by case: run again, it resumes.")
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, metavar="SCENARIO",
                   help=f"scenario name, folder or .ssp (default: {DEFAULT_SCENARIO})")
    p.add_argument("--vary", action="append", default=[], required=True,
                   metavar="isolator.PARAMETER=V1,V2,...|START:STOP:COUNT",
                   help="a varied isolator parameter, e.g. --vary isolator.dh=0:1e-4:5 --vary "
                        "isolator.c_t=0,0.003,0.01 (repeatable: the grid of all combinations)")
    p.add_argument("--threshold", type=finite_float, default=DEFAULT_THRESHOLD, metavar="R",
                   help=f"the reduction (a fraction) both figures must reach for every seed (default {DEFAULT_THRESHOLD:g})")
    p.add_argument("--travel-limit", type=finite_float, default=DEFAULT_TRAVEL_LIMIT_DEG, metavar="DEG",
                   help=f"the mechanism's travel [deg] (default {DEFAULT_TRAVEL_LIMIT_DEG:g})")
    p.add_argument("--travel-probability", type=finite_float, default=DEFAULT_TRAVEL_PROBABILITY, metavar="P",
                   help=f"the largest fitted probability that one sea state takes |psi| beyond --travel-limit "
                        f"(default {DEFAULT_TRAVEL_PROBABILITY:g}: the 3 h maximum's 90 %% fractile within the "
                        f"travel; docs/operability.md)")
    add_ensemble_options(p, DEFAULT_DESIGN_SEEDS, " per design point: a grid multiplies the cost; check the "
                                                  "recommendation with rockiso assess")
    p.add_argument("--out", type=folder, metavar="DIR", help="output folder (default: results/design-<scenario>)")
    p.set_defaults(func=run)


def run(args) -> int:
    warn_travel_limit(args.travel_limit)
    bound, out, options = scenario_and_out(args, "design")
    # an interruption (SweepInterrupted) is the command line's: rockiso.cli says what was kept, 130/143
    d = design(bound, args.vary, ensemble=ensemble(args), sets=args.set, threshold=args.threshold,
               travel_limit_deg=args.travel_limit, travel_probability=args.travel_probability, options=options)
    if args.json:
        sys.stdout.write(json_bytes(d.summary()).decode() + "\n")
    else:
        print(d.markdown().rstrip())
        print("wrote " + ", ".join(str(p) for p in d.paths.values() if "scenario/" not in str(p))
              + (f", {out / 'scenario'}/" if d.recommended is not None else ""))
    return 0 if d.recommended is not None else 1
