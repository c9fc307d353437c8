"""Batches of runs: one scenario over many cases, on worker processes or a Dask cluster, each case's
row kept as it ends and resumed when run again (docs/sweeps.md).

The floor below the analyses: ``rockiso sweep`` uses it as it is; ``assess`` and ``design`` hand it
a case function of their own. It imports nothing of ``rockiso.analysis``. Its rooms: ``cases`` (the
axes and the cases they make), ``store`` (``sweep.csv`` and ``sweep.json`` in ``--out``, the lock,
the resume), ``result`` (:class:`SweepResult`), ``options`` (the events a caller hears, the bounds),
``worker`` (one case in a worker process), ``executors`` (the local pool, Dask) and ``runner``
(:func:`run_sweep`, which ties them together).
"""
from .cases import MAX_CASES, SweepAxis, make_cases, parse_axis
from .options import DEFAULT_WORKER_TIMEOUT, BatchOptions, SweepEvent, SweepInterrupted
from .result import SweepResult
from .runner import MAX_ATTEMPTS, run_sweep, valid_metrics
from .worker import METRICS, CaseFunction, run_case

__all__ = ["BatchOptions", "CaseFunction", "SweepAxis", "SweepResult", "SweepEvent", "SweepInterrupted", "parse_axis", "make_cases",
           "run_sweep", "run_case", "valid_metrics", "METRICS", "DEFAULT_WORKER_TIMEOUT", "MAX_ATTEMPTS",
           "MAX_CASES"]
