"""Parameter and sea-state sweeps: one scenario, many cases, run in parallel, each case kept as it ends.

A sweep varies scenario parameters (``component.parameter``) over lists of values, as a full grid
(default) or zipped, runs every case with the fmpy engine, and collects each case's summary figures
into one table. Cases run in worker processes: a local pool by default, or a Dask cluster
(``executor="dask"``: a scheduler address, or a local cluster on loopback when none is given).

What a sweep guarantees (docs/sweeps.md):

- **Checked first.** Everything checkable fails before the first case, in one line: the scenario,
  every case's parameters (each case is bound in this process), the output folder, the metric, and a
  Dask scheduler's reachability (within Dask's ``distributed.comm.timeouts.connect``).
- **The scenario travels as data.** Workers get one self-contained ``.ssp`` (the bound scenario with
  the experiment and the fixed ``sets`` applied, FMUs inside) and unpack it once per process: they
  need neither the scenario's path nor the FMU folder, so a relative path works on any cluster.
- **Kept as it finishes.** With ``out``, ``sweep.csv`` is rewritten atomically after every finished
  case (rockiso.files), so an interrupted or killed sweep leaves a valid CSV of the finished cases;
  ``sweep.json`` holds the sweep's definition from the start.
- **Resumed.** Run again with the same definition (scenario content, FMUs, experiment, sets, axes,
  mode), a sweep runs only the cases missing from ``sweep.csv`` or failed there; ``restart=True``
  starts over; a ``sweep.csv`` of another definition is refused, never mixed.
- **Lost workers.** A case whose worker process died (killed, crashed; Dask's KilledWorker) is run
  once more on another worker, then recorded as failed with the reason; a failing case never stops
  the others. With no worker alive for ``worker_timeout`` seconds the sweep stops with a message,
  keeping what it has.

Example::

    from rockiso.sweep import parse_axis, run_sweep
    res = run_sweep("paper-fig12", [parse_axis("isolator.k=100,200,300,400")], out="results/k")
    res.table["isolator.phi:steady_amplitude"]
"""
from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import itertools
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import RockisoError
from .executors import METRICS, SweepEvent, _DaskCluster, _LocalPool, run_case

__all__ = ["SweepAxis", "SweepResult", "SweepEvent", "SweepInterrupted", "parse_axis", "make_cases",
           "run_sweep", "run_case", "valid_metrics", "METRICS", "DEFAULT_WORKER_TIMEOUT", "MAX_ATTEMPTS"]

#: Figures that exist only for the platform angles, and only when the scenario has a base angle.
REDUCTIONS = ("reduction", "rms_reduction")
#: s: with no worker alive this long, a sweep stops (keeping the finished cases).
DEFAULT_WORKER_TIMEOUT = 300.0
#: A case is run at most this often when its worker dies under it (the first run and one retry).
MAX_ATTEMPTS = 2


@dataclass(frozen=True)
class SweepAxis:
    """One swept parameter: ``component.parameter`` and its values (as given, text)."""

    name: str
    values: tuple[str, ...]

    @property
    def component(self) -> str:
        return self.name.split(".", 1)[0]


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the workers are stopped; ``message`` says what was kept."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


#: The most cases one sweep runs (at a second a case, more than a day on one core): a larger grid
#: is refused before anything is built.
MAX_CASES = 100_000
#: the most worker processes (or Dask workers of a local cluster) one sweep starts
MAX_WORKERS = 1024
#: s: the longest --worker-timeout (a day)
MAX_WORKER_TIMEOUT = 86400.0


def _number(axis: str, text: str) -> float:
    from ..scenario import parse_value

    try:
        return parse_value("Real", text)
    except ValueError as exc:
        raise RockisoError(f"--param {axis}: {text!r} is {exc}") from None


