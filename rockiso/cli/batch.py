"""What the batch commands (``sweep``, ``assess``, ``design``) share on the command line: the
options of :class:`rockiso.sweep.BatchOptions`, the progress bar over the cases, and what the user
hears while the cases run."""
from __future__ import annotations

import argparse
import sys

from ..errors import RockisoError
from ..progress import progress_bar
from ..sweep.options import DEFAULT_WORKER_TIMEOUT, EXECUTORS, BatchOptions, SweepEvent
from .params import finite_float, whole_number


def add_batch_options(p: argparse.ArgumentParser) -> None:
    """--executor, --scheduler, --workers, --restart, --worker-timeout (``--out`` is each command's)."""
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local worker processes (default) or a Dask cluster")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: a local cluster)")
    p.add_argument("--workers", type=whole_number, metavar="N", help="worker processes (default: the cores)")
    p.add_argument("--restart", action="store_true",
                   help="start over: run every case again, replacing an earlier sweep.csv in DIR (default: resume it)")
    p.add_argument("--worker-timeout", type=finite_float, metavar="S", default=DEFAULT_WORKER_TIMEOUT,
                   help=f"stop (keeping the finished cases) when no worker has been alive for S seconds "
                        f"(default: {DEFAULT_WORKER_TIMEOUT:g})")


def batch_options(args: argparse.Namespace, out) -> BatchOptions:
    """The checked BatchOptions of the command line, with the progress bar and the event log."""
    if args.executor != "dask" and args.scheduler:
        raise RockisoError("--scheduler needs --executor dask")
    options = BatchOptions(executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                           worker_timeout=args.worker_timeout, restart=args.restart, out=out,
                           progress=case_progress(), events=event_log(getattr(args, "command", None) or "sweep"))
    options.check()
    return options


def case_progress():
    """progress(done, total) for a batch, drawing rockiso's progress bar (on a terminal only)."""
    bar = {}

    def show(done: int, total: int) -> None:
        if "f" not in bar:
            bar["f"] = progress_bar(total, "cases")
        if bar["f"] is not None:
            bar["f"](done)
    return show


def event_log(command: str):
    """log(event): what the user of ``rockiso COMMAND`` should hear while its batch runs (the table
    comes at the end), each line named after the command the user gave (assess's resume lines began
    "rockiso sweep:")."""
    def log(event: SweepEvent) -> None:
        if event.kind in ("retry", "resumed", "checking") or (event.kind == "failed" and "WorkerLost" in event.message):
            print(f"rockiso {command}: {event.message}", file=sys.stderr, flush=True)
    return log


log_event = event_log("sweep")  # (the sweep command's; kept for callers of the old name)
