"""Parameter and sea-state sweeps: one scenario, many cases, run in parallel.

A sweep varies scenario parameters (``component.parameter``) over lists of values, as a full grid
(default) or zipped, runs every case with the fmpy engine, and collects each case's summary figures
into one table. Cases run in worker processes: a local process pool by default, or a Dask cluster
(``executor="dask"``: a scheduler address, or a local cluster on loopback when none is given).

Every case is checked in the calling process before anything runs (unknown component, unknown
parameter, a value that is not a number), so a bad sweep fails at once and writes nothing. A case that
fails while running (an FMU rejecting a value, a step that fails) is recorded in the ``error`` column
and the others go on.

Example::

    from rockiso.sweep import parse_axis, run_sweep
    res = run_sweep("paper-fig12", [parse_axis("isolator.k=100,200,300,400")])
    res.table["isolator.phi:steady_amplitude"]
"""
from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import RockisoError

__all__ = ["SweepAxis", "SweepResult", "parse_axis", "make_cases", "run_sweep", "METRICS"]

#: The per-output figures a sweep tabulates (from Results.summary()).
METRICS = ("steady_amplitude", "steady_rms", "rms", "peak", "reduction", "rms_reduction")


@dataclass(frozen=True)
class SweepAxis:
    """One swept parameter: ``component.parameter`` and its values (as given, text)."""

    name: str
    values: tuple[str, ...]

    @property
    def component(self) -> str:
        return self.name.split(".", 1)[0]


def _number(axis: str, text: str) -> float:
    from .scenario import parse_value

    try:
        return parse_value("Real", text)
    except ValueError as exc:
        raise RockisoError(f"--param {axis}: {text!r} is {exc}") from None


def parse_axis(text: str) -> SweepAxis:
    """``comp.par=v1,v2,...`` or ``comp.par=start:stop:count`` (count values, both ends included)."""
    name, sep, rhs = text.partition("=")
    name = name.strip()
    if not sep or "." not in name or not name.split(".", 1)[0] or not name.split(".", 1)[1]:
        raise RockisoError(f"--param {text!r}: expected component.parameter=v1,v2,... or "
                           f"component.parameter=start:stop:count")
    rhs = rhs.strip()
    if ":" in rhs:
        parts = rhs.split(":")
        if len(parts) != 3:
            raise RockisoError(f"--param {text!r}: a range is start:stop:count")
        start, stop = _number(name, parts[0]), _number(name, parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            count = 0
        if count < 1:
            raise RockisoError(f"--param {text!r}: count = {parts[2]!r} is invalid: valid is a whole "
                               f"number >= 1")
        values = tuple(repr(float(v)) for v in np.linspace(start, stop, count))
    else:
        values = tuple(v.strip() for v in rhs.split(",") if v.strip())
    if not values:
        raise RockisoError(f"--param {text!r}: no values")
    return SweepAxis(name, values)


def make_cases(axes: list[SweepAxis], mode: str = "grid") -> list[dict[str, str]]:
    """The cases as ``{component.parameter: value text}``: every combination (grid) or the i-th
    value of every axis together (zip: the axes must be equally long)."""
    if not axes:
        raise RockisoError("a sweep needs at least one --param")
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise RockisoError(f"--param: a parameter is swept twice ({', '.join(names)})")
    if mode == "grid":
        combos = itertools.product(*(a.values for a in axes))
    elif mode == "zip":
        lengths = {len(a.values) for a in axes}
        if len(lengths) != 1:
            raise RockisoError("--zip needs axes of equal length; got " +
                               ", ".join(f"{a.name}: {len(a.values)}" for a in axes))
        combos = zip(*(a.values for a in axes))
    else:
        raise RockisoError(f"sweep mode {mode!r}: valid is 'grid' or 'zip'")
    return [dict(zip(names, c)) for c in combos]


def _sets(case: dict[str, str], base_sets) -> list[str]:
    return list(base_sets) + [f"{k}={v}" for k, v in case.items()]


def run_case(job: dict) -> dict:
    """Run one case (in a worker process): its summary figures, or the error it raised."""
    from .run import run_scenario

    row = {"case": job["index"], **job["case"], "error": "", "units": {}}
    try:
        res = run_scenario(job["scenario"], stop_time=job["stop_time"], step=job["step"],
                           sets=job["sets"], fmus={k: Path(v) for k, v in job["fmus"].items()})
        summary = res.summary()
        for out, figures in summary["outputs"].items():
            row["units"][out] = figures["unit"]
            for m in METRICS:
                if figures.get(m) is not None:
                    row[f"{out}:{m}"] = figures[m]
        row["us_per_step"] = summary.get("us_per_step") or float("nan")
    except Exception as exc:  # recorded per case: one bad case does not lose the others
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    return row


@dataclass
class SweepResult:
    """The table of a sweep: one row per case, in case order."""

    scenario: str
    axes: list[SweepAxis]
    rows: list[dict]
    executor: str
    info: dict = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)  # component.output -> unit

    @property
    def columns(self) -> list[str]:
        cols = ["case"] + [a.name for a in self.axes]
        extra = sorted({k for r in self.rows for k in r} - set(cols) - {"error"})
        return cols + extra + ["error"]

    @property
    def table(self) -> np.ndarray:
        """Structured array: the swept parameters and the figures as float, error as text."""
        cols = self.columns
        dtype = [(c, "U400") if c == "error" else (c, "f8") for c in cols]
        data = [tuple(r.get(c, "") if c == "error" else float(r.get(c, math.nan)) for c in cols)
                for r in self.rows]
        return np.array(data, dtype=dtype)

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["error"]]

    def csv_bytes(self) -> bytes:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        cols = self.columns
        w.writerow(cols)
        for r in self.rows:
            w.writerow([r["case"] if c == "case" else r.get(c, "") if c == "error"
                        else repr(float(r[c])) if c in r else "" for c in cols])
        return buf.getvalue().encode()

    def summary(self) -> dict:
        return {"scenario": self.scenario, "executor": self.executor,
                "axes": {a.name: list(a.values) for a in self.axes}, "n_cases": len(self.rows),
                "n_failed": len(self.failed), **self.info, "rows": self.rows}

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

    def plot(self, metric: str | None = None, ax=None):
        """A matplotlib Figure: the metric against the first axis (into ``ax`` if given)."""
        from .plots import sweep_figure

        return sweep_figure(self, metric or self.default_metric(), ax)

    def plot_png(self, metric: str | None = None) -> bytes:
        from .plots import png

        return png(self.plot(metric))

    def write(self, out_dir, metric: str | None = None) -> dict[str, Path]:
        """sweep.csv, sweep.json and sweep.png, written atomically together."""
        from .files import atomic_write_files

        payload = {"sweep.csv": self.csv_bytes(),
                   "sweep.json": (json.dumps(self.summary(), indent=2) + "\n").encode()}
        if any(":" in c for c in self.columns):
            payload["sweep.png"] = self.plot_png(metric)
        return atomic_write_files(out_dir, payload)


