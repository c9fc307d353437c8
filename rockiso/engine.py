"""A fixed-step co-simulation master on fmpy's low-level FMI 2.0 API.

Semantics (the same as libcosim's fixed-step algorithm, so that both agree to rounding):

1. every FMU is instantiated (``file:///`` resource URI with a plain path), its ``.ssv`` parameters are
   set, then ``setupExperiment`` and ``enterInitializationMode``;
2. initialization propagation: N rounds (N = number of components) of "set the inputs, read the
   outputs, copy each connection's output to its input"; then ``exitInitializationMode``, read the
   outputs once more and transfer them: row 0 of the results holds these outputs at t0;
3. step n (t_n = t0 + n*h from the integer counter n, never accumulated):

   - Jacobi (default, libcosim's): every FMU steps from t_n with the inputs of t_n, then all outputs
     (now at t_{n+1}) are read and transferred. Each connection therefore adds one macro step of delay
     to a direct feed-through.
   - Gauss-Seidel: the FMUs step one after the other in dependency order (sources first); an FMU's
     inputs are set from its upstream FMUs' outputs at t_{n+1} just before it steps from t_n.

Every FMU is terminated and freed on success and on error; the unzipped FMUs are deleted. Ctrl-C
(SIGINT) is deferred to the next macro step while a run is on (see :class:`DeferredInterrupt`).
"""
from __future__ import annotations

import ctypes
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
    fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.fmi1 import FMICallException

from .binding import BoundComponent, BoundScenario
from .errors import RockisoError

__all__ = ["run_fmpy", "dependency_order", "ALGORITHMS", "RunStats", "DeferredInterrupt"]

ALGORITHMS = ("jacobi", "gauss-seidel")
_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]

# Raw prototypes taking plain addresses: the step loop passes pointers into pre-built arrays without
# fmpy's per-call wrapper, argument conversion and status check (see the note's per-step costs).
_PROTO_DOSTEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
_PROTO_RW = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)


@dataclass
class RunStats:
    n_steps: int
    wall_time: float          # s, the step loop only
    us_per_step: float
    algorithm: str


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


class DeferredInterrupt:
    """Ctrl-C during a run, made safe. pythonfmu runs the FMUs' Python code in this interpreter; a
    KeyboardInterrupt raised inside it takes pythonfmu's error path, and the process then crashes in
    the garbage collector (SIGSEGV at exit). Between :meth:`start` and :meth:`stop` the first SIGINT
    only sets ``flag[0]``; the master checks it between macro steps, frees every FMU and raises
    KeyboardInterrupt (:meth:`check`). A second Ctrl-C interrupts at once. Only in the main thread
    and only over Python's default handler (a custom handler is left alone)."""

    def __init__(self) -> None:
        self.flag = [False]
        self._prev = None

    def start(self) -> "DeferredInterrupt":
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._prev = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame) -> None:
        self.flag[0] = True
        signal.signal(signal.SIGINT, self._prev)

    def stop(self) -> None:
        if self._prev is not None:
            signal.signal(signal.SIGINT, self._prev)
            self._prev = None

    def check(self) -> None:
        if self.flag[0]:
            raise KeyboardInterrupt

    def __enter__(self) -> "DeferredInterrupt":
        return self.start()

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.stop()
        if exc_type is None:
            self.check()
        return False


class _Logger:
    """Collects the FMUs' log messages so that an error can quote them."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, int, str]] = []

    def __call__(self, component, instance_name, status, category, message) -> None:
        try:
            text = message.decode("utf-8", "replace") if message else ""
            name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        except Exception:  # pragma: no cover - never raise into C
            return
        self.messages.append((name, int(status), text))
        del self.messages[:-50]

    def last_for(self, name: str) -> str:
        """The most telling recent message of an instance: the FMU's own error text rather than
        pythonfmu's generic "Fatal py exception ... unknown error" that follows it."""
        generic = ("unknown error", "Fatal py exception")
        mine = [(st, text.strip()) for inst, st, text in self.messages if inst == name and text.strip()]
        for st, text in reversed(mine):
            if st >= 2 and not any(g in text for g in generic):
                return text.splitlines()[-1]
        return mine[-1][1].splitlines()[-1] if mine else ""


def _callbacks(logger: _Logger) -> fmi2CallbackFunctions:
    from fmpy.fmi2 import calloc, free
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy  # formats the variadic message in C
        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # pragma: no cover
        pass
    return cb