def parse_axis(text: str) -> SweepAxis:
    """``comp.par=v1,v2,...`` or ``comp.par=start:stop:count`` (count values, both ends included)."""
    from ..scenario.values import parse_int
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
            count = parse_int(parts[2])
        except ValueError:
            count = 0
        if count < 1:
            raise RockisoError(f"--param {text!r}: count = {parts[2]!r} is invalid: valid is a whole "
                               f"number >= 1")
        if count > MAX_CASES:
            raise RockisoError(f"--param {text!r}: count = {count} values; a sweep runs at most "
                               f"{MAX_CASES} cases")
        values = tuple(repr(float(v)) for v in np.linspace(start, stop, count))
    else:
        values = tuple(v.strip() for v in rhs.split(","))
        if "" in values and rhs:
            raise RockisoError(f"--param {text!r}: value {values.index('') + 1} of {len(values)} is "
                               f"empty; valid is v1,v2,... with a value between every two commas")
        values = tuple(v for v in values if v)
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
        count = math.prod(len(a.values) for a in axes)
        if count > MAX_CASES:
            raise RockisoError(f"--param: {' x '.join(str(len(a.values)) for a in axes)} = {count} cases; "
                               f"a sweep runs at most {MAX_CASES}")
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


def _axis_text(value: str) -> str:
    """An axis value as sweep.csv holds it: a number as repr(float) (an Integer's 2 as 2.0, as
    before), anything else (true, false) as given."""
    from ..scenario.values import parse_double

    try:
        return repr(parse_double(value))
    except ValueError:
        return str(value).strip()


def _same_value(a: str | None, b: str) -> bool:
    """Whether two texts of an axis value are the same value (150 and 150.0, true and TRUE)."""
    from ..scenario.values import value_as_number

    if a is None:
        return False
    x, y = value_as_number(a), value_as_number(b)
    if math.isnan(x) or math.isnan(y):
        return a.strip() == b.strip()
    return x == y


def _finite(text: str | None) -> float | None:
    """A figure of sweep.csv as a finite float, None when it is missing or not finite."""
    try:
        v = float(text) if text not in ("", None) else math.nan
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


#: sweep.csv's column (before ``error``) that says how many figures each row holds.
FIGURES_COLUMN = "figures"


def _figure_count(row: dict, axes) -> int:
    return sum(1 for k in row if k not in ("case", "error", FIGURES_COLUMN) and k not in axes)


def _sets(case: dict[str, str], base_sets=()) -> list[str]:
    return list(base_sets) + [f"{k}={v}" for k, v in case.items()]


