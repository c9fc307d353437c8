"""A wave scatter diagram: how often each sea state (Hs, and T_z or T_p) occurs on a route or at a
site, the long-term input of an operability study.

The file is the table as published (docs/operability.md): ``#`` lines are comments (the ones after
``# source:`` are kept as the table's provenance), then a header row whose first cell names the axes,
``Hs [m] \\ Tz [s]`` or ``Hs [m] \\ Tp [s]`` (the period the columns are), and the columns' periods;
then one row per Hs with its occurrences (counts or fractions: only their ratios matter). Every
number is read as an xs:double; a bad one is one line naming the file, the line, the column and
what is valid. rockiso ships one, :data:`BUNDLED` (NDBC 44007, off Maine: rockiso/data/README.md).
"""
from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RockisoError
from ..models.xsd_numbers import parse_double

__all__ = ["ScatterDiagram", "Cell", "read_scatter", "parse_scatter", "BUNDLED", "BUNDLED_NAME", "scatter_path"]

#: the scatter diagram rockiso ships (name -> file in rockiso/data)
BUNDLED_NAME = "ndbc-44007"
BUNDLED = Path(__file__).resolve().parent.parent / "data" / "ndbc-44007-hs-tz.csv"
#: a scatter diagram larger than this is refused before it is read (a published one is a few kB)
MAX_BYTES = 4 * 1024 * 1024
#: at most this many cells with an occurrence (each is a sea state to simulate, seeds times)
MAX_CELLS = 2000
_AXES = re.compile(r"^\s*hs\b.*?[\\/]\s*(tz|tp)\b", re.IGNORECASE)


@dataclass(frozen=True)
class Cell:
    """One sea state of the diagram: its row and column, Hs [m], the period of the table's kind
    [s] and its share of the time."""

    row: int
    col: int
    hs: float
    period: float
    probability: float
    occurrences: float


@dataclass
class ScatterDiagram:
    """Occurrences (rows: Hs, columns: the periods) of the sea states of a site or route."""

    hs: np.ndarray            # m, the rows' Hs (bin centres), increasing
    periods: np.ndarray       # s, the columns' periods, increasing
    kind: str                 # "Tz" or "Tp": what the columns are
    occurrences: np.ndarray   # (rows, columns), >= 0
    source: str = ""          # the provenance the file states
    path: str = ""
    name: str = ""

    @property
    def total(self) -> float:
        return float(self.occurrences.sum())

    @property
    def probability(self) -> np.ndarray:
        return self.occurrences / self.total

    def cells(self) -> list[Cell]:
        """The sea states that occur (occurrence > 0), rows then columns."""
        p = self.probability
        return [Cell(i, j, float(self.hs[i]), float(self.periods[j]), float(p[i, j]), float(self.occurrences[i, j]))
                for i in range(len(self.hs)) for j in range(len(self.periods)) if self.occurrences[i, j] > 0]

    def marginals(self) -> tuple[np.ndarray, np.ndarray]:
        """(occurrences per Hs row, occurrences per period column)."""
        return self.occurrences.sum(axis=1), self.occurrences.sum(axis=0)

    def as_dict(self) -> dict:
        return {"name": self.name, "path": self.path, "kind": self.kind, "hs_m": self.hs.tolist(),
                f"{self.kind.lower()}_s": self.periods.tolist(), "total": self.total,
                "cells": len(self.cells()), "source": self.source}


def scatter_path(text: str | Path) -> Path:
    """The file ``--scatter`` names: the bundled name, or a path (from any folder)."""
    if str(text) == BUNDLED_NAME:
        return BUNDLED
    return Path(text).expanduser()


def read_scatter(path: str | Path) -> ScatterDiagram:
    """The scatter diagram in ``path`` (or the bundled name), checked (module docstring)."""
    p = scatter_path(path)
    where = f"--scatter {path}"
    try:
        size = p.stat().st_size
        if not p.is_file():
            raise RockisoError(f"{where}: not a file; valid is a CSV scatter diagram (docs/operability.md) "
                               f"or '{BUNDLED_NAME}'")
        if size > MAX_BYTES:
            raise RockisoError(f"{where}: {size} bytes; valid is a table of at most {MAX_BYTES} bytes")
        raw = p.read_bytes()
    except OSError as exc:
        raise RockisoError(f"{where}: cannot be read ({exc.strerror or exc}); valid is a CSV scatter diagram "
                           f"(docs/operability.md) or '{BUNDLED_NAME}'") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise RockisoError(f"{where}: not UTF-8 text; valid is a CSV scatter diagram (docs/operability.md)") from None
    sd = parse_scatter(text, where)
    sd.path = str(p)
    sd.name = BUNDLED_NAME if p == BUNDLED else p.stem
    return sd


