"""Where a sweep's cases run (rockiso.sweep.runner decides which, and keeps their rows): the worker side
(:func:`run_case`, the scenario unpacked once per worker process) and the two executors, rockiso's own
local worker processes and a Dask cluster. Each executor takes jobs (``submit``) and hands back
outcomes: a case's row, or the job with why its worker was lost (``outcomes``)."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import RockisoError

__all__ = ["METRICS", "SweepEvent", "run_case"]

#: The per-output figures a sweep tabulates (from Results.summary()).
METRICS = ("steady_amplitude", "steady_rms", "rms", "peak", "reduction", "rms_reduction")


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


#: digest -> the scenario unpacked from that archive, in a worker process (one at a time).
_WORKER_SCENARIOS: dict = {}


#: The $TMPDIR prefixes of what a sweep's worker unpacks: the archive, its scenario, the run's FMUs.
TEMP_PREFIXES = ("rockiso-sweep-", "rockiso-ssp-", "rockiso-run-", "rockiso-libcosim-")


def _worker_scenario(digest: str, archive: bytes, origin: str):
    """The sweep's scenario in this worker process, unpacked from ``archive`` once."""
    from ..files import temp_folder
    from ..scenario import read_scenario

    scn = _WORKER_SCENARIOS.get(digest)
    if scn is None:
        for old in _WORKER_SCENARIOS.values():  # a worker that served another sweep: free its copy
            old.unpacked.cleanup()
        _WORKER_SCENARIOS.clear()
        with temp_folder("rockiso-sweep-") as tmp:
            path = tmp / "scenario.ssp"
            path.write_bytes(archive)
            scn = read_scenario(path)  # unpacks into a folder of its own, alive as long as scn
        scn.origin = Path(origin)  # messages name the scenario the user gave
        _WORKER_SCENARIOS[digest] = scn
    return scn


def run_case(job: dict, archive: bytes) -> dict:
    """Run one case (in a worker process): its summary figures, or the error it raised.

    ``job`` holds ``index``, ``case`` (axis -> value text), ``sets`` (the case's own), ``digest`` and
    ``origin``; ``archive`` is the sweep's self-contained .ssp (see rockiso.sweep.runner)."""
    from ..run import run_scenario

    row = {"case": job["index"], **job["case"], "error": ""}
    try:
        scn = _worker_scenario(job["digest"], archive, job["origin"])
        if job.get("function"):  # a caller's own per-case figures (rockiso.sweep.run_sweep's case_function)
            row.update(_case_function(job["function"])(scn, job["sets"]))
            return row
        summary = run_scenario(scn, sets=job["sets"]).summary()
        for out, figures in summary["outputs"].items():
            for m in METRICS:
                if figures.get(m) is not None:
                    row[f"{out}:{m}"] = figures[m]
        row["us_per_step"] = summary.get("us_per_step") or float("nan")
    except Exception as exc:  # recorded per case: one bad case does not lose the others
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    return row


def _case_function(name: str):
    """``"package.module:function"`` imported: ``function(scenario, sets) -> {figure: float}``."""
    import importlib

    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)


_ARCHIVE: list = [b""]  # the sweep's archive, in a local worker process (sent once, at its start)


def _keep_archive(archive: bytes) -> None:
    _ARCHIVE[0] = archive


def _pool_case(job: dict) -> dict:
    return run_case(job, _ARCHIVE[0])


@dataclass
class _Outcome:
    job: dict
    row: dict | None = None  # the case's row, or None when its worker was lost
    reason: str = ""


class _LocalPool:
    """The sweep's cases on rockiso's own worker processes (:class:`rockiso.workers.WorkerPool`: a
    dead worker loses only the case it was running, and is replaced; no worker outlives the sweep)."""

    kind = "local"

    def __init__(self, n: int, archive: bytes, on_event):
        from ..workers import WorkerPool

        self.on_event = on_event
        self.pool = WorkerPool(n, setup=_keep_archive, setup_args=(archive,), name="rockiso-sweep-worker",
                               on_start=self._started, temp_prefixes=TEMP_PREFIXES)

    def _started(self, job: dict, pid: int) -> None:
        self.on_event(SweepEvent("started", job["index"], attempt=job["attempt"], pid=pid))

    def submit(self, job: dict) -> None:
        self.pool.submit(_pool_case, job, tag=job)

    def outcomes(self, timeout: float) -> list[_Outcome]:
        out = []
        try:
            ended = self.pool.outcomes(timeout)
        except RockisoError as exc:
            raise RockisoError(f"the sweep's {exc}: run one case with 'rockiso run' to see why") from None
        for o in ended:
            if o.lost:
                out.append(_Outcome(o.tag, None, o.lost))
            elif o.error is not None:  # run_case records its errors; this is what it could not
                job = o.tag
                out.append(_Outcome(job, {"case": job["index"], **job["case"],
                                          "error": f"{type(o.error).__name__}: {o.error}".replace("\n", " ")}))
            else:
                out.append(_Outcome(o.tag, o.value))
        return out

    def alive(self) -> int:
        return self.pool.alive()

    def close(self, kill: bool = False) -> None:
        self.pool.close(kill)


def check_scheduler_address(address: str) -> None:
    """Refuse, before anything starts, a Dask scheduler address that no Dask client could use: an
    unknown protocol (``garbage://x``) or no host. (Dask itself would try for its connect timeout, say
    so, and then print a TimeoutError traceback from its half-made Client's __del__.)"""
    try:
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


def _dask_connect_timeout() -> float:
    import dask
    from dask.utils import parse_timedelta

    return float(parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="s"))


class _DaskCluster:
    """Cases as Dask tasks. The archive is one task of its own (its bytes kept by the scheduler, so
    that it is recomputed if the workers holding it die); each case depends on it."""

    kind = "Dask"

    def __init__(self, scheduler: str | None, workers: int, archive: bytes, digest: str, on_event):
        import warnings

        try:
            from distributed import Client, LocalCluster, as_completed
        except ImportError:
            raise RockisoError("executor 'dask' needs dask.distributed: pip install 'rockiso[dask]'") from None
        self.cluster = None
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
            # a local cluster on loopback; one thread per worker: pythonfmu FMUs share their process's
            # interpreter, so two tasks must not run in one worker process at once
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        host="127.0.0.1", dashboard_address=":0")
            self.client = Client(self.cluster, set_as_default=False)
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

    def outcomes(self, timeout: float) -> list[_Outcome]:
        done = self.ac.next_batch(block=False)
        if not done:
            time.sleep(min(timeout, 0.2))
            done = self.ac.next_batch(block=False)
        out = []
        for f in done:
            job = self.jobs.pop(f.key)
            try:
                out.append(_Outcome(job, f.result(timeout=30)))
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # KilledWorker, a cancelled or lost task: the worker's fault
                why = " ".join(str(exc).split())
                out.append(_Outcome(job, None, f"{type(exc).__name__}{': ' + why if why else ''}"))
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
            if self.cluster is not None:
                self.cluster.close()


def _identity(x):
    return x
