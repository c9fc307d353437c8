"""``rockiso calibrate``: fit isolator parameters to the paper's experiment amplitudes."""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from .params import check_out_folder, folder, whole_number
from ..errors import RockisoError
from ..analysis.calibrate import Calibration, SearchOptions, calibrate, paper_targets
from ..scenario.values import parse_double
from ..scenario import parse_set, parse_value


def register(sub) -> None:
    p = sub.add_parser(
        "calibrate", help="fit isolator parameters to the paper's four experiments (monolithic model)",
        description="Fit named parameters of the full mechanism by least squares on ln(model/target) "
        "to the paper's four amplitudes (T = 12 s and 3 s, 15 and 3 deg) on the monolithic model "
        "(rockiso simulate's protocol): to its experimental amplitudes and, separately, to its "
        "theoretical ones. The search covers the bounds with a scrambled Sobol sample (seeded: "
        "deterministic), then runs local least-squares fits from its best points that lie apart, and "
        "reports how many and how far their optima spread. Prints what was fitted, to which numbers, the residual of every target, and flags a "
        "fit with a parameter at a bound as not physical. --out DIR writes <target>.ssv (an SSP "
        "parameter set for the isolator), a ready scenario calibrated-<target>/ (the T = 12 s, 15 deg "
        "experiment bound to it), calibration.json, calibration.md and calibration.png.")
    p.add_argument("--params", default="h,c,mu", metavar="NAME,NAME,...",
                   help="the isolator parameters to fit (default h,c,mu)")
    p.add_argument("--target", choices=("experiment", "theory", "both"), default="both",
                   help="which of the paper's numbers to fit (default both, separately)")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI",
                   help="search range of a fitted parameter, SI units (defaults: h from h_c to h_c + 0.1 m, "
                        "c 0:1000 N s/m, mu 0:0.01, c_t 0:10, c_paper 0:100, k 0:5000, m0 1:100)")
    p.add_argument("--set", action="append", default=[], metavar="isolator.PARAM=VALUE",
                   help="a fixed isolator parameter, e.g. --set isolator.k=300 (repeatable)")
    d = SearchOptions()
    p.add_argument("--periods", type=whole_number, default=d.periods, metavar="N",
                   help=f"periods simulated per experiment, the last 5 measured (default {d.periods})")
    p.add_argument("--workers", type=whole_number, default=None, metavar="N",
                   help="processes for the four experiments of an evaluation (default: min(4, cores))")
    g = p.add_argument_group("search")
    g.add_argument("--samples", type=whole_number, default=None, metavar="N",
                   help="points of the global stage's scrambled Sobol sample (default 2^m >= 16 per fitted "
                        "parameter: 64 for three)")
    g.add_argument("--starts", type=whole_number, default=d.starts, metavar="N",
                   help=f"local least-squares fits from the best sampled points that lie apart (default {d.starts})")
    g.add_argument("--seed", type=whole_number, default=d.seed, metavar="N",
                   help=f"the Sobol sample's seed: the same seed gives the same fit (default {d.seed})")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=folder, metavar="DIR", help="write the parameter sets, scenarios and report into DIR")
    p.set_defaults(func=run)


def _bounds(items) -> dict:
    out = {}
    for text in items:
        name, sep, rng = text.partition("=")
        parts = rng.split(":")
        try:
            lo, hi = (parse_double(x) for x in parts)
        except ValueError:
            raise RockisoError(f"--bounds {text!r}: expected NAME=LO:HI with numbers, e.g. --bounds h=-0.05:0.01") from None
        if not sep or not name.strip():
            raise RockisoError(f"--bounds {text!r}: expected NAME=LO:HI")
        out[name.strip()] = (lo, hi)
    return out


def _fixed(items) -> dict:
    out = {}
    for text in items:
        comp, name, value = parse_set(text)
        if comp != "isolator":
            raise RockisoError(f"--set {text!r}: only isolator parameters (isolator.PARAM=VALUE)")
        try:
            out[name] = parse_value("Real", value)
        except ValueError as exc:
            raise RockisoError(f"--set {text!r}: {value!r} is {exc}") from None
    return out


class _Progress:
    def __init__(self, name: str):
        self.name, self.on = name, sys.stderr.isatty()

    def __call__(self, n: int, err: float, stage: str = "") -> None:
        if self.on:
            sys.stderr.write(f"\rcalibrate ({self.name}): {stage + ', ' if stage else ''}evaluation {n}, "
                             f"rms log error {err:.4f}    ")
            sys.stderr.flush()

    def close(self) -> None:
        if self.on:
            sys.stderr.write("\n")
            sys.stderr.flush()


#: calibrate's result set: per target an .ssv and a scenario folder (16 kB each), calibration.json,
#: .md and .png (a plot like paper's, whose whole set is 241 kB): 2 MiB leaves room
CALIBRATE_BYTES = 2 << 20


def run(args) -> int:
    names = [n.strip() for n in args.params.split(",") if n.strip()]
    bounds, fixed = _bounds(args.bounds), _fixed(args.set)
    # the limits are SearchOptions' own: the same numbers refused here and by calibrate()
    options = SearchOptions(samples=args.samples, starts=args.starts, seed=args.seed, periods=args.periods,
                            workers=args.workers if args.workers is not None else min(4, os.cpu_count() or 1))
    out = Path(args.out) if args.out else None
    if out is not None:
        check_out_folder(out, need=CALIBRATE_BYTES, what="the calibration's files and scenarios")
    which = ("experiment", "theory") if args.target == "both" else (args.target,)
    fits = {}
    for w in which:
        progress = _Progress(w)
        try:
            fits[w] = calibrate(paper_targets(w), names, bounds=bounds, fixed=fixed, name=w, options=options,
                                progress=progress)
        finally:
            progress.close()
    if out is not None:
        try:
            paths = Calibration(fits).write(out)
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write the results: {exc.strerror or exc}") from None
    if args.json:
        sys.stdout.write(json.dumps(Calibration(fits).summary(), indent=2, allow_nan=False) + "\n")
    else:
        print(Calibration(fits).markdown())
        if out is not None:
            print(f"wrote {len(paths)} files into {out}: "
                  + ", ".join(sorted({p.relative_to(out).parts[0] for p in paths.values()})))
    sys.stdout.flush()
    return 0
