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
carried out on pre-built ctypes arrays: outputs are read straight into the current row of the result
array, and an FMU's inputs are passed as a pointer into that row when their sources are adjacent
columns in order (wave.theta, theta_dot, theta_ddot -> isolator), else gathered into a buffer first.
Every FMU is terminated and freed on success and on error, the unzipped FMUs are deleted, and Ctrl-C
is deferred to the next macro step (:class:`~.common.DeferredInterrupt`).
"""
from __future__ import annotations

import ctypes
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy import extract

from ..binding import BoundScenario
from ..errors import RockisoError
from .base import Engine
from .common import DeferredInterrupt, RunOutput, RunStats, time_grid
from .fmpy_instance import FmpyInstance, FmuLog
from .reuse import POOL, reuse_enabled, unpacked

__all__ = ["FmpyEngine", "RunPlan", "ComponentPlan", "plan_run", "dependency_order"]


@dataclass(frozen=True)
class ComponentPlan:
    """Where one component's values live in the result array."""

    name: str
    output_vrs: tuple[int, ...]      # its Real outputs ...
    first_output_column: int         # ... stored in columns first_output_column, +1, ...
    input_vrs: tuple[int, ...]       # its connected inputs ...
    input_columns: tuple[int, ...]   # ... fed from these columns
    # input = factor * column + offset: the connections' LinearTransformations (None: all identity)
    input_transform: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    @property
    def inputs_adjacent(self) -> bool:
        """The input sources are consecutive columns in order, untransformed: pass a pointer into the row."""
        c = self.input_columns
        return bool(c) and self.input_transform is None and c == tuple(range(c[0], c[0] + len(c)))


@dataclass(frozen=True)
class RunPlan:
    """Everything about a run that is known before the first FMU is loaded."""

    columns: list[str]               # "time", then "component.output" for every Real output
    components: list[ComponentPlan]  # in the scenario's order
    times: list[float]               # t_0 .. t_N
    order: list[int]                 # the order of the Gauss-Seidel sweep


def dependency_order(bound: BoundScenario) -> list[int]:
    """Component indices with sources before the components they feed (Kahn; SSD order breaks ties;
    components on a cycle keep their SSD order after the acyclic part)."""
    names = [c.name for c in bound.components]
    deps = {n: set() for n in names}
    for c in bound.scenario.connections:
        if c.start_element != c.end_element:
            deps[c.end_element].add(c.start_element)
    order: list[str] = []
    while len(order) < len(names):
        ready = [n for n in names if n not in order and deps[n] <= set(order)]
        if not ready:
            order += [n for n in names if n not in order]
            break
        order.append(ready[0])
    return [names.index(n) for n in order]


def plan_run(bound: BoundScenario) -> RunPlan:
    scn = bound.scenario
    columns = ["time"]
    column_of: dict[tuple[str, str], int] = {}
    outputs: dict[str, tuple[int, list[int]]] = {}
    for c in bound.components:
        first, vrs = len(columns), []
        for v in c.outputs():
            if v.type == "Real":
                column_of[(c.name, v.name)] = len(columns)
                columns.append(f"{c.name}.{v.name}")
                vrs.append(v.valueReference)
        outputs[c.name] = (first, vrs)
    inputs: dict[str, tuple[list[int], list[int], list[float], list[float]]] = \
        {c.name: ([], [], [], []) for c in bound.components}
    for conn in scn.connections:
        v = bound.component(conn.start_element).variables[conn.start_connector]
        if v.type != "Real":
            raise RockisoError(f"{scn.ssd_path}: connection {conn}: only Real connections are "
                               f"supported by the fmpy engine ({v.type})")
        vrs, cols, factors, offsets = inputs[conn.end_element]
        vrs.append(bound.component(conn.end_element).variables[conn.end_connector].valueReference)
        cols.append(column_of[(conn.start_element, conn.start_connector)])
        factors.append(float(conn.factor))
        offsets.append(float(conn.offset))

    def transform(name):
        _, _, factors, offsets = inputs[name]
        if all(f == 1.0 for f in factors) and all(o == 0.0 for o in offsets):
            return None
        return tuple(factors), tuple(offsets)

    components = [ComponentPlan(c.name, tuple(outputs[c.name][1]), outputs[c.name][0],
                                tuple(inputs[c.name][0]), tuple(inputs[c.name][1]), transform(c.name))
                  for c in bound.components]
    return RunPlan(columns, components,
                   time_grid(float(scn.start_time), float(scn.step_size), scn.n_steps),
                   dependency_order(bound))


