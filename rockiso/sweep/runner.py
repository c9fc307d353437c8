"""Parameter and sea-state sweeps: one scenario, many cases, run in parallel, each case kept as it ends.

A sweep varies scenario parameters (``component.parameter``) over lists of values, as a full grid
(default) or zipped, runs every case with the fmpy engine, and collects each case's summary figures
into one table. Cases run in worker processes: a local pool by default, or a Dask cluster
(``BatchOptions(executor="dask")``: a scheduler address, or a local cluster on loopback when none is
given). The analyses (assess, design) hand it a case function of their own.

What a sweep guarantees (docs/sweeps.md):

- **Checked first.** Everything checkable fails before the first case, in one line: the scenario,
  every case's parameters (applied to the scenario bound once in this process), the output folder,
  the metric, and a
  Dask scheduler's reachability (within Dask's ``distributed.comm.timeouts.connect``).
- **The scenario travels as data.** Workers get one self-contained ``.ssp`` (the bound scenario with
  the experiment and the fixed ``sets`` applied, FMUs inside) and unpack it once per process: they
  need neither the scenario's path nor the FMU folder, so a relative path works on any cluster.
- **Kept as it finishes.** With ``out``, ``sweep.csv`` is rewritten atomically after every finished
  case (rockiso.files), so an interrupted or killed sweep leaves a valid CSV of the finished cases;
  ``sweep.json`` holds the sweep's definition from the start.
- **Resumed.** Run again with the same definition (scenario content, FMUs, experiment, sets, axes,
  mode, case function), a sweep runs only the cases missing from ``sweep.csv`` or failed there; ``restart``
  starts over; a ``sweep.csv`` of another definition is refused, never mixed.
- **Lost workers.** A case whose worker process died (killed, crashed; Dask's KilledWorker) is run
  once more on another worker, then recorded as failed with the reason; a failing case never stops
  the others. With no worker alive for ``worker_timeout`` seconds the sweep stops with a message,
  keeping what it has.

Example::

    from rockiso.run import prepare
    from rockiso.sweep import BatchOptions, parse_axis, run_sweep
    res = run_sweep(prepare("paper-fig12", stop_time=72), [parse_axis("isolator.k=100,200,300,400")],
                    options=BatchOptions(workers=2, out="results/k"))
    res.table["isolator.phi:steady_amplitude"]
"""
from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import files
from ..binding import BoundScenario
from ..errors import RockisoError
from ..export import ssp_bytes, ssp_members
from ..files import check_writable_folder
from ..provenance import provenance
from ..quantities import is_platform_angle
from ..run import check_isolator_cost, prepare
from .cases import SweepAxis, case_sets, describe_case, make_cases
from .executors import DaskCluster, LocalPool
from .options import BatchOptions, SweepEvent, SweepInterrupted
from .result import SweepResult
from .store import check_out, fingerprint, lock_out, resume_rows, sweep_bytes
from .worker import METRICS, CaseFunction, function_name

__all__ = ["run_sweep", "valid_metrics", "check_metric", "MAX_ATTEMPTS"]

#: Figures that exist only for the platform angles, and only when the scenario has a base angle.
REDUCTIONS = ("reduction", "rms_reduction")
#: From this many cases on, a sweep says that it is checking them before it runs the first (about
#: 0.2-2 ms a case: the sets applied, the damper's cost estimated once per parameter set).
MANY_CASES = 1000
#: A case is run at most this often when its worker dies under it (the first run and one retry).
MAX_ATTEMPTS = 2


def valid_metrics(bound) -> list[str]:
    """Every ``component.output:figure`` a sweep of ``bound`` tabulates (Results.summary's rule: the
    reductions for the platform angles, when the scenario has a base angle)."""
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


def check_metric(metric: str | None, bound) -> None:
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




# ---------------------------------------------------------------------------------- the sweep