def parse_scatter(text: str, where: str = "scatter diagram") -> ScatterDiagram:
    """The scatter diagram in ``text`` (a file's content; ``where`` names it in messages)."""
    source_lines: list[str] = []
    in_source = False
    rows: list[tuple[int, list[str]]] = []
    for n, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("#"):
            body = stripped[1:].strip()
            if body.lower().startswith("source:"):
                in_source = True
                source_lines.append(body[len("source:"):].strip())
            elif in_source and line.startswith("#   "):
                source_lines.append(body)
            else:
                in_source = False
            continue
        in_source = False
        if not stripped:
            continue
        try:
            rows.append((n, next(csv.reader(io.StringIO(line)))))
        except csv.Error as exc:  # e.g. a cell over the csv module's 128 KiB limit: one line, no traceback
            raise RockisoError(f"{where}, line {n}: not a CSV line ({exc}); valid is a CSV scatter diagram "
                               f"(docs/operability.md)") from None
    if not rows:
        raise RockisoError(f"{where}: no table; valid is a header 'Hs [m] \\ Tz [s],<periods...>' and rows "
                           f"'<Hs>,<occurrences...>' (docs/operability.md)")
    n0, head = rows[0]
    m = _AXES.match(head[0])
    if not m:
        raise RockisoError(f"{where}, line {n0}: the first cell {head[0]!r} must name the axes, 'Hs [m] \\ Tz [s]' "
                           f"or 'Hs [m] \\ Tp [s]' (the period the columns are)")
    kind = "Tz" if m.group(1).lower() == "tz" else "Tp"
    periods = [_number(v, where, n0, f"column {j + 2} (the {kind} of a column)", positive=True)
               for j, v in enumerate(head[1:])]
    if not periods:
        raise RockisoError(f"{where}, line {n0}: no {kind} columns after {head[0]!r}")
    _increasing(periods, where, f"line {n0}: the {kind} columns")
    hs, occ = [], []
    for n, cells in rows[1:]:
        if len(cells) != len(periods) + 1:
            raise RockisoError(f"{where}, line {n}: {len(cells)} cells; valid is {len(periods) + 1} (an Hs, then one "
                               f"occurrence per {kind} column of the header)")
        hs.append(_number(cells[0], where, n, "column 1 (Hs, m)", positive=True))
        occ.append([_number(v, where, n, f"column {j + 2} (the occurrence at {kind} = {periods[j]:g} s)",
                            positive=False) for j, v in enumerate(cells[1:])])
    if not hs:
        raise RockisoError(f"{where}: the header has no rows under it; valid is one row per Hs")
    _increasing(hs, where, "the Hs rows")
    occurrences = np.array(occ, dtype=float)
    if not occurrences.sum() > 0:
        raise RockisoError(f"{where}: every occurrence is 0; valid is at least one sea state that occurs")
    n_cells = int((occurrences > 0).sum())
    if n_cells > MAX_CELLS:
        raise RockisoError(f"{where}: {n_cells} sea states occur; valid is at most {MAX_CELLS} (each is simulated "
                           f"with every seed)")
    return ScatterDiagram(np.array(hs), np.array(periods), kind, occurrences, " ".join(source_lines))


def _number(text: str, where: str, line: int, what: str, positive: bool) -> float:
    try:
        v = parse_double(text)
    except ValueError as exc:
        raise RockisoError(f"{where}, line {line}, {what}: {text.strip()!r} is not a number ({exc})") from None
    if positive and not v > 0:
        raise RockisoError(f"{where}, line {line}, {what}: {v:g}; valid is a positive number")
    if not positive and not v >= 0:
        raise RockisoError(f"{where}, line {line}, {what}: {v:g}; valid is an occurrence >= 0")
    return float(v)


def _increasing(values: list[float], where: str, what: str) -> None:
    for a, b in zip(values, values[1:]):
        if not b > a:
            raise RockisoError(f"{where}: {what} must increase; {b:g} follows {a:g}")