class _Ports:
    """The raw calls that move one instance's values between it and the result array."""

    def __init__(self, inst: FmpyInstance, cp: ComponentPlan, data: np.ndarray):
        self.inst, self.plan = inst, cp
        self.base, self.row_bytes = data.ctypes.data, data.shape[1] * 8
        self.data = data
        self.n_out, self.n_in = len(cp.output_vrs), len(cp.input_vrs)
        self._out_vrs = (ctypes.c_uint * max(self.n_out, 1))(*cp.output_vrs)
        self._in_vrs = (ctypes.c_uint * max(self.n_in, 1))(*cp.input_vrs)
        self._in_idx = np.array(cp.input_columns, dtype=np.intp)
        self._in_buf = np.zeros(max(self.n_in, 1))
        self._factor = self._offset = None
        if cp.input_transform is not None:
            self._factor = np.array(cp.input_transform[0])
            self._offset = np.array(cp.input_transform[1])
        # (function, instance, vr array, count, byte offset in a row): the flattened Jacobi loop
        self.getter = (inst.raw_get_real, inst.addr, ctypes.addressof(self._out_vrs), self.n_out,
                       cp.first_output_column * 8) if self.n_out else None
        self.setter = (inst.raw_set_real, inst.addr, ctypes.addressof(self._in_vrs), self.n_in,
                       cp.input_columns[0] * 8) if cp.inputs_adjacent else None
        self.gathers = self.n_in > 0 and not cp.inputs_adjacent

    def read(self, row: int, t: float) -> None:
        if self.getter is not None:
            fn, addr, vrs, n, off = self.getter
            if fn(addr, vrs, n, self.base + row * self.row_bytes + off) > 1:
                raise self.inst.fail(f"fmi2GetReal at t = {t:.6g} s")

    def write(self, row: int, t: float) -> None:
        if not self.n_in:
            return
        if self.setter is not None:
            fn, addr, vrs, n, off = self.setter
            ptr = self.base + row * self.row_bytes + off
        else:
            fn, addr, vrs, n = (self.inst.raw_set_real, self.inst.addr,
                                ctypes.addressof(self._in_vrs), self.n_in)
            np.take(self.data[row], self._in_idx, out=self._in_buf)
            if self._factor is not None:  # the connections' LinearTransformations
                self._in_buf *= self._factor
                self._in_buf += self._offset
            ptr = self._in_buf.ctypes.data
        if fn(addr, vrs, n, ptr) > 1:
            raise self.inst.fail(f"fmi2SetReal at t = {t:.6g} s")


def _step_failed(inst: FmpyInstance, t: float, h: float) -> RockisoError:
    msg = inst.log.last_for(inst.name)
    return RockisoError(f"component '{inst.name}' ({inst.bc.fmu.name}): fmi2DoStep from t = {t:.6g} s "
                        f"(h = {h:g} s) did not complete{': ' + msg if msg else ''}")


def _initialize(ports: list[_Ports], t0: float) -> None:
    """Initialization propagation, exit initialization mode, and row 0 (see the module docstring)."""
    for _ in range(len(ports)):
        for p in ports:
            p.write(0, t0)
        for p in ports:
            p.read(0, t0)
    for p in ports:
        p.inst.call("fmi2ExitInitializationMode", p.inst.fmu.exitInitializationMode)
    for p in ports:
        p.read(0, t0)
    for p in ports:
        p.write(0, t0)