def run_sweep(scenario, axes: list[SweepAxis], *, mode: str = "grid", metric: str | None = None,
              case_function: CaseFunction | None = None, own_files: tuple[str, ...] = (),
              options: BatchOptions | None = None) -> SweepResult:
    """Run every case of a sweep; see the module docstring.

    ============== =================================================================================
    scenario       a BoundScenario (``rockiso.run.prepare(spec, stop_time=..., step=..., sets=[...],
                   fmu_dir=...)``: the experiment and the fixed sets every case shares), or what
                   ``prepare`` takes (a name under scenarios/, a folder, an .ssd, an .ssp, a
                   Scenario), prepared on its own defaults
    axes           SweepAxis list (parse_axis("isolator.k=100,200"))
    mode           "grid" (every combination, default) or "zip"
    metric         what sweep.png shows (checked before the first case)
    case_function  run in the worker instead of a run's summary: ``f(bound, sets) -> {figure:
                   float}``, with ``bound`` the sweep's scenario bound once in that worker process
                   and ``sets`` the case's own (``bound.with_sets(sets)`` applies them;
                   rockiso.analysis.assess.assess_case); a module-level function, which the workers
                   import by its name; that name is part of the definition a resumed sweep matches
    own_files      the files of the command that runs the sweep (assess, design), allowed in ``out``
    options        BatchOptions: executor, workers, scheduler, worker timeout, restart, out,
                   progress, events
    ============== =================================================================================

    Raises RockisoError before any case runs for anything checkable; SweepInterrupted on Ctrl-C.
    """
    options = options or BatchOptions()
    options.check()
    out = options.out_path
    if out is not None:  # first: a folder that is not the sweep's is refused before any work
        check_out(out, own_files)
    cases = make_cases(axes, mode)
    base = scenario if isinstance(scenario, BoundScenario) else prepare(scenario)
    if len(cases) >= MANY_CASES:  # a line at once: checking 1e5 cases takes a minute or more
        options.emit(SweepEvent("checking", -1, f"checking the {len(cases)} cases before any of them runs"))
    for case in cases:  # every case's sets applied here: all --param errors before any run
        sets = case_sets(case)
        try:
            check_isolator_cost(base.with_sets(sets))  # and a damper too stiff to run
        except RockisoError as exc:
            # named as the case the caller gave, not as a --set it never wrote
            why = str(exc)
            for text in sets:
                why = why.replace(f"--set {text!r}: ", "", 1)
            raise RockisoError(f"the case {', '.join(sets)}: {why}") from None
    check_metric(metric, base)
    if out is not None:  # the room its files take, now that the cases and the outputs are known
        check_writable_folder(out, f"--out {out}", sweep_bytes(len(cases), base),
                              f"sweep.csv, sweep.json and the plots of {len(cases)} case{'' if len(cases) == 1 else 's'}")

    scn = base.scenario
    digest = fingerprint(ssp_members(base))
    definition = {"scenario": scn.name, "origin": str(scn.origin), "fingerprint": digest, "mode": mode,
                  "axes": {a.name: list(a.values) for a in axes}, "sets": list(base.sets),
                  "stop_time": float(scn.stop_time), "step": float(scn.step_size)}
    if case_function is not None:
        definition["case_function"] = function_name(case_function)
    run = _SweepRun(base=base, cases=cases, axes=list(axes), definition=definition, digest=digest,
                    options=options, out=out, metric=metric, case_function=case_function,
                    own_files=tuple(own_files))
    try:
        return run.run()
    finally:
        run.unlock()


