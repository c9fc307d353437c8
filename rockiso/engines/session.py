"""A co-simulation held open on the fmpy master and stepped by its caller, piece by piece.

:class:`FmpyEngine.run <.fmpy_master.FmpyEngine.run>` runs a bound scenario from its start to its
stop time on one fixed grid. A stepped-sine frequency response (rockiso.analysis.frf) needs the same
master with three freedoms: a communication grid of its own per frequency (a whole number of steps
per period), a component restarted with new parameters while the others carry their state on (the
wave, one harmonic per frequency: fmi2Reset and a new initialization), and the rows handed back as
they are computed. :class:`FmpySession` gives exactly that, on the master's own parts:

* the instances come from the fmpy engine's reuse (:mod:`.reuse`: the FMUs unpacked once into the
  cache, instances of a completed session reset and kept for the next run; ``ROCKISO_REUSE_FMUS=0``:
  fresh ones in a ``rockiso-run-`` temporary folder, deleted after it);
* values move through the master's :class:`~.fmpy_core.RunPlan` columns and ports (one column per
  Real output, connections and their LinearTransformations as in a run), the initialization is the
  master's (N rounds of propagation, then row 0), and every step is the master's Jacobi step
  (module docstring of :mod:`.fmpy_master`, point 3): every FMU steps from t_k with the inputs of
  t_k, then all outputs are read and transferred, in the engine's compiled loop
  (:mod:`.step_loop`) where it runs, else in Python with the same calls;
* every block of rows is checked for non-finite values (the error names the component, the output
  and the time), a failed step names the component (and blames a non-finite value it was fed on its
  producer), and the instances are freed, or reset into the pool after :meth:`FmpySession.close`
  of a session that completed, however the caller ends.

Example (what rockiso.analysis.frf does per frequency)::

    with FmpySession(bound) as s:
        s.initialize(0.0, values={"wave": {"period": 2.0}})
        rows = s.advance([0.0, 0.02, 0.04])          # (2, len(s.columns)): t = 0.02, 0.04
        s.restart("wave", {"period": 1.5}, 0.04)    # the others carry on
        rows = s.advance([0.04, 0.055])
        s.completed = True
"""
from __future__ import annotations

import contextlib
import ctypes
import sys
from pathlib import Path

import numpy as np

from ..binding import BoundScenario
from ..errors import RockisoError
from ..files import clean_stale_temp_folders, temp_folder
from ..scenario.archive import safe_file_name
from .common import CHUNK_ROWS, check_finite
from .fmpy_instance import FmpyInstance, FmuLog
from .fmpy_core import (Ports, compilable, compiled_failure, initialize, jacobi_step, plan_run, port_table, temp_error,
                        unpack_fmu, unpacked_fmu)
from .reuse import POOL, reuse_enabled
from . import step_loop

__all__ = ["FmpySession"]

_SETTERS = {bool: "setBoolean", int: "setInteger", float: "setReal", str: "setString"}


