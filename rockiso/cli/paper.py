"""``rockiso paper``: reproduce the paper's figures and tables with the corrected physics."""
from __future__ import annotations

from pathlib import Path

from .params import finite_float, whole_number
from ..errors import RockisoError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "paper", help="reproduce the paper's results (statics, frequency response, experiments) as PNGs "
                      "and a report",
        description="Recompute the paper's results from the corrected models: statics.png (Fig. 3), "
                    "frequency_response.png (Figs. 5-8), damping.png (Fig. 7), experiments.png (the four "
                    "experiments and Fig. 12), report.md and report.json beside the paper's numbers.")
    p.add_argument("--zeta", type=finite_float, default=0.17,
                   help="damping ratio of the frequency-response figure (default 0.17)")
    p.add_argument("--periods", type=whole_number, default=40,
                   help="periods simulated per experiment; the last 5 are measured (default 40)")
    p.add_argument("--out", metavar="DIR", default="results/paper", help="output folder (default results/paper)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analysis.paper import report_markdown, reproduce
    from ..files import atomic_write_files

    if not args.zeta > 0:
        raise RockisoError(f"--zeta = {args.zeta} is out of range: valid is zeta > 0")
    if args.periods < 8:
        raise RockisoError(f"--periods = {args.periods} is out of range: valid is periods >= 8 "
                           "(3 ramp periods, then the last 5 measured)")
    report, files = reproduce(zeta=args.zeta, periods=args.periods)
    paths = atomic_write_files(Path(args.out), files)
    print(report_markdown(report))
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
