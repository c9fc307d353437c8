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

import csv
import hashlib
import io
import itertools
import json
import math
import os
import signal
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import RockisoError

__all__ = ["SweepAxis", "SweepResult", "SweepEvent", "SweepInterrupted", "parse_axis", "make_cases",
           "run_sweep", "run_case", "valid_metrics", "METRICS", "DEFAULT_WORKER_TIMEOUT", "MAX_ATTEMPTS"]

#: The per-output figures a sweep tabulates (from Results.summary()).
METRICS = ("steady_amplitude", "steady_rms", "rms", "peak", "reduction", "rms_reduction")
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


@dataclass(frozen=True)
class SweepEvent:
    """What happens to the cases, for a caller's log: ``kind`` is "started" (local pool only: a
    worker process took the case; ``pid`` is that process), "finished", "failed" (recorded with an
    error), "retry" (its worker died; run once more), or "resumed" (``case`` -1: the message says
    how many cases an earlier sweep.csv already holds)."""

    kind: str
    case: int
    message: str = ""
    attempt: int = 1
    pid: int | None = None


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the workers are stopped; ``message`` says what was kept."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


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


def _sets(case: dict[str, str], base_sets=()) -> list[str]:
    return list(base_sets) + [f"{k}={v}" for k, v in case.items()]


