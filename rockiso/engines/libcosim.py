"""libcosim (Open Simulation Platform, through libcosimpy) as a second engine, from the scenario's
self-contained ``.ssp`` export.

libcosim's fixed-step algorithm is Jacobi with N initialization propagation rounds, which is what
the fmpy master does by default, so both agree to rounding. ``numWorkerThreads="0"`` (written by the
export) keeps the pythonfmu FMUs on the calling thread: with worker threads each FMI call has to take
the GIL from a foreign thread (about 8x slower).
"""
from __future__ import annotations

import contextlib
import os
import tempfile
import time
from typing import Callable

import numpy as np

from ..binding import BoundScenario
from ..errors import RockisoError
from .base import Engine
from ..files import temp_folder
from ..native_loader import has_loader
from .common import (CHUNK_ROWS, NS_PER_S, ArraySink, DeferredInterrupt, RowSink, RunOutput, RunStats,
                     check_finite, time_slice)
from ..export import write_ssp
from ..scenario.writer import for_tools

__all__ = ["LibcosimEngine"]


class LibcosimEngine(Engine):
    name = "libcosim"
    description = "libcosim (libcosimpy), from the scenario's .ssp export (Jacobi)"
    algorithms = ("jacobi",)

    def available(self) -> str | None:
        try:  # libcosimpy is an optional extra (rockiso[cosim]): imported where this engine runs
            import libcosimpy  # noqa: F401
        except Exception as exc:
            return f"it needs libcosimpy (pip install 'rockiso[cosim]'): {exc}"
        return None

    def run(self, bound: BoundScenario, algorithm: str = "jacobi",
            progress: Callable[[int], None] | None = None, sink: RowSink | None = None) -> RunOutput:
        # the optional extra (rockiso[cosim]), imported when this engine runs
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

        scn = bound.scenario
        n_steps = scn.n_steps
        h_ns = round(scn.step_size * NS_PER_S)
        if abs(h_ns / NS_PER_S - scn.step_size) > 1e-15 * max(1.0, scn.step_size) or h_ns <= 0:
            raise RockisoError(f"step {scn.step_size!r} s is not a whole number of nanoseconds "
                               f"(libcosim's clock)")
        if scn.start_time != 0.0:
            raise RockisoError("the libcosim engine runs from t = 0 only")
        v3 = [bc.name for bc in bound.components if str(bc.md.fmiVersion).startswith("3")]
        if v3:  # libcosimpy 0.0.6's libcosim: "Unsupported FMI version", after unpacking everything
            raise RockisoError(f"the libcosim engine runs FMI 2.0 FMUs only; {', '.join(v3)} "
                               f"{'is' if len(v3) == 1 else 'are'} FMI 3.0: use the fmpy engine")
        _check_temp_folder(bound)
        log_output_level(CosimLogLevel.WARNING)
        kept = ArraySink() if sink is None else None
        sink = sink or kept
        # chunks of steps: 1 % of the run for the progress bar, at most CHUNK_ROWS for the memory
        chunk = max(1, min(n_steps // 100, CHUNK_ROWS))
        with contextlib.ExitStack() as stack:
            interrupt = stack.enter_context(DeferredInterrupt())
            try:
                tmp = stack.enter_context(temp_folder("rockiso-libcosim-"))
                # a fixed name: the scenario's name= is text from the file ("../../x" would leave tmp)
                ssp = write_ssp(bound, tmp / "scenario.ssp")
            except OSError as exc:
                raise RockisoError(f"the temporary folder {tempfile.gettempdir()} cannot hold the "
                                   f"scenario's .ssp: {exc.strerror or exc}; set TMPDIR to a folder "
                                   f"with space") from None
            try:
                # the step and numWorkerThreads="0" come from the OSP annotation
                execution = CosimExecution.from_ssp_file(str(ssp))
            except Exception as exc:
                raise RockisoError(f"libcosim could not load {scn.name}: {_last_error() or exc}") from None
            # the observer keeps the last chunk + 16 samples of each series: memory bounded too
            reader = _ObserverRows(execution, bound, scn.step_size, chunk)
            columns = reader.columns
            sink.begin(columns, n_steps + 1)

            done = 0
            start = time.perf_counter()
            while done < n_steps:
                k = min(chunk, n_steps - done)
                if not execution.step(k):
                    exc = RockisoError(f"libcosim: a step in ({done * scn.step_size:g} s, "
                                       f"{(done + k) * scn.step_size:g} s] of {scn.name} failed: "
                                       f"{_last_error() or 'see the log above'}")
                    try:  # a non-finite value before the failure: blame the component that made it
                        check_finite(reader.read(done, k, strict=False), columns, then=f"then {exc}")
                    except RockisoError as blamed:
                        raise blamed from None
                    raise exc
                rows = reader.read(done, k)
                check_finite(rows, columns)
                sink.write(rows)
                done += k
                interrupt.check()
                if progress is not None:
                    progress(done)
            wall = time.perf_counter() - start
            reader = execution = None  # libcosim's objects go before their temporary folder
        sink.end()
        return RunOutput(columns, kept.data if kept else None, RunStats(n_steps, wall, "jacobi"))


class _ObserverRows:
    """The rows of a run as libcosim's time-series observer recorded them: ``columns`` (time, then
    every Real output of every component, in the scenario's order) and :meth:`read`, the block of
    rows after ``done`` steps. The observer keeps the last ``chunk`` + 16 samples of each series."""

    def __init__(self, execution, bound: BoundScenario, step_size: float, chunk: int):
        from libcosimpy.CosimEnums import CosimVariableType  # the optional extra, as in run
        from libcosimpy.CosimObserver import CosimObserver


        self.step_size = step_size
        self.observer = CosimObserver.create_time_series(buffer_size=chunk + 16)
        execution.add_observer(self.observer)
        self.columns = ["time"]
        self.series: list[tuple[int, int]] = []
        # the export names components with identifiers (for_tools): "iso lator" is "iso_lator" there
        exported = {own: new for new, own in for_tools(bound.scenario)[1]["components"].items()}
        for c in bound.components:
            idx = execution.slave_index_from_instance_name(exported.get(c.name, c.name))
            if idx is None:
                raise RockisoError(f"libcosim has no instance '{c.name}' in {bound.scenario.name}")
            for v in c.outputs():
                if v.type != "Real":
                    continue
                self.observer.start_time_series(idx, v.valueReference, CosimVariableType.REAL)
                self.columns.append(f"{c.name}.{v.name}")
                self.series.append((idx, v.valueReference))
        self.block = np.empty((chunk + 1, len(self.columns)))

    def _first_sample(self, j: int, idx: int, vr: int) -> float:
        # libcosimpy trims its sample buffers by counting step numbers equal to 0, so a query from
        # step 0 loses its last sample: read step 0 (first of two) on its own, then the rest.
        _, s0, v0 = self.observer.time_series_real_samples(idx, vr, from_step=0, sample_count=2)
        v0 = v0[:1] if list(s0[:1]) == [0] else []
        if len(v0) != 1:
            raise RockisoError(f"libcosim returned no sample of {self.columns[j]} at t = 0")
        return v0[0]

    def read(self, done: int, k: int, strict: bool = True) -> np.ndarray:
        """Rows t_done+1 .. t_done+k (and t_0 first when done == 0). ``strict``: a series with fewer
        samples is an error; else the rows up to the shortest series (after a failed step)."""
        first = 1 if done == 0 else 0
        rows = self.block[:k + first]
        rows[:, 0] = time_slice(0.0, self.step_size, done + 1 - first, done + k)
        for j, (idx, vr) in enumerate(self.series, start=1):
            if first:
                rows[0, j] = self._first_sample(j, idx, vr)
            _, steps, values = self.observer.time_series_real_samples(idx, vr, from_step=done + 1,
                                                                      sample_count=k)
            if list(steps) != list(range(done + 1, done + k + 1)):
                if strict:
                    raise RockisoError(f"libcosim returned {len(values)} samples of {self.columns[j]} "
                                       f"instead of {k} from step {done + 1}")
                return rows[:first + min(len(values), k)]
            rows[first:, j] = values
        return rows


def _check_temp_folder(bound) -> None:
    """libcosim unpacks the FMUs into the temporary folder (boost's: $TMPDIR, $TMP, $TEMP, $TEMPDIR,
    else /tmp) and percent-escapes every character but letters, digits, / . _ ~ - and space in their
    resource URI. rockiso's native loader decodes any such URI; an FMU built without it (no C
    compiler) would crash the process (segmentation fault), so then such a folder is refused."""
    if all(has_loader(c.fmu) for c in bound.components):
        return
    root = next((os.environ[v] for v in ("TMPDIR", "TMP", "TEMP", "TEMPDIR") if os.environ.get(v)), "/tmp")
    bad = "".join(sorted({c for c in root if not (c.isascii() and (c.isalnum() or c in "/._~- "))}))
    if bad:
        raise RockisoError(f"the libcosim engine cannot use the temporary folder {root!r}: it unpacks the FMUs "
                           f"there, and {bad!r} in their resource URI crashes pythonfmu FMUs; set TMPDIR to a "
                           f"folder named with letters, digits, spaces and / . _ ~ - only, or use --engine fmpy")


def _last_error() -> str:
    try:
        from libcosimpy._internal import get_last_error_message  # the optional extra, as in run
        msg = get_last_error_message()
    except Exception:
        return ""
    msg = msg.decode(errors="replace") if isinstance(msg, bytes) else str(msg or "")
    return " ".join(msg.split())
