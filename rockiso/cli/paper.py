"""``rockiso paper``: reproduce the paper's figures and tables with the corrected physics."""
from __future__ import annotations

from pathlib import Path

from .params import check_out_folder, check_periods, finite_float, folder, whole_number
from ..errors import RockisoError
from ..analysis.paper import reproduce

#: the largest damping ratio of the frequency-response figure: far overdamped (the curve is flat by 10)
MAX_ZETA = 10.0
#: bytes the result set needs on its disk: 241 kB measured (four PNGs, report.md, report.json), times 4
PAPER_BYTES = 1 << 20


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
    p.add_argument("--out", type=folder, metavar="DIR", default="results/paper", help="output folder (default results/paper)")
    p.set_defaults(func=run)


def run(args) -> int:
    if not 0 < args.zeta <= MAX_ZETA:
        raise RockisoError(f"--zeta = {args.zeta:g} is out of range: valid is 0 < zeta <= {MAX_ZETA:g} (a damping "
                           f"ratio; the paper's figures take 0.02-0.4)")
    check_periods(args.periods)
    out = Path(args.out)
    check_out_folder(out, need=PAPER_BYTES, what="the figures and the report")
    result = reproduce(zeta=args.zeta, periods=args.periods)
    try:
        paths = result.write(out)
    except OSError as exc:
        raise RockisoError(f"--out {out}: cannot write the results: {exc.strerror or exc}") from None
    print(result.markdown())
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