def _describe_case(case: dict[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in case.items())


# ------------------------------------------------------------------------------ in the workers

#: digest -> the scenario unpacked from that archive, in a worker process (one at a time).
_WORKER_SCENARIOS: dict = {}


def _worker_scenario(digest: str, archive: bytes, origin: str):
    """The sweep's scenario in this worker process, unpacked from ``archive`` once."""
    from .scenario import read_scenario

    scn = _WORKER_SCENARIOS.get(digest)
    if scn is None:
        _WORKER_SCENARIOS.clear()  # a worker that served another sweep: free its unpacked copy
        with tempfile.TemporaryDirectory(prefix="rockiso-sweep-") as tmp:
            path = Path(tmp) / "scenario.ssp"
            path.write_bytes(archive)
            scn = read_scenario(path)  # unpacks into a folder of its own, alive as long as scn
        scn.origin = Path(origin)  # messages name the scenario the user gave
        _WORKER_SCENARIOS[digest] = scn
    return scn


def run_case(job: dict, archive: bytes) -> dict:
    """Run one case (in a worker process): its summary figures, or the error it raised.

    ``job`` holds ``index``, ``case`` (axis -> value text), ``sets`` (the case's own), ``digest`` and
    ``origin``; ``archive`` is the sweep's self-contained .ssp (see the module docstring)."""
    from .run import run_scenario

    row = {"case": job["index"], **job["case"], "error": ""}
    try:
        scn = _worker_scenario(job["digest"], archive, job["origin"])
        summary = run_scenario(scn, sets=job["sets"]).summary()
        for out, figures in summary["outputs"].items():
            for m in METRICS:
                if figures.get(m) is not None:
                    row[f"{out}:{m}"] = figures[m]
        row["us_per_step"] = summary.get("us_per_step") or float("nan")
    except Exception as exc:  # recorded per case: one bad case does not lose the others
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    return row


def _exit_with_parent() -> None:
    """A pool worker leaves when its sweep process is gone (killed with SIGKILL, say), instead of
    running its case to the end for nobody: a thread waits on the parent's sentinel."""
    import multiprocessing
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()
    if parent is None:  # pragma: no cover - not started by multiprocessing
        return

    def watch() -> None:
        wait([parent.sentinel])
        for scn in list(_WORKER_SCENARIOS.values()):  # the unpacked archive, best effort
            try:
                scn.unpacked.cleanup()
            except Exception:
                pass
        os._exit(1)
    threading.Thread(target=watch, daemon=True, name="rockiso-parent-watch").start()


def _pool_worker(conn, archive: bytes) -> None:
    """The loop of one local worker process: take a job, say so, run it, send the row back."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the sweep's to handle: it stops us
    _exit_with_parent()
    conn.send(("ready", os.getpid()))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        conn.send(("started", job["index"], os.getpid()))
        conn.send(("done", run_case(job, archive)))


# ----------------------------------------------------------------------------------- executors

@dataclass
class _Outcome:
    job: dict
    row: dict | None = None  # the case's row, or None when its worker was lost
    reason: str = ""


def _signal_name(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:  # pragma: no cover
            return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass
class _Slot:
    process: object
    conn: object
    pid: int | None = None
    ready: bool = False
    job: dict | None = None


class _LocalPool:
    """Worker processes of our own, one case at a time each, watched through their sentinels.

    Not ProcessPoolExecutor: when one of its workers dies it fails every pending case
    (BrokenProcessPool) without saying whose worker it was, and Python 3.11's executor cannot stop
    its workers on Ctrl-C. Here a dead worker loses only the case it was running, and is replaced."""

    kind = "local"

    def __init__(self, n: int, archive: bytes, on_event):
        import multiprocessing

        # spawn, not fork: a forked child would inherit the parent's threads and loaded libraries
        self.ctx = multiprocessing.get_context("spawn")
        self.archive, self.on_event = archive, on_event
        self.queue: deque = deque()
        self.start_failures = 0
        self.slots = [self._start() for _ in range(n)]

    def _start(self) -> _Slot:
        parent, child = self.ctx.Pipe()
        p = self.ctx.Process(target=_pool_worker, args=(child, self.archive), daemon=True,
                             name="rockiso-sweep-worker")
        p.start()
        child.close()
        return _Slot(p, parent)

    def submit(self, job: dict) -> None:
        self.queue.append(job)

    def _dispatch(self) -> None:
        for s in self.slots:
            if s.ready and s.job is None and self.queue:
                s.job = self.queue.popleft()
                try:
                    s.conn.send(s.job)
                except OSError:  # died just now: its sentinel says so at the next wait
                    pass

    def _receive(self, s: _Slot, out: list[_Outcome]) -> bool:
        """Read what ``s`` sent; False when its pipe is closed."""
        try:
            while s.conn.poll():
                msg = s.conn.recv()
                if msg[0] == "ready":
                    s.ready, s.pid = True, msg[1]
                    self.start_failures = 0
                elif msg[0] == "started":
                    self.on_event(SweepEvent("started", msg[1], attempt=s.job["attempt"], pid=msg[2]))
                elif msg[0] == "done":
                    out.append(_Outcome(s.job, msg[1]))
                    s.job = None
        except (EOFError, OSError):
            return False
        return True

    def outcomes(self, timeout: float) -> list[_Outcome]:
        from multiprocessing.connection import wait

        self._dispatch()
        out: list[_Outcome] = []
        ready = wait([s.conn for s in self.slots] + [s.process.sentinel for s in self.slots], timeout)
        for i, s in enumerate(self.slots):
            open_ = self._receive(s, out) if s.conn in ready else True
            if s.process.sentinel in ready or not open_:
                self._receive(s, out)  # a row sent just before the end still counts
                s.process.join(1)
                why = _signal_name(s.process.exitcode)
                if s.job is not None:
                    out.append(_Outcome(s.job, None, f"its worker process (pid {s.pid}) died: {why}"))
                if not s.ready:
                    self.start_failures += 1
                    if self.start_failures > 2 * len(self.slots):
                        raise RockisoError(f"the sweep's worker processes die as they start ({why}): "
                                           f"run one case with 'rockiso run' to see why")
                s.conn.close()
                self.slots[i] = self._start()
        self._dispatch()
        return out

    def alive(self) -> int:
        return sum(s.process.is_alive() for s in self.slots)

    def close(self, kill: bool = False) -> None:
        for s in self.slots:
            if not kill and s.job is None:
                try:
                    s.conn.send(None)
                except OSError:
                    pass
            else:
                s.process.terminate()
        for s in self.slots:
            s.process.join(5)
            if s.process.is_alive():  # pragma: no cover - ignored SIGTERM
                s.process.kill()
                s.process.join(5)
            s.conn.close()


def _dask_connect_timeout() -> float:
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="s"))


class _DaskCluster:
    """Cases as Dask tasks. The archive is one task of its own (its bytes kept by the scheduler, so
    that it is recomputed if the workers holding it die); each case depends on it."""

    kind = "Dask"

    def __init__(self, scheduler: str | None, workers: int, archive: bytes, digest: str, on_event):
        import warnings

        try:
            from distributed import Client, LocalCluster, as_completed
        except ImportError:
            raise RockisoError("executor 'dask' needs dask.distributed: pip install 'rockiso[dask]'") from None
        self.cluster = None
        if scheduler:
            timeout = _dask_connect_timeout()
            try:
                self.client = Client(scheduler, timeout=timeout, set_as_default=False)
            except Exception as exc:
                why = " ".join(str(exc).split()) or type(exc).__name__
                raise RockisoError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within {timeout:g} s "
                                   f"({why}); is it running, and is the address right? (the time is Dask's "
                                   f"distributed.comm.timeouts.connect, e.g. "
                                   f"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=60s)") from None
        else:
            # a local cluster on loopback; one thread per worker: pythonfmu FMUs share their process's
            # interpreter, so two tasks must not run in one worker process at once
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        host="127.0.0.1", dashboard_address=":0")
            self.client = Client(self.cluster, set_as_default=False)
        self.digest = digest
        self.ac = as_completed([], loop=self.client.loop, with_results=False)
        self.jobs: dict[str, dict] = {}
        with warnings.catch_warnings():  # a large archive is sent once on purpose
            warnings.simplefilter("ignore")
            self.archive = self.client.submit(_identity, archive, key=f"rockiso-scenario-{digest[:16]}",
                                              pure=False)
        self._alive, self._alive_at = 1, 0.0

    def submit(self, job: dict) -> None:
        fut = self.client.submit(run_case, job, self.archive, pure=False,
                                 key=f"rockiso-case-{self.digest[:8]}-{job['index']}-{job['attempt']}-"
                                     f"{os.urandom(3).hex()}")
        self.jobs[fut.key] = job
        self.ac.add(fut)

    def outcomes(self, timeout: float) -> list[_Outcome]:
        done = self.ac.next_batch(block=False)
        if not done:
            time.sleep(min(timeout, 0.2))
            done = self.ac.next_batch(block=False)
        out = []
        for f in done:
            job = self.jobs.pop(f.key)
            try:
                out.append(_Outcome(job, f.result(timeout=30)))
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # KilledWorker, a cancelled or lost task: the worker's fault
                why = " ".join(str(exc).split())
                out.append(_Outcome(job, None, f"{type(exc).__name__}{': ' + why if why else ''}"))
            f.release()
        return out

    def alive(self) -> int:
        now = time.monotonic()
        if now - self._alive_at >= 1.0:  # one scheduler call a second at most
            self._alive_at = now
            try:
                self._alive = len(self.client.nthreads()) if self.client.status == "running" else 0
            except Exception:
                self._alive = 0
        return self._alive

    def close(self, kill: bool = False) -> None:
        try:
            self.client.close()  # releases our futures: the scheduler drops the cases not done
        finally:
            if self.cluster is not None:
                self.cluster.close()


def _identity(x):
    return x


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
        from .plots import sweep_figure

        return sweep_figure(self, metric or self.default_metric(), ax)

    def plot_png(self, metric: str | None = None) -> bytes:
        from .plots import png

        return png(self.plot(metric))

    def summary_bytes(self) -> bytes:
        return (json.dumps(self.summary(), indent=2) + "\n").encode()

    def write(self, out_dir, metric: str | None = None) -> dict[str, Path]:
        """sweep.csv, sweep.json and sweep.png, written atomically together."""
        from .files import atomic_write_files

        payload = {"sweep.csv": self.csv_bytes(), "sweep.json": self.summary_bytes()}
        if any(":" in c for c in self.columns):
            payload["sweep.png"] = self.plot_png(metric)
        return atomic_write_files(out_dir, payload)


# --------------------------------------------------------------------------- checks and resume

def valid_metrics(bound) -> list[str]:
    """Every ``component.output:figure`` a sweep of ``bound`` tabulates (Results.summary's rule: the
    reductions for the platform angles, when the scenario has a base angle)."""
    from .quantities import is_platform_angle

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


def _check_out(out: Path) -> None:
    from .cli_run import check_writable_folder

    if out.exists() and not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder")
    for name in ("sweep.csv", "sweep.json", "sweep.png"):
        if (out / name).is_dir():
            raise RockisoError(f"--out {out}: {out / name} is a folder")
    check_writable_folder(out, f"--out {out}")


def _differences(old: dict, new: dict) -> list[str]:
    why = []
    if old.get("axes") != new["axes"]:
        fmt = lambda axes: "; ".join(f"{k}={','.join(v)}" for k, v in (axes or {}).items())  # noqa: E731
        why.append(f"its axes are {fmt(old.get('axes'))}, this sweep's {fmt(new['axes'])}")
    if old.get("mode") != new["mode"]:
        why.append(f"it is a {old.get('mode')} sweep, this one {new['mode']}")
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
                i = int(rec["case"])
                if not 0 <= i < len(cases) or any(float(rec[n]) != float(cases[i][n]) for n in names):
                    raise ValueError(f"case {rec['case']} does not match this sweep's case")
                row = {"case": i, **cases[i], "error": rec["error"] or ""}
                for k, v in rec.items():
                    if k not in ("case", "error", *names) and v not in ("", None):
                        row[k] = float(v)
                rows[i] = row
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RockisoError(f"--out {out}: cannot resume from its sweep.csv ({exc}): {hint}") from None
    return rows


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
              on_event: Callable[[SweepEvent], None] | None = None) -> SweepResult:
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
    ============== =================================================================================

    Raises RockisoError before any case runs for anything checkable; SweepInterrupted on Ctrl-C.
    """
    from .binding import bind, built_fmus
    from .export import ssp_bytes, ssp_members
    from .run import load

    if executor not in ("local", "dask"):
        raise RockisoError(f"executor {executor!r}: valid is 'local' or 'dask'")
    if workers is not None and workers < 1:
        raise RockisoError(f"--workers = {workers} is invalid: valid is a whole number >= 1")
    if not (isinstance(worker_timeout, (int, float)) and worker_timeout > 0 and math.isfinite(worker_timeout)):
        raise RockisoError(f"--worker-timeout {worker_timeout!r}: valid is a positive number of seconds")
    cases = make_cases(axes, mode)
    scn = load(scenario).with_experiment(stop_time, step)
    fmus = None if scn.is_archive else {k: str(v) for k, v in built_fmus(fmu_dir).items()}
    base = bind(scn, list(sets), fmus=fmus)
    for case in cases:  # every case bound here: all scenario and --param errors before any run
        bind(scn, _sets(case, sets), fmus=fmus)
    _check_metric(metric, base)
    out = Path(out) if out is not None else None
    if out is not None:
        _check_out(out)

    members = ssp_members(base)
    digest = _fingerprint(members)
    definition = {"scenario": scn.name, "origin": str(scn.origin), "fingerprint": digest, "mode": mode,
                  "axes": {a.name: list(a.values) for a in axes}, "sets": list(sets),
                  "stop_time": stop_time, "step": step}
    rows: dict[int, dict] = {} if (out is None or restart) else _resume_rows(out, definition, cases, axes)
    kept = {i: r for i, r in rows.items() if not r["error"]}
    todo = [i for i in range(len(cases)) if i not in kept]
    emit = on_event or (lambda event: None)
    if kept:
        emit(SweepEvent("resumed", -1, f"resuming: {len(kept)} of {len(cases)} cases are done in "
                                       f"{out / 'sweep.csv'}; running the other {len(todo)}" if todo else
                        f"nothing to run: all {len(cases)} cases are done in {out / 'sweep.csv'} "
                        f"(--restart runs them again)"))
    workers = workers or max(1, min(len(todo), os.cpu_count() or 1))
    result = SweepResult(scn.name, list(axes), [], executor,
                         {"mode": mode, "sets": list(sets), "stop_time": stop_time, "step": step,
                          "workers": workers, "resumed": len(kept), "retried": []},
                         base.output_units(), definition, complete=not todo)
    done: dict[int, dict] = dict(rows)

    def save() -> None:
        result.rows = [done[i] for i in sorted(done)]
        if out is not None:
            from .files import atomic_write_bytes
            try:
                atomic_write_bytes(out / "sweep.csv", result.csv_bytes())
            except OSError as exc:
                raise RockisoError(f"--out {out}: cannot write sweep.csv: {exc.strerror or exc}") from None

    if todo:
        archive = ssp_bytes(base)
        done = dict(kept)  # failed rows of an earlier run are run again
        ex = (_LocalPool(workers, archive, emit) if executor == "local"
              else _DaskCluster(scheduler, workers, archive, digest, emit))
        try:
            if out is not None:  # the definition first: a sweep.csv is never without it
                from .files import atomic_write_bytes
                try:
                    atomic_write_bytes(out / "sweep.json", result.summary_bytes())
                    if restart:
                        (out / "sweep.png").unlink(missing_ok=True)
                except OSError as exc:
                    raise RockisoError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
                save()
            _run_cases(ex, cases, todo, done, result, digest, str(scn.origin or scn.name), save, emit,
                       progress, worker_timeout, out)
        except KeyboardInterrupt:
            ex.close(kill=True)
            where = f"{out / 'sweep.csv'}" if out is not None else "the result"
            raise SweepInterrupted(f"interrupted: {len(done)} of {len(cases)} cases are in {where}; run "
                                   f"the same command again to resume") from None
        except BaseException:
            ex.close(kill=True)
            raise
        ex.close()
    save()
    result.complete = all(i in done for i in range(len(cases)))
    if out is not None:
        try:
            result.paths = result.write(out, metric)
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write the sweep's files: {exc.strerror or exc}") from None
    return result


def _run_cases(ex, cases, todo, done, result, digest, origin, save, emit, progress, worker_timeout, out):
    """Submit the cases, collect their rows (saving each), retry lost ones once, watch the workers."""
    total = len(cases)
    for i in todo:
        ex.submit({"index": i, "case": cases[i], "sets": _sets(cases[i]), "digest": digest,
                   "origin": origin, "attempt": 1})
    if progress:
        progress(len(done), total)
    pending = set(todo)
    seen_alive = time.monotonic()
    while pending:
        for o in ex.outcomes(1.0):
            i, desc = o.job["index"], _describe_case(o.job["case"])
            row = o.row
            if row is None and o.job["attempt"] < MAX_ATTEMPTS:
                result.info["retried"].append(i)
                emit(SweepEvent("retry", i, f"case {i} ({desc}): {o.reason}; running it once more",
                                attempt=o.job["attempt"]))
                ex.submit({**o.job, "attempt": o.job["attempt"] + 1})
                continue
            if row is None:
                row = {"case": i, **cases[i],
                       "error": f"WorkerLost: {o.reason} (the second time; the case was retried once)"}
            done[i] = row
            pending.discard(i)
            save()
            emit(SweepEvent("failed" if row["error"] else "finished", i,
                            f"case {i} ({desc}): {row['error']}" if row["error"] else desc,
                            attempt=o.job["attempt"]))
            if progress:
                progress(len(done), total)
        now = time.monotonic()
        if ex.alive() > 0:
            seen_alive = now
        elif now - seen_alive > worker_timeout:
            where = f" ({out / 'sweep.csv'}; run the same command again to resume)" if out is not None else ""
            raise RockisoError(f"no {ex.kind} worker alive for {worker_timeout:g} s: stopped with "
                               f"{len(done)} of {total} cases done{where}")
