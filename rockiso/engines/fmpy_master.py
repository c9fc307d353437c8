"""rockiso's own fixed-step co-simulation master, on fmpy's low-level FMI 2.0 API.

Semantics (the same as libcosim's fixed-step algorithm, so that both agree to rounding):

1. every FMU is instantiated (an RFC 3986 ``file:`` resource URI), its scenario parameters
   are set, then ``setupExperiment`` and ``enterInitializationMode``;
2. initialization propagation: N rounds (N = number of components) of "set the inputs, read the
   outputs, copy each connection's output to its input"; then ``exitInitializationMode``, read the
   outputs once more and transfer them: row 0 of the results holds these outputs at t0;
3. step n (t_n from :func:`~.common.time_grid`, never accumulated):

   - Jacobi (default, libcosim's): every FMU steps from t_n with the inputs of t_n, then all outputs
     (now at t_{n+1}) are read and transferred. Each connection therefore adds one macro step of delay
     to a direct feed-through.
   - Gauss-Seidel: the FMUs step one after the other in dependency order (sources first); an FMU's
     inputs are set from its upstream FMUs' outputs at t_{n+1} just before it steps from t_n.

The run is planned first (:func:`plan_run`: which value references go to which result column), then
carried out on pre-built ctypes arrays: outputs are read straight into the current row of a buffer of
:data:`~.common.CHUNK_ROWS` rows (:class:`RowBuffer`), and an FMU's inputs are passed as a pointer
into that row when their sources are adjacent columns in order (wave.theta, theta_dot, theta_ddot ->
isolator), else gathered into a buffer first (with the connections' LinearTransformations). Each
full buffer is checked for non-finite values (the error names the component, the output and the
time) and handed to the run's :class:`~.common.RowSink`, so a run's memory does not grow with its
length; when an FMU's step fails, a non-finite value it was fed is blamed on the component that
produced it. Every FMU is terminated and freed on success and on error, the unzipped FMUs are
deleted, and Ctrl-C (and, under the command line, SIGTERM) is deferred to the next macro step
(:class:`~.common.DeferredInterrupt`).
"""
from __future__ import annotations

import contextlib
import ctypes
import math
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..binding import BoundScenario
from ..errors import RockisoError
from ..files import clean_stale_temp_folders, temp_folder
from ..scenario.archive import safe_file_name
from .base import Engine
from .common import (CHUNK_ROWS, ArraySink, DeferredInterrupt, RowSink, RunOutput, RunStats,
                     check_finite)
from .fmpy_core import (ComponentPlan, Ports, RunPlan, compilable, compiled_failure, dependency_order,
                        initialize, jacobi_step, plan_run, port_table, step_failed, temp_error, unpack_fmu,
                        unpacked_fmu)
from .fmpy_instance import FmpyInstance, FmuLog
from .reuse import POOL, reuse_enabled
from . import step_loop
from .coupling import CouplingMonitor, coupling_specs
from .step_loop import SLICE_STEPS

__all__ = ["FmpyEngine", "AdaptiveStep", "RunPlan", "ComponentPlan", "RowBuffer", "plan_run", "dependency_order"]


class RowBuffer:
    """The rows the step loop writes into: ``data`` has ``chunk + 1`` rows, reused for the whole run.
    Row 0 holds t_0 at first and, after each flush, the last row of the previous chunk (the inputs
    of the next step); rows 1..chunk are the chunk being computed. A full chunk is checked for
    non-finite values and handed to the sink."""

    def __init__(self, plan: RunPlan, sink: RowSink, chunk: int = CHUNK_ROWS):
        self.plan, self.sink = plan, sink
        self.chunk = max(1, min(chunk, plan.n_steps))
        self.data = np.zeros((self.chunk + 1, len(plan.columns)))
        self.data[0, 0] = plan.start_time
        self.row = 0  # the row the loop last wrote
        self._first = True

    def flush(self, last: int) -> None:
        """Rows 0 (first chunk only) or 1 .. ``last`` go to the sink; the last becomes row 0."""
        block = self.data[0 if self._first else 1:last + 1]
        check_finite(block, self.plan.columns)
        self.sink.write(block)
        self.data[0] = self.data[last]
        self._first = False

    def blame(self, exc: RockisoError) -> RockisoError:
        """A failed step's error, or, when the rows not yet flushed hold a non-finite value (fed to
        the failing FMU), the error naming the component that produced it."""
        try:
            check_finite(self.data[:self.row + 1], self.plan.columns, then=f"then {exc}")
        except RockisoError as blamed:
            return blamed
        return exc


