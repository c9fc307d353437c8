"""Batches of runs: one scenario over many cases, on worker processes or a Dask cluster, each case's
row kept as it ends and resumed when run again (docs/sweeps.md).

The floor below the analyses: ``rockiso sweep`` uses it as it is, ``assess`` and ``design`` hand it
a case function of their own. It imports nothing of ``rockiso.analysis``.
"""
from .executors import METRICS, SweepEvent, run_case
from .runner import (DEFAULT_WORKER_TIMEOUT, MAX_ATTEMPTS, MAX_CASES, SweepAxis, SweepInterrupted,
                     SweepResult, make_cases, parse_axis, run_sweep, valid_metrics)

__all__ = ["SweepAxis", "SweepResult", "SweepEvent", "SweepInterrupted", "parse_axis", "make_cases",
           "run_sweep", "run_case", "valid_metrics", "METRICS", "DEFAULT_WORKER_TIMEOUT", "MAX_ATTEMPTS",
           "MAX_CASES"]