@dataclass
class _SweepRun:
    """One sweep, checked and about to run (what :func:`run_sweep` made of its arguments): which cases
    are still to run, where they run, where their rows go, and the lock on ``out``."""

    base: BoundScenario  # the experiment and the fixed sets applied
    cases: list[dict[str, str]]
    axes: list[SweepAxis]
    definition: dict  # what resuming compares
    digest: str  # the archive's fingerprint
    options: BatchOptions
    out: Path | None
    metric: str | None
    case_function: CaseFunction | None
    own_files: tuple[str, ...] = ()  # the files of the command around the sweep (their stale temporaries go too)
    lock: object = None  # the open out/.sweep.lock while this sweep holds the folder
    made_out: bool = False  # this sweep made the folder out
    done: dict = field(default_factory=dict)  # case index -> row
    result: SweepResult | None = None
    _lines: dict = field(default_factory=dict)  # sweep.csv lines kept between saves

    def __post_init__(self) -> None:
        # the folder is locked while this sweep reads and writes it (made only when the first file is written)
        if self.out is not None and self.out.is_dir():
            self.lock = lock_out(self.out, self.own_files)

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
        self.result.rows = [self.done[i] for i in sorted(self.done)]
        if self.out is not None:
            try:
                files.atomic_write_bytes(self.out / "sweep.csv", self.result.csv_bytes(self._lines))
            except OSError as exc:
                raise RockisoError(f"--out {self.out}: cannot write sweep.csv: {exc.strerror or exc}") from None

    def run(self) -> SweepResult:
        out, cases, opts = self.out, self.cases, self.options
        untrusted: list[str] = []
        rows: dict[int, dict] = {} if (out is None or opts.restart) else \
            resume_rows(out, self.definition, cases, self.axes, untrusted)
        kept = {i: r for i, r in rows.items() if not r["error"]}
        todo = [i for i in range(len(cases)) if i not in kept]
        if untrusted:
            shown = ", ".join(untrusted[:5]) + (", ..." if len(untrusted) > 5 else "")
            opts.emit(SweepEvent("resumed", -1, f"{len(untrusted)} row{'s' if len(untrusted) > 1 else ''} of "
                                                f"{out / 'sweep.csv'} (case {shown}) do not match their check "
                                                f"(changed since they were written): run again"))
        if kept:
            opts.emit(SweepEvent("resumed", -1, f"resuming: {len(kept)} of {len(cases)} cases are done in "
                                                f"{out / 'sweep.csv'}; running the other {len(todo)}" if todo else
                                 f"nothing to run: all {len(cases)} cases are done in {out / 'sweep.csv'} "
                                 f"(--restart runs them again)"))
        workers = opts.workers or max(1, min(len(todo), os.cpu_count() or 1))
        d = self.definition
        self.result = SweepResult(self.base.scenario.name, list(self.axes), [], opts.executor,
                                  {"mode": d["mode"], "sets": d["sets"], "stop_time": d["stop_time"],
                                   "step": d["step"], "workers": workers, "resumed": len(kept), "retried": [],
                                   "provenance": provenance(self.base)},
                                  self.base.output_units(), d, complete=not todo, metric=self.metric)
        self.done = dict(rows) if not todo else dict(kept)  # failed rows are run again
        if todo:
            archive = ssp_bytes(self.base)
            ex = (LocalPool(workers, archive, opts.emit) if opts.executor == "local"
                  else DaskCluster(opts.scheduler, workers, archive, self.digest, opts.emit))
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
        out = self.out
        if self.lock is None:
            self.made_out = not out.exists()
            self.lock = lock_out(out, self.own_files)
        try:
            files.atomic_write_bytes(out / "sweep.json", self.result.summary_bytes())
            if self.options.restart:
                (out / "sweep.png").unlink(missing_ok=True)
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write: {exc.strerror or exc}") from None

    def _run_cases(self, ex, todo: list[int]) -> None:
        """Submit the cases, collect their rows (saving each), retry lost ones once, watch the workers."""
        cases, done, emit, progress = self.cases, self.done, self.options.emit, self.options.progress
        origin = str(self.base.scenario.origin or self.base.scenario.name)
        total = len(cases)
        for i in todo:
            ex.submit({"index": i, "case": cases[i], "sets": case_sets(cases[i]), "digest": self.digest,
                       "origin": origin, "attempt": 1, "function": self.case_function})
        if progress:
            progress(len(done), total)
        pending = set(todo)
        seen_alive = time.monotonic()
        while pending:
            for o in ex.outcomes(1.0):
                i, desc = o.job["index"], describe_case(o.job["case"])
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
            elif now - seen_alive > self.options.worker_timeout:
                where = f" ({self.out / 'sweep.csv'}; run the same command again to resume)" \
                    if self.out is not None else ""
                raise RockisoError(f"no {ex.kind} worker alive for {self.options.worker_timeout:g} s: stopped with "
                                   f"{len(done)} of {total} cases done{where}")