class _Slave:
    """One instantiated FMU with the arrays of its step loop."""

    def __init__(self, bc: BoundComponent, unzip_dir: Path, callbacks, logger: _Logger):
        self.bc, self.name, self.logger = bc, bc.name, logger
        self.fmu = FMU2Slave(guid=bc.md.guid, unzipDirectory=str(unzip_dir),
                             modelIdentifier=bc.md.coSimulation.modelIdentifier, instanceName=bc.name)
        self.instantiated = False
        self.initialized = False
        self._callbacks = callbacks
        self._unzip = unzip_dir

    def call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except FMICallException as exc:
            msg = self.logger.last_for(self.name)
            raise RockisoError(f"component '{self.name}' ({self.bc.fmu.name}): {what} failed with status "
                               f"{_STATUS[exc.status] if 0 <= exc.status < 6 else exc.status}"
                               f"{': ' + msg if msg else ''}") from None

    def instantiate(self) -> None:
        # fmpy builds the URI with Path.as_uri(), which percent-escapes; pythonfmu segfaults on any
        # escape but %20, so pass file:///<plain path> ourselves.
        resources = Path(self._unzip, "resources").resolve()
        uri = "file://" + resources.as_posix() if resources.as_posix().startswith("/") \
            else "file:///" + resources.as_posix()
        if re.search("%[0-9A-Fa-f]{2}", uri):  # pythonfmu would decode it and crash on the missing folder
            raise RockisoError(f"component '{self.name}': the FMU was unpacked into {resources}, whose name "
                               f"holds a %-escape; set TMPDIR to a folder without one")
        f = self.fmu
        f.callbacks = self._callbacks
        f.component = f.fmi2Instantiate(self.name.encode(), 1, f.guid.encode(), uri.encode(),
                                        ctypes.byref(self._callbacks), 0, 1)
        if not f.component:
            msg = self.logger.last_for(self.name)
            raise RockisoError(f"component '{self.name}' ({self.bc.fmu.name}): fmi2Instantiate failed"
                               f"{': ' + msg if msg else ''}")
        self.instantiated = True
        addr = f.component if isinstance(f.component, int) else ctypes.cast(f.component, ctypes.c_void_p).value
        self.addr = addr
        self.raw_do_step = _PROTO_DOSTEP(("fmi2DoStep", f.dll))
        self.raw_get_real = _PROTO_RW(("fmi2GetReal", f.dll))
        self.raw_set_real = _PROTO_RW(("fmi2SetReal", f.dll))

    def set_parameters(self) -> None:
        """The .ssv values, one call per parameter so that a rejected one is named exactly."""
        setters = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                   "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}
        for p in self.bc.component.parameters.values():
            vr = self.bc.variables[p.name].valueReference
            self.call(f"setting parameter {p.name} = {p.value!r}{' (' + p.origin + ')' if p.origin else ''}",
                      setters[p.type], [vr], [p.value])

    def free(self) -> None:
        f = self.fmu
        if self.instantiated:
            try:
                if self.initialized:
                    f.fmi2Terminate(f.component)
            except Exception:
                pass
            try:
                f.fmi2FreeInstance(f.component)
            except Exception:
                pass
            self.instantiated = False
        try:
            f.freeLibrary()
        except Exception:
            pass


