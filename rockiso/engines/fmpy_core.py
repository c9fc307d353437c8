"""The parts of rockiso's fmpy master that a whole run (:mod:`.fmpy_master`) and a session stepped
by its caller (:mod:`.session`) share: the run plan (which value references go to which result
column), the ports that move one instance's values between it and the result array, the
initialization, the Jacobi macro step in Python, the table the compiled loop (:mod:`.step_loop`)
takes, and where the FMUs are unpacked. The semantics are the master's (module docstring of
:mod:`.fmpy_master`)."""
from __future__ import annotations

import ctypes
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy import extract

from ..binding import BoundScenario
from ..errors import RockisoError
from ..paths import unpacked_fmu_cache
from .common import time_slice
from .fmpy_instance import FmpyInstance
from .reuse import unpacked
from .step_loop import Port

__all__ = ["ComponentPlan", "RunPlan", "dependency_order", "plan_run", "Ports", "call_name", "step_failed",
           "initialize", "jacobi_step", "compilable", "compiled_failure", "port_table", "temp_error",
           "unpacked_fmu", "unpack_fmu", "FMI3_NAMES"]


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
    start_time: float                # t_0, s
    step_size: float                 # h, s: t_n = time_slice(t_0, h, n, n)
    n_steps: int                     # N
    order: list[int]                 # the order of the Gauss-Seidel sweep

    def times(self, n_from: int, n_to: int) -> list[float]:
        """t_n_from .. t_n_to (see :func:`~.common.time_grid`)."""
        return time_slice(self.start_time, self.step_size, n_from, n_to)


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
    return RunPlan(columns, components, float(scn.start_time), float(scn.step_size), scn.n_steps,
                   dependency_order(bound))


class Ports:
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
                raise self.inst.fail(f"{call_name(self.inst, 'GetReal')} at t = {t:.6g} s")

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
            raise self.inst.fail(f"{call_name(self.inst, 'SetReal')} at t = {t:.6g} s")


FMI3_NAMES = {"GetReal": "fmi3GetFloat64", "SetReal": "fmi3SetFloat64", "DoStep": "fmi3DoStep"}


def call_name(inst: FmpyInstance, name: str) -> str:
    """The FMI function ``name`` (FMI 2.0 spelling) as the instance's FMI version calls it."""
    return FMI3_NAMES[name] if getattr(inst, "fmi", 2) == 3 else f"fmi2{name}"


def step_failed(inst: FmpyInstance, t: float, h: float) -> RockisoError:
    msg = inst.log.last_for(inst.name)
    return RockisoError(f"component '{inst.name}' ({inst.bc.fmu.name}): {call_name(inst, 'DoStep')} from t = {t:.6g} s "
                        f"(h = {h:g} s) did not complete{': ' + msg if msg else ''}")


def initialize(ports: list[Ports], t0: float) -> None:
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


def jacobi_step(ports: list[Ports]) -> Callable[[int, float, float], None]:
    """One Jacobi macro step in Python, ``step(row, t, h)``: every FMU steps from t, then its
    outputs are read into ``row`` and the inputs set from it (the calls flattened once, here)."""
    do_steps = [(p.inst.raw_do_step, p.inst.addr, p.inst) for p in ports]
    gets = [p.getter + (p.inst,) for p in ports if p.getter is not None]
    sets = [p.setter + (p.inst,) for p in ports if p.setter is not None]
    gathered = [p for p in ports if p.gathers]
    base, row_bytes = ports[0].base, ports[0].row_bytes

    def step(row: int, t: float, h: float) -> None:
        for fn, addr, inst in do_steps:
            if fn(addr, t, h, 1) != 0:
                raise step_failed(inst, t, h)
        rowp = base + row * row_bytes
        for fn, addr, vrs, k, off, inst in gets:
            if fn(addr, vrs, k, rowp + off) > 1:
                raise inst.fail(f"{call_name(inst, 'GetReal')} at t = {t:.6g} s")
        for fn, addr, vrs, k, off, inst in sets:
            if fn(addr, vrs, k, rowp + off) > 1:
                raise inst.fail(f"{call_name(inst, 'SetReal')} at t = {t:.6g} s")
        for p in gathered:
            p.write(row, t)

    return step


def _native(fn):
    """The library's own entry point behind ``fn``: ``fn`` itself (an FMI 2.0 ctypes function
    pointer), or the FMI 3.0 function an adapter of fmpy_instance._raw_fmi3 calls; else None."""
    if isinstance(fn, ctypes._CFuncPtr):
        return fn
    native = getattr(fn, "native", None)
    return native if isinstance(native, ctypes._CFuncPtr) else None


def compilable(p: Ports) -> bool:
    """Whether the compiled loop can make this port's calls: its inputs need no gathering and its
    entry points are the library's own functions (FMI 2.0 ctypes function pointers, or the FMI 3.0
    ones behind an instance's adapters: step_loop.c calls those with their own signatures)."""
    fns = [p.inst.raw_do_step] + [x[0] for x in (p.getter, p.setter) if x is not None]
    return not p.gathers and all(_native(f) is not None for f in fns)


def compiled_failure(ports: list[Ports], tn, failed: int, which: int, what: int) -> RockisoError:
    """The error of step_loop.c's failure report: step ``failed`` (from tn[failed]), port ``which``,
    call ``what`` (0 fmi2DoStep, 1 fmi2GetReal, 2 fmi2SetReal), named as the Python loop names it."""
    inst, t = ports[which].inst, float(tn[failed])
    if what == 0:
        return step_failed(inst, t, float(tn[failed + 1]) - t)
    return inst.fail(f"{call_name(inst, ('GetReal', 'SetReal')[what - 1])} at t = {t:.6g} s")


def port_table(ports: list[Ports]):
    """The ports as step_loop.c's ``rk_port`` array (every port :func:`compilable`); it refers to the
    ports' value-reference arrays, which must outlive it."""
    def address(fn) -> int:
        return ctypes.cast(fn, ctypes.c_void_p).value

    table = (Port * len(ports))()
    for entry, p in zip(table, ports):
        entry.do_step, entry.component = address(_native(p.inst.raw_do_step)), p.inst.addr
        entry.fmi3 = int(getattr(p.inst, "fmi", 2) == 3)
        if p.getter is not None:
            fn, _, vrs, n, off = p.getter
            entry.get, entry.out_vrs, entry.n_out, entry.out_column = address(_native(fn)), vrs, n, off // 8
        if p.setter is not None:
            fn, _, vrs, n, off = p.setter
            entry.set, entry.in_vrs, entry.n_in, entry.in_column = address(_native(fn)), vrs, n, off // 8
    return table


def temp_error(exc: OSError) -> RockisoError:
    return RockisoError(f"the temporary folder {tempfile.gettempdir()} cannot hold the unpacked FMUs: "
                        f"{exc.strerror or exc}; set TMPDIR to a folder with space")


def unpacked_fmu(c) -> Path:
    """A component's FMU unpacked once into the cache (rockiso.engines.reuse)."""
    try:
        return unpacked(c.fmu)
    except OSError as exc:
        raise RockisoError(f"the cache folder {unpacked_fmu_cache()} cannot hold the unpacked FMUs: "
                           f"{exc.strerror or exc}; free space there or set ROCKISO_CACHE to a folder "
                           f"with space") from None


def unpack_fmu(c, folder: Path) -> Path:
    """Unpack a component's FMU into ``folder`` (in the run's temporary folder)."""
    try:
        return Path(extract(str(c.fmu), unzipdir=str(folder)))
    except OSError as exc:
        raise temp_error(exc) from None
