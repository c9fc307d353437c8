"""How a batch runs (:class:`BatchOptions`: where, on how many workers, into which folder, what the
caller hears) and what the caller hears (:class:`SweepEvent`, :class:`SweepInterrupted`).

Every command that runs a batch (``sweep``, ``assess``, ``design``) takes one ``BatchOptions``, so
that these options pass through the layers as one value, checked once.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import RockisoError

__all__ = ["BatchOptions", "SweepEvent", "SweepInterrupted", "check_scheduler_address", "DEFAULT_WORKER_TIMEOUT",
           "MAX_WORKERS", "MAX_WORKER_TIMEOUT", "EXECUTORS"]

#: where the cases run: rockiso's own worker processes, or a Dask cluster
EXECUTORS = ("local", "dask")

#: s: with no worker alive this long, a sweep stops (keeping the finished cases).
DEFAULT_WORKER_TIMEOUT = 300.0
#: the most worker processes (or Dask workers of a local cluster) one sweep starts
MAX_WORKERS = 1024
#: s: the longest --worker-timeout (a day)
MAX_WORKER_TIMEOUT = 86400.0


@dataclass(frozen=True)
class SweepEvent:
    """What happens to the cases, for a caller's log: ``kind`` is "started" (local pool only: a
    worker process took the case; ``pid`` is that process), "finished", "failed" (recorded with an
    error), "retry" (its worker died; run once more), "checking" (``case`` -1: many cases are being
    checked before the first runs), or "resumed" (``case`` -1: the message says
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


@dataclass(frozen=True)
class BatchOptions:
    """How a batch of cases runs.

    ============== =================================================================================
    executor       "local" (rockiso's worker processes, default) or "dask"
    workers        worker processes (default: the machine's cores, at most one per case)
    scheduler      Dask scheduler address (default: a local cluster on loopback)
    worker_timeout s: stop, keeping what is done, when no worker has been alive this long
    restart        with ``out``: run every case again instead of resuming
    out            folder of sweep.csv (kept case by case), sweep.json and the command's files
    progress       callback f(done, total) after each case
    events         callback f(SweepEvent) for what happens to the cases
    ============== =================================================================================
    """

    executor: str = "local"
    workers: int | None = None
    scheduler: str | None = None
    worker_timeout: float = DEFAULT_WORKER_TIMEOUT
    restart: bool = False
    out: str | os.PathLike | None = None
    progress: Callable[[int, int], None] | None = None
    events: Callable[[SweepEvent], None] | None = None

    @property
    def out_path(self) -> Path | None:
        return None if self.out is None else Path(self.out)

    def check(self) -> None:
        """RockisoError naming the first option out of its range, before anything runs."""
        if self.executor not in EXECUTORS:
            raise RockisoError(f"executor {self.executor!r}: valid is 'local' or 'dask'")
        if self.workers is not None and not (isinstance(self.workers, int) and 1 <= self.workers <= MAX_WORKERS):
            raise RockisoError(f"--workers = {self.workers} is invalid: valid is a whole number 1 <= N <= "
                               f"{MAX_WORKERS}")
        if isinstance(self.worker_timeout, bool) or not (isinstance(self.worker_timeout, (int, float))
                                                         and 0 < self.worker_timeout <= MAX_WORKER_TIMEOUT):
            raise RockisoError(f"--worker-timeout {self.worker_timeout!r}: valid is a number of seconds, 0 < S <= "
                               f"{MAX_WORKER_TIMEOUT:g} (a day)")
        if self.executor == "dask" and self.scheduler:
            check_scheduler_address(self.scheduler)

    def emit(self, event: SweepEvent) -> None:
        if self.events is not None:
            self.events(event)


def check_scheduler_address(address: str) -> None:
    """Refuse, before anything starts, a Dask scheduler address that no Dask client could use: an
    unknown protocol (``garbage://x``) or no host. (Dask itself would try for its connect timeout, say
    so, and then print a TimeoutError traceback from its half-made Client's __del__.)"""
    try:  # Dask is an optional extra (rockiso[dask]): imported only when a sweep asks for it
        from distributed.comm.addressing import parse_address
        from distributed.comm.registry import backends
    except ImportError:
        raise RockisoError("executor 'dask' needs dask.distributed: pip install 'rockiso[dask]'") from None
    try:
        scheme, loc = parse_address(address, strict=False)
    except (ValueError, TypeError) as exc:
        raise RockisoError(f"--scheduler {address!r}: not a Dask address ({exc}): valid is e.g. "
                           f"tcp://10.0.0.5:8786") from None
    if scheme not in backends:
        raise RockisoError(f"--scheduler {address!r}: unknown protocol {scheme!r}: valid are "
                           f"{', '.join(sorted(backends))}, e.g. tcp://10.0.0.5:8786")
    if scheme != "inproc" and not loc.rsplit(":", 1)[0].strip("[]"):
        raise RockisoError(f"--scheduler {address!r}: no host: valid is e.g. tcp://10.0.0.5:8786")