def _describe_case(case: dict[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in case.items())


# -------------------------------------------------------------------------------- the result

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

    @property
    def columns(self) -> list[str]:
        cols = ["case"] + [a.name for a in self.axes]
        extra = sorted({k for r in self.rows for k in r} - set(cols) - {"error"})
        return cols + extra + ["error"]

    @property
    def table(self) -> np.ndarray:
        """Structured array: the swept parameters and the figures as float, error as text."""
        cols = self.columns
        from ..scenario.values import value_as_number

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
        cols = cols[:-1] + [FIGURES_COLUMN, cols[-1]]
        if cache is not None and cache.get(None) != cols:
            cache.clear()
            cache[None] = cols
        lines = [_csv_line(cols)]
        axes = {a.name for a in self.axes}
        for r in self.rows:
            hit = cache.get(r["case"]) if cache is not None else None
            if hit is None or hit[0] is not r:
                hit = (r, _csv_line([r["case"] if c == "case" else r.get(c, "") if c == "error"
                                     else _axis_text(r[c]) if c in axes
                                     else _figure_count(r, axes) if c == FIGURES_COLUMN
                                     else repr(float(r[c])) if c in r else "" for c in cols]))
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

    def plot(self, metric: str | None = None, ax=None):
        """A matplotlib Figure: the metric against the first axis (into ``ax`` if given)."""
        from ..plots import sweep_figure

        return sweep_figure(self, metric or self.default_metric(), ax)

    def plot_png(self, metric: str | None = None) -> bytes:
        from ..plots import png

        return png(self.plot(metric))

    def summary_bytes(self) -> bytes:
        from ..files import json_bytes

        return json_bytes(self.summary())  # strict JSON: a NaN (a case's missing us_per_step) is null

    def write(self, out_dir, metric: str | None = None) -> dict[str, Path]:
        """sweep.csv, sweep.json and sweep.png, written atomically together."""
        from ..files import atomic_write_files

        payload = {"sweep.csv": self.csv_bytes(), "sweep.json": self.summary_bytes()}
        if any(":" in c for c in self.columns):
            payload["sweep.png"] = self.plot_png(metric)
        return atomic_write_files(out_dir, payload)


def _csv_line(fields) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(fields)
    return buf.getvalue()


# --------------------------------------------------------------------------- checks and resume

def valid_metrics(bound) -> list[str]:
    """Every ``component.output:figure`` a sweep of ``bound`` tabulates (Results.summary's rule: the
    reductions for the platform angles, when the scenario has a base angle)."""
    from ..quantities import is_platform_angle

    has_ref = bound.base_angle_output() is not None
    out = []
    for c in bound.components:
        for v in c.outputs():
            if v.type != "Real":
                continue
            name = f"{c.name}.{v.name}"
            out += [f"{name}:{m}" for m in METRICS
                    if m not in REDUCTIONS or (has_ref and is_platform_angle(name))]
    return out


def _check_metric(metric: str | None, bound) -> None:
    if metric is None:
        return
    valid = valid_metrics(bound)
    if metric not in valid:
        output, sep, figure = metric.partition(":")
        outputs = sorted({m.partition(":")[0] for m in valid})
        if not sep or output not in outputs:
            why = f"'{output}' is not an output of the scenario (its outputs are {', '.join(outputs)})"
        else:
            figs = [m.partition(":")[2] for m in valid if m.startswith(output + ":")]
            why = f"'{figure}' is not a figure of {output} (valid: {', '.join(figs)})"
        raise RockisoError(f"--metric {metric!r}: {why}; a metric is OUTPUT:FIGURE, e.g. {valid[0]}")


#: what a sweep keeps in its --out folder
SWEEP_FILES = ("sweep.csv", "sweep.json", "sweep.png", ".sweep.lock")


#: The room a sweep's files take: the plots and reports (sweep.png 35 kB measured; assess's and
#: design's own files are of the same kind) and, per case and per Real output of the scenario, its
#: figures in sweep.csv and sweep.json (measured: 3.9 kB a case for paper-T3-A3's 11 outputs, 360
#: bytes an output; twice that here).
SWEEP_FIXED_BYTES = 2 << 20
SWEEP_BYTES_PER_CASE_OUTPUT = 800


def sweep_bytes(n_cases: int, base) -> int:
    """The bytes a sweep of ``n_cases`` over the bound scenario ``base`` writes, at most."""
    outputs = sum(1 for c in base.components for v in c.outputs() if v.type == "Real")
    return SWEEP_FIXED_BYTES + n_cases * SWEEP_BYTES_PER_CASE_OUTPUT * max(outputs, 1)


def _check_out(out: Path, own_files: tuple[str, ...] = ()) -> None:
    """``out`` must be new, empty, or a folder of an earlier run of a sweep (its sweep.json a sweep's
    and nothing in it but the files of a sweep and ``own_files``, those of the command that runs the
    sweep: assess, design), and writable with room: a sweep overwrites its sweep.json and sweep.png,
    which must not be someone else's."""
    from ..files import check_writable_folder

    if out.exists() and not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder")
    for name in ("sweep.csv", "sweep.json", "sweep.png"):
        if (out / name).is_dir():
            raise RockisoError(f"--out {out}: {out / name} is a folder")
    if out.is_dir():
        own = set(SWEEP_FILES) | set(own_files)
        entries = [p.name for p in out.iterdir()]
        others = sorted(n for n in entries if n not in own and not _temporary_of(n, own))
        mine = [n for n in entries if n in own and n != ".sweep.lock"]
        why = ""
        if others:
            why = f"it holds other files than a sweep's ({', '.join(others[:5])}{', ...' if len(others) > 5 else ''})"
        elif mine and not _is_sweep_json(out / "sweep.json"):
            why = "its sweep.json is not a sweep's" if (out / "sweep.json").exists() else \
                f"it holds {', '.join(sorted(mine)[:3])} but no sweep.json of a sweep"
        if why:
            raise RockisoError(f"--out {out}: not a sweep's folder: {why}; a sweep writes into a new folder or "
                               f"one of its own earlier runs: choose another --out")
    check_writable_folder(out, f"--out {out}")


def _temporary_of(name: str, own: set[str]) -> bool:
    """``.<own name>.<random>.part`` or ``.lock``: a temporary item of an atomic write of one of ours."""
    from ..files import LOCK_SUFFIX, TEMP_SUFFIX

    if not (name.startswith(".") and name.endswith((TEMP_SUFFIX, LOCK_SUFFIX))):
        return False
    return any(name.startswith(f".{o}.") for o in own)


def _is_sweep_json(path: Path) -> bool:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and isinstance(data.get("definition"), dict) and "fingerprint" in data["definition"]


def _differences(old: dict, new: dict) -> list[str]:
    why = []
    if old.get("axes") != new["axes"]:
        fmt = lambda axes: "; ".join(f"{k}={','.join(v)}" for k, v in (axes or {}).items())  # noqa: E731
        why.append(f"its axes are {fmt(old.get('axes'))}, this sweep's {fmt(new['axes'])}")
    if old.get("mode") != new["mode"]:
        why.append(f"it is a {old.get('mode')} sweep, this one {new['mode']}")
    if old.get("case_function") != new.get("case_function"):
        why.append(f"its cases computed {old.get('case_function') or 'run summaries'}, this sweep's "
                   f"{new.get('case_function') or 'run summaries'}")
    if old.get("fingerprint") != new["fingerprint"]:
        why.append("its scenario differs (content, parameters, --set, --stop-time, --step or the FMUs)")
    return why


def _resume_rows(out: Path, definition: dict, cases: list[dict], axes: list[SweepAxis]) -> dict[int, dict]:
    """The finished rows of an earlier run of this sweep in ``out`` (index -> row), or {}."""
    csv_path, json_path = out / "sweep.csv", out / "sweep.json"
    if not csv_path.is_file():
        return {}
    hint = "use --restart to replace it, or another --out"
    try:
        old = json.loads(json_path.read_text()).get("definition")
    except (OSError, ValueError, AttributeError):
        old = None
    if not isinstance(old, dict):
        raise RockisoError(f"--out {out}: it holds a sweep.csv without the sweep.json that says which sweep "
                           f"it is: {hint}")
    why = _differences(old, definition)
    if why:
        raise RockisoError(f"--out {out}: its sweep.csv is of another sweep ({'; '.join(why)}): {hint}")
    names = [a.name for a in axes]
    rows: dict[int, dict] = {}
    try:
        with csv_path.open(newline="") as f:
            reader = csv.DictReader(f)
            head = reader.fieldnames or []
            if head[:1 + len(names)] != ["case", *names] or head[-1:] != ["error"]:
                raise ValueError(f"its columns are {', '.join(head)}")
            for rec in reader:
                if None in rec.values() or None in rec:  # a line cut short (or too long): run it again
                    continue
                i = int(rec["case"])
                if not 0 <= i < len(cases) or any(not _same_value(rec[n], cases[i][n]) for n in names):
                    raise ValueError(f"case {rec['case']} does not match this sweep's case")
                row = {"case": i, **cases[i], "error": rec["error"] or ""}
                complete = True
                # the row's own figure count (files without it: every column is the row's)
                declared = rec.get(FIGURES_COLUMN)
                for k, v in rec.items():
                    if k in ("case", "error", FIGURES_COLUMN, *names) or (declared is not None and v == ""):
                        continue  # an empty cell is a figure this case does not have, when the row says how many
                    number = _finite(v)
                    if number is None:
                        complete = False  # empty, cut off, nan, inf or 1e999: run it again
                    else:
                        row[k] = number
                if declared is not None and declared != str(_figure_count(row, names)):
                    complete = False  # a cell emptied (or a count edited): run it again
                if complete or row["error"]:
                    rows[i] = row
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RockisoError(f"--out {out}: cannot resume from its sweep.csv ({exc}): {hint}") from None
    return rows


def _lock_out(out: Path):
    """Hold ``out/.sweep.lock`` (an advisory lock the system drops when the process ends, however it
    ends) so that two sweeps never write into one folder at once; remove the temporary files a killed
    sweep left there. The open lock file is returned: the lock lasts as long as it is open."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Windows
        return None
    try:
        out.mkdir(parents=True, exist_ok=True)
        f = open(out / ".sweep.lock", "a")
    except OSError as exc:
        raise RockisoError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise RockisoError(f"--out {out}: another sweep is writing there; wait for it, or choose another "
                           f"--out") from None
    from ..files import TEMP_SUFFIX
    for name in ("sweep.csv", "sweep.json", "sweep.png"):
        for stale in out.glob(f".{name}.*{TEMP_SUFFIX}"):
            stale.unlink(missing_ok=True)
    return f


def _fingerprint(members: list[tuple[str, bytes]]) -> str:
    h = hashlib.sha256()
    for name, data in members:
        h.update(name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


# ---------------------------------------------------------------------------------- the sweep

def run_sweep(scenario, axes: list[SweepAxis], *, mode: str = "grid", sets=(),
              stop_time: float | None = None, step: float | None = None, executor: str = "local",
              workers: int | None = None, scheduler: str | None = None, fmu_dir=None,
              progress: Callable[[int, int], None] | None = None, out=None, restart: bool = False,
              metric: str | None = None, worker_timeout: float = DEFAULT_WORKER_TIMEOUT,
              on_event: Callable[[SweepEvent], None] | None = None,
              case_function: str | None = None, own_files: tuple[str, ...] = ()) -> SweepResult:
    """Run every case of a sweep; see the module docstring.

    ============== =================================================================================
    scenario       name under scenarios/, a folder, an .ssd, an .ssp, or a Scenario
    axes           SweepAxis list (parse_axis("isolator.k=100,200"))
    mode           "grid" (every combination, default) or "zip"
    sets           fixed ["component.parameter=value", ...] applied to every case
    executor       "local" (worker processes, default) or "dask"
    workers        worker processes (default: the machine's cores, at most one per case)
    scheduler      Dask scheduler address (default: a local cluster on loopback)
    fmu_dir        where the FMUs are built in this process (workers get them inside the archive)
    progress       callback f(done, total)
    out            folder for sweep.csv (kept case by case), sweep.json, sweep.png; resumes from it
    restart        with out: start over instead of resuming
    metric         what sweep.png shows (checked before the first case)
    worker_timeout s: stop when no worker has been alive this long (default 300)
    on_event       callback f(SweepEvent)
    case_function  "package.module:function" run in the worker instead of a run's summary:
                   function(scenario, sets) -> {figure: float} (rockiso.analysis.assess); part of
                   the definition a resumed sweep must match
    ============== =================================================================================

    Raises RockisoError before any case runs for anything checkable; SweepInterrupted on Ctrl-C.
    """
    from ..binding import bind, built_fmus
    from ..export import ssp_members
    from ..run import check_isolator_cost, load

    if executor not in ("local", "dask"):
        raise RockisoError(f"executor {executor!r}: valid is 'local' or 'dask'")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise RockisoError(f"--workers = {workers} is invalid: valid is a whole number 1 <= N <= {MAX_WORKERS}")
    if not (isinstance(worker_timeout, (int, float)) and 0 < worker_timeout <= MAX_WORKER_TIMEOUT):
        raise RockisoError(f"--worker-timeout {worker_timeout!r}: valid is a number of seconds, 0 < S <= "
                           f"{MAX_WORKER_TIMEOUT:g} (a day)")
    if executor == "dask" and scheduler:
        from .executors import check_scheduler_address

        check_scheduler_address(scheduler)
    out = Path(out) if out is not None else None
    if out is not None:  # first: a folder that is not the sweep's is refused before any work
        _check_out(out, own_files)
    cases = make_cases(axes, mode)
    scn = load(scenario).with_experiment(stop_time, step)
    fmus = None if scn.is_archive else {k: str(v) for k, v in built_fmus(fmu_dir).items()}
    base = bind(scn, list(sets), fmus=fmus)
    for case in cases:  # every case bound here: all scenario and --param errors before any run
        bound_case = bind(scn, _sets(case, sets), fmus=fmus)
        try:  # and a damper too stiff to run
            check_isolator_cost(bound_case)
        except RockisoError as exc:
            raise RockisoError(f"the case {', '.join(_sets(case, []))}: {exc}") from None
    _check_metric(metric, base)
    if out is not None:  # the room its files take, now that the cases and the outputs are known
        from ..files import check_writable_folder

        check_writable_folder(out, f"--out {out}", sweep_bytes(len(cases), base),
                              f"sweep.csv, sweep.json and the plots of {len(cases)} case{'' if len(cases) == 1 else 's'}")

    members = ssp_members(base)
    digest = _fingerprint(members)
    definition = {"scenario": scn.name, "origin": str(scn.origin), "fingerprint": digest, "mode": mode,
                  "axes": {a.name: list(a.values) for a in axes}, "sets": list(sets),
                  "stop_time": stop_time, "step": step}
    if case_function:
        definition["case_function"] = case_function
    run = _SweepRun(scn=scn, base=base, cases=cases, axes=list(axes), definition=definition, digest=digest,
                    executor=executor, workers=workers, scheduler=scheduler, out=out, restart=restart,
                    metric=metric, worker_timeout=worker_timeout, progress=progress,
                    emit=on_event or (lambda event: None))
    try:
        return run.run()
    finally:
        run.unlock()


@dataclass
class _SweepRun:
    """One sweep, checked and about to run (what :func:`run_sweep` made of its arguments): which cases
    are still to run, where they run, where their rows go, and the lock on ``out``."""

    scn: object  # the Scenario, with the experiment applied
    base: object  # the BoundScenario of the fixed sets
    cases: list[dict[str, str]]
    axes: list[SweepAxis]
    definition: dict  # what resuming compares
    digest: str  # the archive's fingerprint
    executor: str
    workers: int | None
    scheduler: str | None
    out: Path | None
    restart: bool
    metric: str | None
    worker_timeout: float
    progress: Callable[[int, int], None] | None
    emit: Callable[[SweepEvent], None]
    lock: object = None  # the open out/.sweep.lock while this sweep holds the folder
    made_out: bool = False  # this sweep made the folder out
    done: dict = field(default_factory=dict)  # case index -> row
    result: SweepResult | None = None
    _lines: dict = field(default_factory=dict)  # sweep.csv lines kept between saves

    def __post_init__(self) -> None:
        # the folder is locked while this sweep reads and writes it (made only when the first file is written)
        if self.out is not None and self.out.is_dir():
            self.lock = _lock_out(self.out)

    def unlock(self) -> None:
        if self.lock is not None:
            if not (self.out / "sweep.json").exists():
                # nothing of the sweep was written (a full disk, an error before the first case): the
                # lock is all it would leave, and the folder if it made it
                (self.out / ".sweep.lock").unlink(missing_ok=True)
                if self.made_out:
                    with contextlib.suppress(OSError):
                        self.out.rmdir()  # only if empty
            self.lock.close()
            self.lock = None

    def save(self) -> None:
        """The rows so far into the result, and into sweep.csv (atomically) with an ``out``."""
        from ..files import atomic_write_bytes

        self.result.rows = [self.done[i] for i in sorted(self.done)]
        if self.out is not None:
            try:
                atomic_write_bytes(self.out / "sweep.csv", self.result.csv_bytes(self._lines))
            except OSError as exc:
                raise RockisoError(f"--out {self.out}: cannot write sweep.csv: {exc.strerror or exc}") from None

    def run(self) -> SweepResult:
        from ..export import ssp_bytes

        out, cases = self.out, self.cases
        rows: dict[int, dict] = {} if (out is None or self.restart) else \
            _resume_rows(out, self.definition, cases, self.axes)
        kept = {i: r for i, r in rows.items() if not r["error"]}
        todo = [i for i in range(len(cases)) if i not in kept]
        if kept:
            self.emit(SweepEvent("resumed", -1, f"resuming: {len(kept)} of {len(cases)} cases are done in "
                                                f"{out / 'sweep.csv'}; running the other {len(todo)}" if todo else
                                 f"nothing to run: all {len(cases)} cases are done in {out / 'sweep.csv'} "
                                 f"(--restart runs them again)"))
        workers = self.workers or max(1, min(len(todo), os.cpu_count() or 1))
        d = self.definition
        self.result = SweepResult(self.scn.name, list(self.axes), [], self.executor,
                                  {"mode": d["mode"], "sets": d["sets"], "stop_time": d["stop_time"],
                                   "step": d["step"], "workers": workers, "resumed": len(kept), "retried": []},
                                  self.base.output_units(), d, complete=not todo)
        self.done = dict(rows) if not todo else dict(kept)  # failed rows are run again
        if todo:
            archive = ssp_bytes(self.base)
            ex = (_LocalPool(workers, archive, self.emit) if self.executor == "local"
                  else _DaskCluster(self.scheduler, workers, archive, self.digest, self.emit))
            try:
                if out is not None:  # the definition first: a sweep.csv is never without it
                    self._write_definition()
                    self.save()
                self._run_cases(ex, todo)
            except KeyboardInterrupt:
                ex.close(kill=True)
                where = f"{out / 'sweep.csv'}" if out is not None else "the result"
                raise SweepInterrupted(f"interrupted: {len(self.done)} of {len(cases)} cases are in {where}; "
                                       f"run the same command again to resume") from None
            except BaseException:
                ex.close(kill=True)
                raise
            ex.close()
        self.save()
        self.result.complete = len(self.done) == len(cases)
        if out is not None:
            try:
                self.result.paths = self.result.write(out, self.metric)
            except OSError as exc:
                raise RockisoError(f"--out {out}: cannot write the sweep's files: {exc.strerror or exc}") from None
        return self.result

    def _write_definition(self) -> None:
        from ..files import atomic_write_bytes

        out = self.out
        if self.lock is None:
            self.made_out = not out.exists()
            self.lock = _lock_out(out)
        try:
            atomic_write_bytes(out / "sweep.json", self.result.summary_bytes())
            if self.restart:
                (out / "sweep.png").unlink(missing_ok=True)
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write: {exc.strerror or exc}") from None

    def _run_cases(self, ex, todo: list[int]) -> None:
        """Submit the cases, collect their rows (saving each), retry lost ones once, watch the workers."""
        cases, done, emit, progress = self.cases, self.done, self.emit, self.progress
        origin = str(self.scn.origin or self.scn.name)
        total = len(cases)
        for i in todo:
            ex.submit({"index": i, "case": cases[i], "sets": _sets(cases[i]), "digest": self.digest,
                       "origin": origin, "attempt": 1, "function": self.definition.get("case_function")})
        if progress:
            progress(len(done), total)
        pending = set(todo)
        seen_alive = time.monotonic()
        while pending:
            for o in ex.outcomes(1.0):
                i, desc = o.job["index"], _describe_case(o.job["case"])
                row = o.row
                if row is None and o.job["attempt"] < MAX_ATTEMPTS:
                    self.result.info["retried"].append(i)
                    emit(SweepEvent("retry", i, f"case {i} ({desc}): {o.reason}; running it once more",
                                    attempt=o.job["attempt"]))
                    ex.submit({**o.job, "attempt": o.job["attempt"] + 1})
                    continue
                if row is None:
                    row = {"case": i, **cases[i],
                           "error": f"WorkerLost: {o.reason} (the second time; the case was retried once)"}
                done[i] = row
                pending.discard(i)
                self.save()
                emit(SweepEvent("failed" if row["error"] else "finished", i,
                                f"case {i} ({desc}): {row['error']}" if row["error"] else desc,
                                attempt=o.job["attempt"]))
                if progress:
                    progress(len(done), total)
            now = time.monotonic()
            if ex.alive() > 0:
                seen_alive = now
            elif now - seen_alive > self.worker_timeout:
                where = f" ({self.out / 'sweep.csv'}; run the same command again to resume)" \
                    if self.out is not None else ""
                raise RockisoError(f"no {ex.kind} worker alive for {self.worker_timeout:g} s: stopped with "
                                   f"{len(done)} of {total} cases done{where}")
