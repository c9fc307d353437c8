"""What every engine shares: the time grid, run statistics, the result of a run, and Ctrl-C handling."""
from __future__ import annotations

import signal
import threading
from dataclasses import dataclass

import numpy as np

__all__ = ["RunStats", "RunOutput", "DeferredInterrupt", "time_grid", "NS_PER_S"]

NS_PER_S = 1_000_000_000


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
    output), the (n_steps + 1, n_columns) array of their values at t_0..t_N, and the statistics."""

    columns: list[str]
    data: np.ndarray
    stats: RunStats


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


class DeferredInterrupt:
    """Ctrl-C during a run, made safe. pythonfmu runs the FMUs' Python code in this interpreter; a
    KeyboardInterrupt raised inside it takes pythonfmu's error path, and the process then crashes in
    the garbage collector (SIGSEGV at exit; rockiso.fmu_src.pythonfmu_compat, 8). Between
    :meth:`start` and :meth:`stop` the first SIGINT only sets ``flag[0]``; the engine checks it
    between macro steps, frees every FMU and raises KeyboardInterrupt (:meth:`check`). A second
    Ctrl-C interrupts at once. Only in the main thread and only over Python's default handler (a
    custom handler is left alone)."""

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
