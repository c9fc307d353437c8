"""Bin a record of sea states (one line per sea state: time; Hs [m]; Tz [s]) into the scatter
diagram rockiso ships, ``ndbc-44007-hs-tz.csv``: occurrences per (Hs, Tz) cell, Hs in 0.5 m and Tz
in 1 s bins (each bin holds its lower edge: [0, 0.5) m, [2, 3) s, ...), rows and columns at the
bins' centres.

    python rockiso/data/make_scatter.py A.txt > rockiso/data/ndbc-44007-hs-tz.csv

``A.txt`` is dataset A of the OMAE 2019 benchmark for environmental contours
(github.com/ec-benchmark-organizers/ec-benchmark, datasets/A.txt, commit a1561fe). No module
imports this script; it says how the shipped table was made.
"""
from __future__ import annotations

import sys

import numpy as np

HS_BIN = 0.5  # m
TZ_BIN = 1.0  # s
HEADER = """\
# rockiso scatter diagram: occurrences of sea states per (Hs, Tz) cell; rows Hs [m], columns Tz [s], at the bins' centres
# source: NDBC station 44007 (off the coast of Maine, US, North Atlantic), hourly significant wave height and
#   zero-up-crossing period 1996-2005, 82,805 sea states: dataset A of the OMAE 2019 benchmarking exercise for
#   environmental contours (Haselsteiner et al., OMAE2019-96523; Ocean Engineering 236 (2021) 109504),
#   github.com/ec-benchmark-organizers/ec-benchmark datasets/A.txt (commit a1561fe); data owned by NOAA's NDBC
#   (www.ndbc.noaa.gov), whose terms of use apply
# bins: Hs {hs:g} m and Tz {tz:g} s wide, each holding its lower edge; made by rockiso/data/make_scatter.py
"""


def scatter(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.genfromtxt(path, delimiter=";", skip_header=1, usecols=(1, 2))
    hs, tz = d[:, 0], d[:, 1]
    if not np.isfinite(d).all():
        raise SystemExit(f"{path}: a non-finite Hs or Tz")
    he = np.arange(0.0, np.floor(hs.max() / HS_BIN) * HS_BIN + 1.5 * HS_BIN, HS_BIN)
    te = np.arange(np.floor(tz.min() / TZ_BIN) * TZ_BIN, np.floor(tz.max() / TZ_BIN) * TZ_BIN + 1.5 * TZ_BIN, TZ_BIN)
    counts, _, _ = np.histogram2d(hs, tz, [he, te])
    assert counts.sum() == len(hs)
    return 0.5 * (he[:-1] + he[1:]), 0.5 * (te[:-1] + te[1:]), counts.astype(int)


def main(argv: list[str]) -> int:
    hs, tz, counts = scatter(argv[1])
    out = [HEADER.format(hs=HS_BIN, tz=TZ_BIN).rstrip("\n"),
           "Hs [m] \\ Tz [s]," + ",".join(f"{t:g}" for t in tz)]
    out += [f"{h:g}," + ",".join(str(c) for c in row) for h, row in zip(hs, counts)]
    sys.stdout.write("\n".join(out) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