def _progress_printer(total: int) -> Callable[[int], None] | None:
    if not sys.stderr.isatty():
        return None
    width = 30
    state = {"last": -1.0}

    def show(n: int) -> None:
        frac = n / total
        now = time.monotonic()
        if n < total and now - state["last"] < 0.1:
            return
        state["last"] = now
        filled = int(width * frac)
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * frac:5.1f}% ({n}/{total} steps)")
        if n >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def run_fmpy(bound: BoundScenario, algorithm: str = "jacobi",
             progress: Callable[[int], None] | bool | None = None,
             stats: list | None = None) -> tuple[list[str], np.ndarray]:
    """Run the bound scenario; return (column names, 2-D float array): column 0 is time, then every
    output of every component as ``component.variable``, one row per communication point t_0..t_N.

    ``progress``: a callback ``f(steps_done)``, or True for a terminal progress bar on stderr (shown
    only when stderr is a terminal). ``stats``: if a list, a :class:`RunStats` is appended.
    """
    if algorithm not in ALGORITHMS:
        raise RockisoError(f"unknown algorithm {algorithm!r}: choose {' or '.join(ALGORITHMS)}")
    scn = bound.scenario
    n_steps = scn.n_steps
    h, t0 = float(scn.step_size), float(scn.start_time)
    if progress is True:
        progress = _progress_printer(n_steps)
    elif progress is False:
        progress = None

    comps = bound.components
    index = {c.name: i for i, c in enumerate(comps)}
    # result columns: every output of every component
    columns = ["time"]
    col_of: dict[tuple[str, str], int] = {}
    out_vrs: list[list[int]] = []
    for c in comps:
        vrs = []
        for v in c.outputs():
            if v.type != "Real":
                continue
            col_of[(c.name, v.name)] = len(columns)
            columns.append(f"{c.name}.{v.name}")
            vrs.append(v.valueReference)
        out_vrs.append(vrs)
    for conn in scn.connections:
        for cname, vname in ((conn.start_element, conn.start_connector),):
            v = bound.component(cname).variables[vname]
            if v.type != "Real":
                raise RockisoError(f"{scn.ssd_path}: connection {conn}: only Real connections are "
                                   f"supported by the fmpy engine ({v.type})")
    ncol = len(columns)
    data = np.zeros((n_steps + 1, ncol))
    row_bytes = ncol * 8

    # per target component: input vrs and the result columns that feed them
    in_vrs: list[list[int]] = [[] for _ in comps]
    in_src: list[list[int]] = [[] for _ in comps]
    for conn in scn.connections:
        j = index[conn.end_element]
        in_vrs[j].append(bound.component(conn.end_element).variables[conn.end_connector].valueReference)
        in_src[j].append(col_of[(conn.start_element, conn.start_connector)])

    tmp = Path(tempfile.mkdtemp(prefix="rockiso-run-"))
    logger = _Logger()
    callbacks = _callbacks(logger)
    slaves: list[_Slave] = []
    interrupt = DeferredInterrupt().start()
    interrupted = interrupt.flag
    try:
        for i, c in enumerate(comps):
            unzip = Path(extract(str(c.fmu), unzipdir=str(tmp / f"{i}_{c.name}")))
            slaves.append(_Slave(c, unzip, callbacks, logger))
        for s in slaves:
            s.instantiate()
        for s in slaves:
            s.set_parameters()
        for s in slaves:
            s.call("fmi2SetupExperiment", s.fmu.setupExperiment, None, t0, float(scn.stop_time))
        for s in slaves:
            s.call("fmi2EnterInitializationMode", s.fmu.enterInitializationMode)
            s.initialized = True
        interrupt.check()

        # pre-built arrays: outputs are read straight into the current result row; an FMU's inputs
        # are passed as a pointer into that row when their sources are adjacent columns in order
        # (wave.theta, theta_dot, theta_ddot -> isolator), else gathered into one buffer.
        nouts = [len(v) for v in out_vrs]
        first_col = []
        col = 1
        for k in nouts:
            first_col.append(col)
            col += k
        out_vr_arr = [(ctypes.c_uint * max(k, 1))(*vrs) for k, vrs in zip(nouts, out_vrs)]
        in_vr_arr = [(ctypes.c_uint * max(len(v), 1))(*v) for v in in_vrs]
        in_buf = [np.zeros(max(len(v), 1)) for v in in_vrs]
        base = data.ctypes.data
        getters = []
        for i, s in enumerate(slaves):
            getters.append((s.raw_get_real, s.addr, ctypes.addressof(out_vr_arr[i]), nouts[i],
                            first_col[i] * 8) if nouts[i] else None)
        setters = []
        for j, s in enumerate(slaves):
            src = in_src[j]
            if not src:
                setters.append(None)
                continue
            adjacent = src == list(range(src[0], src[0] + len(src)))
            setters.append((s.raw_set_real, s.addr, ctypes.addressof(in_vr_arr[j]), len(src),
                            src[0] * 8 if adjacent else None, np.array(src, dtype=np.intp), in_buf[j],
                            in_buf[j].ctypes.data))

        def read_outputs(row: int, i: int) -> None:
            g = getters[i]
            if g is not None:
                fn, addr, vrs, n, off = g
                if fn(addr, vrs, n, base + row * row_bytes + off) > 1:
                    slaves[i].call("fmi2GetReal", slaves[i].fmu.getReal, out_vrs[i])

        def write_inputs(row: int, j: int) -> None:
            p = setters[j]
            if p is not None:
                fn, addr, vrs, n, off, idx, buf, buf_addr = p
                if off is not None:
                    ptr = base + row * row_bytes + off
                else:
                    np.take(data[row], idx, out=buf)
                    ptr = buf_addr
                if fn(addr, vrs, n, ptr) > 1:
                    vals = list(data[row, idx]) if off is None else list(data[row, off // 8:off // 8 + n])
                    slaves[j].call("fmi2SetReal", slaves[j].fmu.setReal, in_vrs[j], vals)

        all_idx = range(len(slaves))
        for _ in range(len(slaves)):
            for j in all_idx:
                write_inputs(0, j)
            for i in all_idx:
                read_outputs(0, i)
        for s in slaves:
            s.call("fmi2ExitInitializationMode", s.fmu.exitInitializationMode)
        for i in all_idx:
            read_outputs(0, i)
        for j in all_idx:
            write_inputs(0, j)

        tn = _time_grid(t0, h, n_steps)
        data[:, 0] = tn
        order = dependency_order(bound) if algorithm == "gauss-seidel" else list(all_idx)
        do_steps = [(s.raw_do_step, s.addr) for s in slaves]
        # the Jacobi loop, flattened: tuples of (raw function, instance, vr array, count, row offset)
        jacobi = algorithm == "jacobi"
        fast_get = [g for g in getters if g is not None]
        fast_set = [p[:5] for p in setters if p is not None and p[4] is not None]
        gathered = [j for j, p in enumerate(setters) if p is not None and p[4] is None]
        every = max(1, n_steps // 200)
        start = time.perf_counter()
        for n in range(n_steps):
            t = tn[n]
            h = tn[n + 1] - t  # so that t + h lands on t_{n+1} exactly, as in libcosim
            row = n + 1
            if jacobi:
                for fn, addr in do_steps:
                    if fn(addr, t, h, 1) != 0:
                        _step_failed(next(s for s in slaves if s.addr == addr), t, h)
                rowp = base + row * row_bytes
                for fn, addr, vrs, k, off in fast_get:
                    if fn(addr, vrs, k, rowp + off) > 1:
                        _io_failed(slaves, addr, "fmi2GetReal", t)
                for fn, addr, vrs, k, off in fast_set:
                    if fn(addr, vrs, k, rowp + off) > 1:
                        _io_failed(slaves, addr, "fmi2SetReal", t)
                for j in gathered:
                    write_inputs(row, j)
            else:
                data[row, 1:] = data[row - 1, 1:]  # outputs not yet stepped in this macro step: latest
                for i in order:
                    write_inputs(row, i)
                    fn, addr = do_steps[i]
                    if fn(addr, t, h, 1) != 0:
                        _step_failed(slaves[i], t, h)
                    read_outputs(row, i)
            if interrupted[0]:
                raise KeyboardInterrupt
            if progress is not None and (n % every == 0 or n == n_steps - 1):
                progress(n + 1)
        wall = time.perf_counter() - start
        if stats is not None:
            stats.append(RunStats(n_steps, wall, 1e6 * wall / n_steps, algorithm))
    finally:
        for s in slaves:
            s.free()
        shutil.rmtree(tmp, ignore_errors=True)
        # pythonfmu puts each instance's resources folder on sys.path and never takes it off: without
        # this, a sweep worker's sys.path grows by three dead entries per run
        sys.path[:] = [p for p in sys.path if not p.startswith(str(tmp))]
        interrupt.stop()
    interrupt.check()  # a Ctrl-C after the last step
    return columns, data


def _time_grid(t0: float, h: float, n_steps: int) -> list[float]:
    """t_n = t0 + n*h from the integer n. When t0 and h are whole nanoseconds (always, in practice) the
    value is computed as libcosim does, (t0_ns + n*h_ns) / 1e9: the correctly rounded t0 + n*h, and
    the very same doubles libcosim hands to doStep (an FMU that differences communication times,
    e.g. to extrapolate its inputs, then sees identical numbers in both engines). The step handed to
    doStep is t_{n+1} - t_n, libcosim's to_double_duration: t_n + h_n then equals t_{n+1} exactly
    (Sterbenz), so the FMUs' own clocks stay on the grid."""
    h_ns, t0_ns = round(h * 1e9), round(t0 * 1e9)
    if h_ns > 0 and h_ns == h * 1e9 and t0_ns == t0 * 1e9 and abs(h_ns / 1e9 - h) <= 0.0:
        return [(t0_ns + n * h_ns) / 1e9 for n in range(n_steps + 1)]
    return [t0 + n * h for n in range(n_steps + 1)]


def _io_failed(slaves: list[_Slave], addr: int, what: str, t: float) -> None:
    slave = next(s for s in slaves if s.addr == addr)
    msg = slave.logger.last_for(slave.name)
    raise RockisoError(f"component '{slave.name}' ({slave.bc.fmu.name}): {what} at t = {t:.6g} s failed"
                       f"{': ' + msg if msg else ''}")


def _step_failed(slave: _Slave, t: float, h: float) -> None:
    msg = slave.logger.last_for(slave.name)
    raise RockisoError(f"component '{slave.name}' ({slave.bc.fmu.name}): fmi2DoStep from t = {t:.6g} s "
                       f"(h = {h:g} s) did not complete{': ' + msg if msg else ''}")