def _steps(plan: RunPlan, progress: Callable[[int], None] | None, interrupted: list[bool]):
    """(n, t_n, h_n) for every macro step, with progress and the deferred Ctrl-C check between them."""
    tn = plan.times
    n_steps = len(tn) - 1
    every = max(1, n_steps // 200)
    for n in range(n_steps):
        t = tn[n]
        yield n, t, tn[n + 1] - t  # h so that t + h lands on t_{n+1} exactly, as in libcosim
        if interrupted[0]:
            raise KeyboardInterrupt
        if progress is not None and (n % every == 0 or n == n_steps - 1):
            progress(n + 1)


def run_jacobi(plan: RunPlan, ports: list[_Ports], progress, interrupted) -> None:
    """Every FMU steps from t_n with the inputs of t_n; then all outputs are read and transferred."""
    do_steps = [(p.inst.raw_do_step, p.inst.addr, p.inst) for p in ports]
    gets = [p.getter + (p.inst,) for p in ports if p.getter is not None]
    sets = [p.setter + (p.inst,) for p in ports if p.setter is not None]
    gathered = [p for p in ports if p.gathers]
    base, row_bytes = ports[0].base, ports[0].row_bytes
    for n, t, h in _steps(plan, progress, interrupted):
        for fn, addr, inst in do_steps:
            if fn(addr, t, h, 1) != 0:
                raise _step_failed(inst, t, h)
        row = n + 1
        rowp = base + row * row_bytes
        for fn, addr, vrs, k, off, inst in gets:
            if fn(addr, vrs, k, rowp + off) > 1:
                raise inst.fail(f"fmi2GetReal at t = {t:.6g} s")
        for fn, addr, vrs, k, off, inst in sets:
            if fn(addr, vrs, k, rowp + off) > 1:
                raise inst.fail(f"fmi2SetReal at t = {t:.6g} s")
        for p in gathered:
            p.write(row, t)


def run_gauss_seidel(plan: RunPlan, ports: list[_Ports], progress, interrupted) -> None:
    """The FMUs step one after the other in dependency order, each with its sources' newest outputs."""
    data = ports[0].data
    ordered = [ports[i] for i in plan.order]
    for n, t, h in _steps(plan, progress, interrupted):
        row = n + 1
        data[row, 1:] = data[row - 1, 1:]  # outputs not yet stepped in this macro step: latest
        for p in ordered:
            p.write(row, t)
            if p.inst.raw_do_step(p.inst.addr, t, h, 1) != 0:
                raise _step_failed(p.inst, t, h)
            p.read(row, t)


ALGORITHMS = {"jacobi": run_jacobi, "gauss-seidel": run_gauss_seidel}


class FmpyEngine(Engine):
    name = "fmpy"
    description = "rockiso's own fixed-step master on fmpy's FMI 2.0 API (Jacobi or Gauss-Seidel)"
    algorithms = tuple(ALGORITHMS)
    result_copies = 1.0

    def run(self, bound: BoundScenario, algorithm: str = "jacobi",
            progress: Callable[[int], None] | None = None) -> RunOutput:
        plan = plan_run(bound)
        scn = bound.scenario
        data = np.zeros((len(plan.times), len(plan.columns)))
        data[:, 0] = plan.times
        reuse = reuse_enabled()  # unpacked FMUs and instances kept between runs (rockiso.engines.reuse)
        tmp = None if reuse else Path(tempfile.mkdtemp(prefix="rockiso-run-"))
        log = FmuLog()
        instances: list[FmpyInstance] = []
        folders: list[Path] = []
        completed = False
        interrupt = DeferredInterrupt().start()
        try:
            for i, c in enumerate(bound.components):
                folders.append(unpacked(c.fmu) if reuse else
                               Path(extract(str(c.fmu), unzipdir=str(tmp / f"{i}_{c.name}"))))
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
            ports = [_Ports(inst, cp, data) for inst, cp in zip(instances, plan.components)]
            _initialize(ports, plan.times[0])
            start = time.perf_counter()
            ALGORITHMS[algorithm](plan, ports, progress, interrupt.flag)
            wall = time.perf_counter() - start
            completed = True
        finally:
            for inst in instances:
                if completed and reuse:
                    POOL.release(inst)  # reset and kept for the next run
                else:
                    inst.free()
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            # pythonfmu puts each instance's resources folder on sys.path and never takes it off
            # (rockiso.fmu_src.pythonfmu_compat, 7); the modules it imported from there stay loaded
            resources = tuple(str(Path(f, "resources")) for f in folders)
            sys.path[:] = [p for p in sys.path
                           if not (p.startswith(str(tmp)) if tmp is not None else p in resources)]
            interrupt.stop()
        interrupt.check()  # a Ctrl-C after the last step
        return RunOutput(plan.columns, data, RunStats(scn.n_steps, wall, algorithm))
