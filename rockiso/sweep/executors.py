"""Where a sweep's cases run: rockiso's own local worker processes (:class:`LocalPool`) or a Dask
cluster (:class:`DaskCluster`). Each executor takes jobs (``submit``) and hands back outcomes
(``outcomes``): a case's row, or the job with why its worker was lost; ``alive`` counts its
workers, ``close`` stops them. The runner (:mod:`.runner`) decides what runs and keeps the rows."""
from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass

from ..errors import RockisoError
from ..files import TempFolder
from ..workers import WorkerPool
from .options import SweepEvent, check_scheduler_address
from .worker import TEMP_PREFIXES, keep_archive, pool_case, run_case

__all__ = ["Outcome", "LocalPool", "DaskCluster"]


@dataclass
class Outcome:
    """What an executor hands back for one job."""

    job: dict
    row: dict | None = None  # the case's row, or None when its worker was lost
    reason: str = ""


class LocalPool:
    """The sweep's cases on rockiso's own worker processes (:class:`rockiso.workers.WorkerPool`: a
    dead worker loses only the case it was running, and is replaced; no worker outlives the sweep)."""

    kind = "local"

    def __init__(self, n: int, archive: bytes, on_event):
        self.on_event = on_event
        self.pool = WorkerPool(n, setup=keep_archive, setup_args=(archive,), name="rockiso-sweep-worker",
                               on_start=self._started, temp_prefixes=TEMP_PREFIXES)

    def _started(self, job: dict, pid: int) -> None:
        self.on_event(SweepEvent("started", job["index"], attempt=job["attempt"], pid=pid))

    def submit(self, job: dict) -> None:
        self.pool.submit(pool_case, job, tag=job)

    def outcomes(self, timeout: float) -> list[Outcome]:
        out = []
        try:
            ended = self.pool.outcomes(timeout)
        except RockisoError as exc:
            raise RockisoError(f"the sweep's {exc}: run one case with 'rockiso run' to see why") from None
        for o in ended:
            if o.lost:
                out.append(Outcome(o.tag, None, o.lost))
            elif o.error is not None:  # run_case records its errors; this is what it could not
                job = o.tag
                out.append(Outcome(job, {"case": job["index"], **job["case"],
                                          "error": f"{type(o.error).__name__}: {o.error}".replace("\n", " ")}))
            else:
                out.append(Outcome(o.tag, o.value))
        return out

    def alive(self) -> int:
        return self.pool.alive()

    def close(self, kill: bool = False) -> None:
        self.pool.close(kill)


def _dask_connect_timeout() -> float:
    import dask  # the optional extra: only a sweep on Dask gets here
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="s"))


class DaskCluster:
    """Cases as Dask tasks. The archive is one task of its own (its bytes kept by the scheduler, so
    that it is recomputed if the workers holding it die); each case depends on it."""

    kind = "Dask"

    def __init__(self, scheduler: str | None, workers: int, archive: bytes, digest: str, on_event):
        try:  # the optional extra, as above
            from distributed import Client, LocalCluster, as_completed
        except ImportError:
            raise RockisoError("executor 'dask' needs dask.distributed: pip install 'rockiso[dask]'") from None
        self.cluster = self.scratch = self.config = None
        if scheduler:
            check_scheduler_address(scheduler)
            timeout = _dask_connect_timeout()
            try:
                self.client = Client(scheduler, timeout=timeout, set_as_default=False)
            except Exception as exc:
                why = " ".join(str(exc).split()) or type(exc).__name__
                raise RockisoError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within {timeout:g} s "
                                   f"({why}); is it running, and is the address right? (the time is Dask's "
                                   f"distributed.comm.timeouts.connect, e.g. "
                                   f"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=60s)") from None
        else:
            import dask  # (the optional extra, as above)

            # a local cluster on loopback; one thread per worker: pythonfmu FMUs share their process's
            # interpreter, so two tasks must not run in one worker process at once. Its workers' scratch
            # space (dask-scratch-space/, which Dask leaves in $TMPDIR for good) goes into a locked
            # temporary folder of ours: removed at close, or by the next run after a kill.
            self.scratch = TempFolder("rockiso-dask-")
            self.config = dask.config.set({"temporary-directory": str(self.scratch.path)})
            try:
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=":0")
                self.client = Client(self.cluster, set_as_default=False)
            except BaseException:
                self._release_scratch()
                raise
        self.digest = digest
        self.ac = as_completed([], loop=self.client.loop, with_results=False)
        self.jobs: dict[str, dict] = {}
        with warnings.catch_warnings():  # a large archive is sent once on purpose
            warnings.simplefilter("ignore")
            self.archive = self.client.submit(_identity, archive, key=f"rockiso-scenario-{digest[:16]}",
                                              pure=False)
        self._alive, self._alive_at = 1, 0.0

    def submit(self, job: dict) -> None:
        fut = self.client.submit(run_case, job, self.archive, pure=False,
                                 key=f"rockiso-case-{self.digest[:8]}-{job['index']}-{job['attempt']}-"
                                     f"{os.urandom(3).hex()}")
        self.jobs[fut.key] = job
        self.ac.add(fut)

    def outcomes(self, timeout: float) -> list[Outcome]:
        done = self.ac.next_batch(block=False)
        if not done:
            time.sleep(min(timeout, 0.2))
            done = self.ac.next_batch(block=False)
        out = []
        for f in done:
            job = self.jobs.pop(f.key)
            try:
                out.append(Outcome(job, f.result(timeout=30)))
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # KilledWorker, a cancelled or lost task: the worker's fault
                why = " ".join(str(exc).split())
                out.append(Outcome(job, None, f"{type(exc).__name__}{': ' + why if why else ''}"))
            f.release()
        return out

    def alive(self) -> int:
        now = time.monotonic()
        if now - self._alive_at >= 1.0:  # one scheduler call a second at most
            self._alive_at = now
            try:
                self._alive = len(self.client.nthreads()) if self.client.status == "running" else 0
            except Exception:
                self._alive = 0
        return self._alive

    def close(self, kill: bool = False) -> None:
        try:
            self.client.close()  # releases our futures: the scheduler drops the cases not done
        finally:
            try:
                if self.cluster is not None:
                    self.cluster.close()
            finally:
                self._release_scratch()

    def _release_scratch(self) -> None:
        if self.config is not None:
            self.config.__exit__(None, None, None)  # Dask's temporary-directory as it was
            self.config = None
        if self.scratch is not None:
            self.scratch.cleanup()
            self.scratch = None


def _identity(x):
    return x