class FmpySession:
    """The bound scenario's FMUs instantiated on the fmpy master, stepped by :meth:`advance`.

    ``columns``: "time", then "component.output" for every Real output (as in a run's results).
    Set ``completed = True`` before :meth:`close` (or the end of the ``with`` block) when the
    session ended well: only then are its instances kept for reuse."""

    def __init__(self, bound: BoundScenario, chunk: int = CHUNK_ROWS):
        self.bound = bound
        self.plan = plan_run(bound)
        self.columns = self.plan.columns
        self.log = FmuLog()
        self.completed = False
        self.instances: list[FmpyInstance] = []
        self._reuse = reuse_enabled()
        self._folders: list[Path] = []
        self._tmp: Path | None = None
        self._stack = contextlib.ExitStack()
        self._closed = False
        self._loop = None  # the compiled loop and its table, False: the Python loop
        self.chunk = max(1, int(chunk))
        # row 0: the values now (outputs and the inputs they feed); rows 1..chunk: a block of steps
        self.data = np.zeros((self.chunk + 1, len(self.columns)))
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        self.ports = [Ports(inst, cp, self.data) for inst, cp in zip(self.instances, self.plan.components)]
        self._index = {c.name: i for i, c in enumerate(bound.components)}

    def _open(self) -> None:
        if not self._reuse:
            try:
                self._tmp = self._stack.enter_context(temp_folder("rockiso-run-"))
            except OSError as exc:  # a full or unwritable $TMPDIR
                raise temp_error(exc) from None
        else:  # a killed run's folder goes at the next run anyway
            clean_stale_temp_folders("rockiso-run-")
        for i, c in enumerate(self.bound.components):
            self._folders.append(unpacked_fmu(c) if self._reuse else unpack_fmu(c, self._tmp / f"{i}_{safe_file_name(c.name, 'component')}"))
        for c, folder in zip(self.bound.components, self._folders):
            if self._reuse:
                self.instances.append(POOL.acquire(c, folder, self.log))
            else:
                inst = FmpyInstance(c, folder, log=self.log)
                self.instances.append(inst)
                inst.instantiate()

    # ------------------------------------------------------------------ set-up
    def instance(self, name: str) -> FmpyInstance:
        """The instance of component ``name``."""
        return self.instances[self._index[name]]

    def _set_values(self, inst: FmpyInstance, values: dict) -> None:
        """Values beyond the scenario's parameters (a start value the caller chooses), one call each."""
        for name, value in values.items():
            vr = inst.bc.variables[name].valueReference
            setter = getattr(inst.fmu, _SETTERS[type(value)])
            inst.call(f"setting {name} = {value!r}", setter, [vr], [value])

    def initialize(self, t0: float, stop_time: float | None = None, values: dict | None = None) -> np.ndarray:
        """Every FMU's scenario parameters, then ``values`` ({component: {variable: value}}), then
        fmi2SetupExperiment(t0, stop_time) and the master's initialization. Returns row 0 (the
        values at t0; valid until the next call)."""
        values = values or {}
        for inst in self.instances:
            inst.set_parameters()
            self._set_values(inst, values.get(inst.name, {}))
        for inst in self.instances:
            inst.setup(float(t0), None if stop_time is None else float(stop_time))
        self.data[0, 0] = t0
        initialize(self.ports, float(t0))
        check_finite(self.data[:1], self.columns)
        return self.data[0]

    def restart(self, name: str, values: dict, t0: float) -> np.ndarray:
        """Component ``name`` terminated, reset (fmi2Reset), given its scenario parameters and
        ``values``, set up at ``t0`` and initialized; its new outputs go to the inputs they feed
        (the other FMUs carry their state on). Returns row 0."""
        port = self.ports[self._index[name]]
        inst = port.inst
        inst.reset()
        inst.set_parameters()
        self._set_values(inst, values)
        inst.setup(float(t0), None)
        inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode)
        self.data[0, 0] = t0
        port.read(0, t0)
        check_finite(self.data[:1], self.columns)
        for p in self.ports:
            p.write(0, t0)
        return self.data[0]

    # ------------------------------------------------------------------ stepping
    def advance(self, times) -> np.ndarray:
        """Jacobi steps from ``times[0]`` (the time of row 0) through ``times[1:]``: step k from
        times[k] to times[k+1] (h = their difference). Returns the rows at times[1:], a new array
        (len(times) - 1, len(columns))."""
        n = len(times) - 1
        out = np.empty((max(n, 0), len(self.columns)))
        done = 0
        while done < n:
            k = min(self.chunk, n - done)
            self._block(times, done, k)
            out[done:done + k] = self.data[1:k + 1]
            self.data[0] = self.data[k]
            done += k
        return out

    def _compiled(self):
        """(the compiled Jacobi loop, the ports' table) when every port can take it, else None
        (rockiso.engines.step_loop: the same calls in C, bit-identical rows)."""
        if self._loop is None:
            loop = step_loop.library()
            self._loop = (loop, port_table(self.ports)) \
                if loop is not None and all(compilable(p) for p in self.ports) else False
        return self._loop or None

    def _block(self, times, first: int, k: int) -> None:
        """Steps first .. first + k - 1 into rows 1..k, checked for non-finite values."""
        data = self.data
        compiled = self._compiled()
        if compiled is not None:
            loop, table = compiled
            tn = np.array(times[first:first + k + 1], dtype=float)
            data[1:k + 1, 0] = tn[1:]
            which, what = ctypes.c_int(), ctypes.c_int()
            failed = loop(ctypes.addressof(table), len(self.ports), data.ctypes.data, data.shape[1],
                          tn.ctypes.data, 0, k, ctypes.byref(which), ctypes.byref(what))
            if failed >= 0:
                self._blame(compiled_failure(self.ports, tn, failed, which.value, what.value), failed + 1)
            check_finite(data[1:k + 1], self.columns)
            return
        step = jacobi_step(self.ports)  # the master's own macro step
        row = 0
        try:
            for row in range(1, k + 1):
                t = times[first + row - 1]
                t1 = times[first + row]
                data[row, 0] = t1
                step(row, t, t1 - t)
        except RockisoError as exc:
            self._blame(exc, row)
        check_finite(data[1:k + 1], self.columns)

    def _blame(self, exc: RockisoError, row: int) -> None:
        """Raise ``exc``, or, when rows up to ``row`` hold a non-finite value (fed to the failing
        FMU), the error naming the component that produced it."""
        check_finite(self.data[:row + 1], self.columns, then=f"then {exc}")
        raise exc

    # ------------------------------------------------------------------ the end
    def close(self) -> None:
        """Every instance reset into the reuse pool (a completed session with reuse on) or freed;
        the temporary folder deleted; sys.path as it was. Never raises; idempotent."""
        if self._closed:
            return
        self._closed = True
        for inst in self.instances:
            if self.completed and self._reuse:
                POOL.release(inst)
            else:
                inst.free()
        self.instances = []
        # pythonfmu puts each instance's resources folder on sys.path and never takes it off
        # (rockiso.fmu_src.pythonfmu_compat, 12)
        resources = tuple(str(Path(f, "resources")) for f in self._folders)
        tmp = str(self._tmp) if self._tmp is not None else None
        sys.path[:] = [p for p in sys.path
                       if not (p.startswith(tmp) if tmp is not None else p in resources)]
        with contextlib.suppress(Exception):
            self._stack.close()

    def __enter__(self) -> "FmpySession":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close()
        return False