def _steps(plan: RunPlan, rows: RowBuffer, progress: Callable[[int], None] | None,
           interrupted: list[bool]):
    """(row, t_n, h_n) for every macro step n, row being where its outputs (at t_{n+1}) go in
    ``rows.data``; flushes each full chunk; progress and the deferred Ctrl-C check between steps."""
    n_steps = plan.n_steps
    every = max(1, n_steps // 200)
    n = 0
    while n < n_steps:
        k = min(rows.chunk, n_steps - n)
        tn = plan.times(n, n + k)
        rows.data[1:k + 1, 0] = tn[1:]
        for i in range(k):
            t = tn[i]
            rows.row = i + 1
            yield i + 1, t, tn[i + 1] - t  # h so that t + h lands on t_{n+1} exactly, as in libcosim
            if interrupted[0]:
                raise KeyboardInterrupt
            if progress is not None and ((n + i) % every == 0 or n + i == n_steps - 1):
                progress(n + i + 1)
        rows.flush(k)
        n += k


def run_jacobi(plan: RunPlan, ports: list[Ports], rows: RowBuffer, progress, interrupted) -> None:
    """Every FMU steps from t_n with the inputs of t_n; then all outputs are read and transferred.
    In compiled code (rockiso.engines.step_loop) when it is at hand and every FMU's inputs come
    from adjacent columns; else in Python, with the same calls and results."""
    loop = step_loop.library()
    if loop is not None and all(compilable(p) for p in ports):
        return _run_jacobi_compiled(loop, plan, ports, rows, progress, interrupted)
    step = jacobi_step(ports)
    for row, t, h in _steps(plan, rows, progress, interrupted):
        step(row, t, h)


def _run_jacobi_compiled(loop, plan: RunPlan, ports: list[Ports], rows: RowBuffer, progress,
                         interrupted) -> None:
    """:func:`run_jacobi` with the step loop in C: slices of step_loop.SLICE_STEPS steps, with
    Ctrl-C, progress and the chunk flushes between them, as the Python loop has them between steps."""
    table = port_table(ports)
    data, width = rows.data, rows.data.shape[1]
    which, what = ctypes.c_int(), ctypes.c_int()
    n_steps, n = plan.n_steps, 0
    while n < n_steps:
        k = min(rows.chunk, n_steps - n)
        tn = np.array(plan.times(n, n + k))
        data[1:k + 1, 0] = tn[1:]
        i = 0
        while i < k:
            m = min(SLICE_STEPS, k - i)
            failed = loop(ctypes.addressof(table), len(ports), data.ctypes.data, width, tn.ctypes.data,
                          i, m, ctypes.byref(which), ctypes.byref(what))
            if failed >= 0:
                rows.row = failed + 1
                raise compiled_failure(ports, tn, failed, which.value, what.value)
            i += m
            rows.row = i
            if interrupted[0]:
                raise KeyboardInterrupt
            if progress is not None:
                progress(n + i)
        rows.flush(k)
        n += k


def run_gauss_seidel(plan: RunPlan, ports: list[Ports], rows: RowBuffer, progress, interrupted) -> None:
    """The FMUs step one after the other in dependency order, each with its sources' newest outputs."""
    data = rows.data
    ordered = [ports[i] for i in plan.order]
    for row, t, h in _steps(plan, rows, progress, interrupted):
        data[row, 1:] = data[row - 1, 1:]  # outputs not yet stepped in this macro step: latest
        for p in ordered:
            p.write(row, t)
            if p.inst.raw_do_step(p.inst.addr, t, h, 1) != 0:
                raise step_failed(p.inst, t, h)
            p.read(row, t)


ALGORITHMS = {"jacobi": run_jacobi, "gauss-seidel": run_gauss_seidel}


#: the most communication steps an error-controlled run takes in one interval of its output grid
MAX_STEPS_PER_INTERVAL = 4096


@dataclass
class AdaptiveStep:
    """An error-controlled communication step (Jacobi): every interval of the output grid
    [T_k, T_k+1] (the run's step, ``plan.step_size``) is taken in m_k equal communication steps,
    m_k chosen so that the coupling-error estimate of every connection carrying a value
    (rockiso.engines.coupling: the receiver's own extrapolation against the value that arrived) stays
    within ``tolerance`` (absolute, in the connection's unit). An interval whose estimate exceeds it
    is rejected: every FMU is restored to its state at T_k (fmi2SetFMUstate) and the interval is
    redone with more steps; the outputs are those of the accepted steps only. The next interval
    starts from the m the error model (e ~ H^order) gives, at most halving. ``replay``: the m_k to
    take instead (no control): a run replayed with an adaptive run's ``accepted`` gives its rows.

    ``max_steps_per_interval`` bounds m_k; an interval taken at that bound whose estimate still
    exceeds the tolerance is kept and counted (``over_tolerance``, ``largest_ratio``: the largest
    estimate / tolerance of those), so a tolerance that was not met is said, not hidden.

    After the run: ``accepted`` (m_k per interval), ``rejected`` (intervals redone), ``steps``
    (communication steps kept), ``work`` (steps taken, rejected ones included), ``monitor`` (the coupling estimates of the accepted steps)."""

    tolerance: float
    max_steps_per_interval: int = MAX_STEPS_PER_INTERVAL
    replay: list[int] | None = None
    accepted: list[int] | None = None
    rejected: int = 0
    steps: int = 0
    work: int = 0
    monitor: object = None
    over_tolerance: int = 0
    largest_ratio: float = 0.0


def _sub_times(t0: float, t1: float, m: int) -> list[float]:
    """m equal steps from t0 to t1; the last lands on t1 exactly."""
    h = (t1 - t0) / m
    return [t0 + i * h for i in range(m)] + [t1]


def run_adaptive(plan: RunPlan, ports: list[Ports], rows: RowBuffer, progress, interrupted,
                 control: AdaptiveStep, specs) -> None:
    data = rows.data
    monitor = CouplingMonitor(specs)
    control.monitor, control.accepted = monitor, []
    control.rejected = control.steps = control.work = control.over_tolerance = 0
    control.largest_ratio = 0.0
    values = [s for s in specs if s.derivative == 0]
    tol = float(control.tolerance)
    insts = [p.inst for p in ports]
    do_steps = [(p.inst.raw_do_step, p.inst.addr, p.inst) for p in ports]
    m = 1
    k = 0
    for row, t, h in _steps(plan, rows, progress, interrupted):
        t1 = t + h
        if control.replay is not None:
            m = control.replay[k]
        saved = None if control.replay is not None else [i.call("fmi2GetFMUstate", i.fmu.getFMUstate)
                                                          for i in insts]
        try:
            while True:
                times = _sub_times(t, t1, m)
                taken = np.empty((m, data.shape[1]))
                for i in range(m):
                    ti, hi = times[i], times[i + 1] - times[i]
                    for fn, addr, inst in do_steps:
                        if fn(addr, ti, hi, 1) != 0:
                            raise step_failed(inst, ti, hi)
                    for p in ports:
                        p.read(row, ti)
                    for p in ports:
                        p.write(row, ti)
                    taken[i] = data[row]
                    taken[i, 0] = times[i + 1]
                control.work += m
                if saved is None:
                    break
                worst = monitor.worst(taken, values, tol)  # (max |e| / tol, order) of the interval
                if worst[0] <= 1.0:
                    break
                if m >= control.max_steps_per_interval:  # kept, and said: the tolerance was not met here
                    control.over_tolerance += 1
                    control.largest_ratio = max(control.largest_ratio, float(worst[0]))
                    break
                control.rejected += 1
                for inst, st in zip(insts, saved):
                    inst.call("fmi2SetFMUstate", inst.fmu.setFMUstate, st)
                m = min(control.max_steps_per_interval,
                        max(2 * m, math.ceil(m * 1.1 * worst[0] ** (1.0 / worst[1]))))
        finally:
            if saved is not None:
                for inst, st in zip(insts, saved):
                    with contextlib.suppress(Exception):
                        inst.fmu.freeFMUstate(st)
        data[row, 0] = t1
        monitor.add(taken)
        control.accepted.append(m)
        control.steps += m
        k += 1
        if saved is not None:  # the next interval: as few steps as the error model allows
            ratio, order = worst
            want = math.ceil(m * ratio ** (1.0 / order)) if ratio > 0 else 1
            m = max(1, m // 2, min(want, control.max_steps_per_interval))


_swept_temp_dirs: set[str] = set()


def _clean_stale_run_folders() -> None:
    """A killed run's ``rockiso-run-*`` folders go at the first reusing run of each process (per
    temporary directory): the search lists the whole $TMPDIR, 1-20 ms on a busy machine, and a
    run that reuses its FMUs makes no such folder itself."""
    root = tempfile.gettempdir()
    if root not in _swept_temp_dirs:
        clean_stale_temp_folders("rockiso-run-")
        _swept_temp_dirs.add(root)


class FmpyEngine(Engine):
    name = "fmpy"
    description = "rockiso's own fixed-step master on fmpy's FMI 2.0 API (Jacobi or Gauss-Seidel)"
    algorithms = tuple(ALGORITHMS)

    def run(self, bound: BoundScenario, algorithm: str = "jacobi",
            progress: Callable[[int], None] | None = None, sink: RowSink | None = None,
            adaptive: AdaptiveStep | None = None) -> RunOutput:
        """``adaptive``: an error-controlled step within each interval of the scenario's step (the
        output grid), Jacobi only (:class:`AdaptiveStep`)."""
        plan = plan_run(bound)
        if adaptive is not None and algorithm != "jacobi":
            raise RockisoError(f"an error-controlled step (--step auto) runs Jacobi only, not {algorithm}")
        scn = bound.scenario
        kept = ArraySink() if sink is None else None
        sink = sink or kept
        sink.begin(plan.columns, plan.n_steps + 1)
        rows = RowBuffer(plan, sink)
        reuse = reuse_enabled()  # unpacked FMUs and instances kept between runs (rockiso.engines.reuse)
        log = FmuLog()
        instances: list[FmpyInstance] = []
        folders: list[Path] = []
        completed = False
        interrupt = DeferredInterrupt().start()
        with contextlib.ExitStack() as stack:
            stack.callback(interrupt.stop)
            tmp = None
            if not reuse:
                try:
                    tmp = stack.enter_context(temp_folder("rockiso-run-"))
                except OSError as exc:  # a full or unwritable $TMPDIR
                    raise temp_error(exc) from None
            else:  # (temp_folder does it itself) a killed run's folder goes at the next run anyway
                _clean_stale_run_folders()

            @stack.callback
            def release():
                for inst in instances:
                    if completed and reuse:
                        POOL.release(inst)  # reset and kept for the next run
                    else:
                        inst.free()
                # pythonfmu puts each instance's resources folder on sys.path and never takes it off
                # (rockiso.fmu_src.pythonfmu_compat, 12); the modules it imported from there stay
                resources = tuple(str(Path(f, "resources")) for f in folders)
                sys.path[:] = [p for p in sys.path
                               if not (p.startswith(str(tmp)) if tmp is not None else p in resources)]

            for i, c in enumerate(bound.components):
                folders.append(unpacked_fmu(c) if reuse else unpack_fmu(c, tmp / f"{i}_{safe_file_name(c.name, 'component')}"))
            for c, folder in zip(bound.components, folders):
                if reuse:
                    instances.append(POOL.acquire(c, folder, log))
                else:
                    instances.append(FmpyInstance(c, folder, log=log))
                    instances[-1].instantiate()
            for inst in instances:
                inst.set_parameters()
            for inst in instances:
                inst.setup(float(scn.start_time), float(scn.stop_time))
            interrupt.check()
            ports = [Ports(inst, cp, rows.data) for inst, cp in zip(instances, plan.components)]
            initialize(ports, plan.start_time)
            start = time.perf_counter()
            try:
                if adaptive is not None:
                    run_adaptive(plan, ports, rows, progress, interrupt.flag, adaptive,
                                 coupling_specs(bound, plan.columns))
                else:
                    ALGORITHMS[algorithm](plan, ports, rows, progress, interrupt.flag)
            except RockisoError as exc:
                raise rows.blame(exc) from None
            wall = time.perf_counter() - start
            completed = True
        interrupt.check()  # a Ctrl-C after the last step
        sink.end()
        n = adaptive.steps if adaptive is not None else scn.n_steps
        return RunOutput(plan.columns, kept.data if kept else None, RunStats(n, wall, algorithm),
                         adaptive.monitor.report() if adaptive is not None else None)
