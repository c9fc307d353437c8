"""What every engine shares: the time grid, run statistics, the result of a run, where the rows go
(:class:`RowSink`), the non-finite check, and Ctrl-C handling."""
from __future__ import annotations

import signal
import threading
from dataclasses import dataclass

import numpy as np

from .. import signals
from ..errors import RockisoError

__all__ = ["RunStats", "RunOutput", "RowSink", "ArraySink", "DeferredInterrupt", "time_grid",
           "time_slice", "check_finite", "first_non_finite", "NS_PER_S", "CHUNK_ROWS"]

NS_PER_S = 1_000_000_000
#: Rows an engine hands to its sink at a time: the memory of a run does not grow with its length.
CHUNK_ROWS = 4096


@dataclass(frozen=True)
class RunStats:
    """How a run went: its step loop's wall time (setup and teardown excluded)."""

    n_steps: int
    wall_time: float          # s, the step loop only
    algorithm: str

    @property
    def us_per_step(self) -> float:
        return 1e6 * self.wall_time / self.n_steps if self.n_steps else float("nan")


@dataclass
class RunOutput:
    """What an engine returns: column names (``time``, then ``component.variable`` for every Real
    output), the (n_steps + 1, n_columns) array of their values at t_0..t_N when the engine kept
    them (no sink given: an :class:`ArraySink`), else None (they went to the sink), and the
    statistics."""

    columns: list[str]
    data: np.ndarray | None
    stats: RunStats
    #: the engine's own coupling-error estimates (an adaptive step: its rows are not every
    #: communication point), else None: estimated from the rows (rockiso.engines.coupling)
    coupling: dict | None = None


class RowSink:
    """Where an engine puts a run's rows as it produces them, in chunks of at most
    :data:`CHUNK_ROWS` rows, so that nothing holds the whole run unless the sink does.

    ``begin(columns, n_rows)`` once, then ``write(rows)`` with consecutive blocks of rows (float64,
    shape (k, len(columns)), every value finite: the engine checks them first; the array is the
    engine's buffer, valid only during the call), then ``end()`` after the last row of a complete
    run (not after a failed one).

    The row sink is the one idea behind every observer of a run's rows (as libcosim's observers are
    of its variables), each a subclass named ``...Sink``: :class:`ArraySink` (every row in memory),
    rockiso.engines.coupling.MonitoredSink (the coupling-error estimate and the output decimation, in
    front of another sink), rockiso.results.FiguresSink (the summary's figures only),
    rockiso.results.CsvSink (results.csv streamed, with the figures) and
    rockiso.analysis.assess.AssessSink (an assessment's figures of one seed)."""

    def begin(self, columns: list[str], n_rows: int) -> None:
        pass

    def write(self, rows: np.ndarray) -> None:  # pragma: no cover - the interface
        raise NotImplementedError

    def end(self) -> None:
        pass


class ArraySink(RowSink):
    """Keeps every row in one preallocated array, ``data`` (n_rows, n_columns): the in-memory run."""

    def __init__(self) -> None:
        self.data: np.ndarray | None = None
        self._n = 0

    def begin(self, columns: list[str], n_rows: int) -> None:
        self.data = np.empty((n_rows, len(columns)))
        self._n = 0

    def write(self, rows: np.ndarray) -> None:
        k = len(rows)
        self.data[self._n:self._n + k] = rows
        self._n += k

    def end(self) -> None:
        if self._n != len(self.data):  # pragma: no cover - an engine bug
            raise RuntimeError(f"the engine wrote {self._n} rows of {len(self.data)}")


def first_non_finite(rows: np.ndarray) -> tuple[int, int] | None:
    """(row, column) of the first non-finite value (row-major: the earliest time first), or None."""
    bad = ~np.isfinite(rows)
    if not bad.any():
        return None
    r, c = np.argwhere(bad)[0]
    return int(r), int(c)


def check_finite(rows: np.ndarray, columns: list[str], then: str = "") -> None:
    """Raise RockisoError naming the component, the output, the value and the time of the first
    non-finite value in ``rows`` (column 0 is the time), if there is one. ``then``: what failed
    after it (appended, e.g. the step error of the component it was fed to)."""
    where = first_non_finite(rows)
    if where is None:
        return
    r, c = where
    component, _, variable = columns[c].partition(".")
    raise RockisoError(f"component '{component}': output {variable} became {float(rows[r, c])!r} at "
                       f"t = {rows[r, 0]:.6g} s; the run is stopped"
                       f"{f' ({then})' if then else ''}")


def time_grid(t0: float, h: float, n_steps: int) -> list[float]:
    """t_n = t0 + n*h from the integer n. When t0 and h are whole nanoseconds (always, in practice) the
    value is computed as libcosim does, (t0_ns + n*h_ns) / 1e9: the correctly rounded t0 + n*h, and
    the very same doubles libcosim hands to doStep (an FMU that differences communication times,
    e.g. to extrapolate its inputs, then sees identical numbers in both engines). The step handed to
    doStep is t_{n+1} - t_n, libcosim's to_double_duration: t_n + h_n then equals t_{n+1} exactly
    (Sterbenz), so the FMUs' own clocks stay on the grid."""
    h_ns, t0_ns = round(h * NS_PER_S), round(t0 * NS_PER_S)
    if h_ns > 0 and h_ns == h * NS_PER_S and t0_ns == t0 * NS_PER_S and abs(h_ns / NS_PER_S - h) <= 0.0:
        return [(t0_ns + n * h_ns) / NS_PER_S for n in range(n_steps + 1)]
    return [t0 + n * h for n in range(n_steps + 1)]


def time_slice(t0: float, h: float, n_from: int, n_to: int) -> list[float]:
    """t_n for n = n_from .. n_to (both included), the same doubles as :func:`time_grid` without
    building the whole grid (a 24 h run at 10 ms has 8.64 million points)."""
    h_ns, t0_ns = round(h * NS_PER_S), round(t0 * NS_PER_S)
    if h_ns > 0 and h_ns == h * NS_PER_S and t0_ns == t0 * NS_PER_S and abs(h_ns / NS_PER_S - h) <= 0.0:
        return [(t0_ns + n * h_ns) / NS_PER_S for n in range(n_from, n_to + 1)]
    return [t0 + n * h for n in range(n_from, n_to + 1)]


class DeferredInterrupt:
    """Ctrl-C during a run, made safe. pythonfmu runs the FMUs' Python code in this interpreter; a
    KeyboardInterrupt raised inside it takes pythonfmu's error path, and the process then crashes in
    the garbage collector (SIGSEGV at exit; rockiso.fmu_src.pythonfmu_compat, 8). Between
    :meth:`start` and :meth:`stop` the first SIGINT only sets ``flag[0]``; the engine checks it
    between macro steps, frees every FMU and raises KeyboardInterrupt (:meth:`check`). A second
    Ctrl-C interrupts at once. Only in the main thread and only over Python's default handler (a
    custom handler is left alone). Under the command line's handlers (:mod:`rockiso.signals`: SIGINT
    and SIGTERM, any later signal ignored) it defers through them instead."""

    def __init__(self) -> None:
        self.flag = [False]
        self._prev = None
        self._cli = None

    def start(self) -> "DeferredInterrupt":
        if signals.installed():
            self._cli = signals.deferring()
            self.flag = self._cli.__enter__()
            return self
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._prev = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame) -> None:
        self.flag[0] = True
        signal.signal(signal.SIGINT, self._prev)

    def stop(self) -> None:
        if self._cli is not None:
            self._cli.__exit__(None, None, None)
            self._cli = None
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