def _check_cases(scenario, cases, base_sets, stop_time, step, fmus) -> None:
    """Bind every case in this process: all scenario and --param errors before any run."""
    from .run import load
    from .binding import bind

    scn = load(scenario).with_experiment(stop_time, step)
    for case in cases:
        bind(scn, _sets(case, base_sets), fmus=fmus)


def _iterate_local(jobs, workers):
    import multiprocessing

    # spawn, not fork: a forked child would inherit the parent's threads and loaded libraries
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(run_case, j) for j in jobs]
        for f in as_completed(futures):
            yield f.result()


def _iterate_dask(jobs, workers, scheduler):
    try:
        from distributed import Client, LocalCluster, as_completed as dask_completed
    except ImportError:
        raise RockisoError("executor 'dask' needs dask.distributed: pip install 'rockiso[dask]'") from None
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout=30)
    else:
        # a local cluster on loopback; one thread per worker: pythonfmu FMUs share their process's
        # interpreter, so two tasks must not run in one worker process at once
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=":0")
        client = Client(cluster)
    try:
        futures = client.map(run_case, jobs, pure=False)
        for f in dask_completed(futures):
            yield f.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_sweep(scenario, axes: list[SweepAxis], *, mode: str = "grid", sets=(),
              stop_time: float | None = None, step: float | None = None, executor: str = "local",
              workers: int | None = None, scheduler: str | None = None, fmu_dir=None,
              progress: Callable[[int, int], None] | None = None) -> SweepResult:
    """Run every case of a sweep; see the module docstring.

    ============ =====================================================================================
    scenario     name under scenarios/, a folder, an .ssd or an .ssp
    axes         SweepAxis list (parse_axis("isolator.k=100,200"))
    mode         "grid" (every combination, default) or "zip"
    sets         fixed ["component.parameter=value", ...] applied to every case
    executor     "local" (process pool, default) or "dask"
    workers      worker processes (default: the machine's cores)
    scheduler    Dask scheduler address (default: a local cluster on loopback)
    fmu_dir      where the FMUs are built (workers must see it: a shared folder on a cluster)
    progress     callback f(done, total)
    ============ =====================================================================================
    """
    from .binding import built_fmus
    from .run import load

    if executor not in ("local", "dask"):
        raise RockisoError(f"executor {executor!r}: valid is 'local' or 'dask'")
    if workers is not None and workers < 1:
        raise RockisoError(f"--workers = {workers} is invalid: valid is a whole number >= 1")
    cases = make_cases(axes, mode)
    scn = load(scenario)
    fmus = {k: str(v) for k, v in built_fmus(fmu_dir).items()}
    _check_cases(scn, cases, sets, stop_time, step, fmus)
    workers = workers or min(len(cases), os.cpu_count() or 1)
    jobs = [{"index": i, "case": c, "scenario": str(scn.origin), "sets": _sets(c, sets),
             "stop_time": stop_time, "step": step, "fmus": fmus} for i, c in enumerate(cases)]
    it = _iterate_local(jobs, workers) if executor == "local" else _iterate_dask(jobs, workers, scheduler)
    rows, units = [], {}
    for row in it:
        units.update(row.pop("units"))
        rows.append(row)
        if progress:
            progress(len(rows), len(jobs))
    rows.sort(key=lambda r: r["case"])
    return SweepResult(scn.name, list(axes), rows, executor,
                       {"mode": mode, "sets": list(sets), "stop_time": stop_time, "step": step,
                        "workers": workers}, units)
