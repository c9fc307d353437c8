"""The table of a sweep (:class:`SweepResult`): one row per case, its CSV, JSON and figure."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RockisoError
from ..files import atomic_write_files, json_bytes
from ..plots import png, sweep_figure
from ..quantities import display, is_angle
from ..scenario.values import value_as_number
from .cases import SweepAxis
from .store import CHECK_COLUMN, FIGURES_COLUMN, axis_text, csv_line, error_cell, figure_count, row_check

__all__ = ["SweepResult"]


@dataclass
class SweepResult:
    """The table of a sweep: one row per case, in case order."""

    scenario: str
    axes: list[SweepAxis]
    rows: list[dict]
    executor: str
    info: dict = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)  # component.output -> unit
    definition: dict = field(default_factory=dict)  # what resuming compares (see run_sweep)
    complete: bool = True
    paths: dict[str, Path] = field(default_factory=dict)  # the files written, when out was given
    metric: str | None = None  # what markdown() and sweep.png show (default: default_metric())

    @property
    def columns(self) -> list[str]:
        cols = ["case"] + [a.name for a in self.axes]
        extra = sorted({k for r in self.rows for k in r} - set(cols) - {"error"})
        return cols + extra + ["error"]

    @property
    def table(self) -> np.ndarray:
        """Structured array: the swept parameters and the figures as float, error as text."""
        cols = self.columns
        axes = {a.name for a in self.axes}
        dtype = [(c, "U400") if c == "error" else (c, "f8") for c in cols]
        data = [tuple(r.get(c, "") if c == "error" else value_as_number(r[c]) if c in axes
                      else float(r.get(c, math.nan)) for c in cols)
                for r in self.rows]
        return np.array(data, dtype=dtype)

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["error"]]

    def csv_bytes(self, cache: dict | None = None) -> bytes:
        """sweep.csv. ``cache`` (a dict kept by the caller between calls) keeps each row's line for the
        current columns: a sweep rewrites the file after every case, and rows never change once done,
        so only new rows are formatted (1000 rows of 40 figures: 61 ms to format, a copy to reuse)."""
        cols = self.columns
        # FIGURES_COLUMN (before error): how many figures the row holds. Cases need not have the same
        # figures (assess's sensitivity pair has cells the other seeds lack), so a resumed row is judged
        # by its own count, not by every column of the table: an emptied cell is still found.
        # CHECK_COLUMN: the row's check (store.row_check), over its other cells as written.
        cols = cols[:-1] + [FIGURES_COLUMN, CHECK_COLUMN, cols[-1]]
        if cache is not None and cache.get(None) != cols:
            cache.clear()
            cache[None] = cols
        lines = [csv_line(cols)]
        axes = {a.name for a in self.axes}
        key = self.definition.get("fingerprint", "")
        for r in self.rows:
            hit = cache.get(r["case"]) if cache is not None else None
            if hit is None or hit[0] is not r:
                cells = [str(r["case"]) if c == "case" else error_cell(r.get(c, "")) if c == "error"
                         else axis_text(r[c]) if c in axes
                         else str(figure_count(r, axes)) if c == FIGURES_COLUMN
                         else "" if c == CHECK_COLUMN
                         else repr(float(r[c])) if c in r else "" for c in cols]
                at = cols.index(CHECK_COLUMN)
                cells[at] = row_check(key, cells[:at] + cells[at + 1:])
                hit = (r, csv_line(cells))
                if cache is not None:
                    cache[r["case"]] = hit
            lines.append(hit[1])
        return "".join(lines).encode()

    def summary(self) -> dict:
        return {"scenario": self.scenario, "executor": self.executor,
                "axes": {a.name: list(a.values) for a in self.axes}, "n_cases": len(self.rows),
                "n_failed": len(self.failed), **self.info, "complete": self.complete,
                "definition": self.definition, "rows": self.rows}

    def default_metric(self) -> str:
        for m in ("isolator.phi:reduction", "isolator.phi:steady_amplitude"):
            if any(m in r for r in self.rows):
                return m
        cols = [c for c in self.columns if ":" in c]
        if not cols:
            raise RockisoError("no case produced results: nothing to plot")
        return cols[0]

    def metric_unit(self, metric: str) -> str:
        """The unit of a metric ``component.output:figure`` (reductions are fractions: "1")."""
        output, _, figure = metric.partition(":")
        return "1" if "reduction" in figure else self.units.get(output, "")

    def markdown(self, metric: str | None = None) -> str:
        """The table ``rockiso sweep`` prints: each case's swept values and its ``metric``."""
        metric = metric or self.metric or self.default_metric()
        names = [a.name for a in self.axes]
        lines = [f"sweep of {self.scenario}: {len(self.rows)} cases, {self.executor} executor",
                 "  ".join(f"{n:>16s}" for n in names) + f"  {metric:>30s}"]
        unit = self.metric_unit(metric)
        for r in self.rows:
            v = r.get(metric)
            if r["error"]:
                shown = "failed: " + r["error"]
            elif v is None:
                shown = "-"
            elif "reduction" in metric:
                shown = f"{100 * v:.2f} %"
            else:
                value, shown_unit = display(v, unit)
                shown = f"{value:.4f} {shown_unit}" if is_angle(unit) else f"{value:.6g} {shown_unit}".rstrip()
            lines.append("  ".join(f"{r[n]:>16s}" for n in names) + f"  {shown:>30s}")
        return "\n".join(lines)

    def plot(self, metric: str | None = None, ax=None):
        """A matplotlib Figure: the metric against the first axis (into ``ax`` if given)."""
        return sweep_figure(self, metric or self.metric or self.default_metric(), ax)

    def plot_png(self, metric: str | None = None) -> bytes:
        return png(self.plot(metric))

    def summary_bytes(self) -> bytes:
        return json_bytes(self.summary())  # strict JSON: a NaN (a case's missing us_per_step) is null

    def write(self, out_dir, metric: str | None = None) -> dict[str, Path]:
        """sweep.csv, sweep.json and sweep.png, written atomically together."""
        payload = {"sweep.csv": self.csv_bytes(), "sweep.json": self.summary_bytes()}
        if any(":" in c for c in self.columns):
            payload["sweep.png"] = self.plot_png(metric)
        return atomic_write_files(out_dir, payload)
