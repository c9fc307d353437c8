"""What a caller hears of a sweep while it runs (:class:`SweepEvent`, :class:`SweepInterrupted`) and
the bounds of how it runs (workers, the worker timeout)."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SweepEvent", "SweepInterrupted", "DEFAULT_WORKER_TIMEOUT", "MAX_WORKERS", "MAX_WORKER_TIMEOUT"]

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
    error), "retry" (its worker died; run once more), or "resumed" (``case`` -1: the message says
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
