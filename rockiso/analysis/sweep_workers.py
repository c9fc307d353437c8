"""Where a sweep's cases run (rockiso.analysis.sweep decides which, and keeps their rows): the worker side
(:func:`run_case`, the scenario unpacked once per worker process) and the two executors, rockiso's own
local worker processes and a Dask cluster. Each executor takes jobs (``submit``) and hands back
outcomes: a case's row, or the job with why its worker was lost (``outcomes``)."""
from __future__ import annotations

import os
import signal
import tempfile
import threading
import time
from collections import deque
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


def _worker_scenario(digest: str, archive: bytes, origin: str):
    """The sweep's scenario in this worker process, unpacked from ``archive`` once."""
    from ..scenario import read_scenario

    scn = _WORKER_SCENARIOS.get(digest)
    if scn is None:
        _WORKER_SCENARIOS.clear()  # a worker that served another sweep: free its unpacked copy
        with tempfile.TemporaryDirectory(prefix="rockiso-sweep-") as tmp:
            path = Path(tmp) / "scenario.ssp"
            path.write_bytes(archive)
            scn = read_scenario(path)  # unpacks into a folder of its own, alive as long as scn
        scn.origin = Path(origin)  # messages name the scenario the user gave
        _WORKER_SCENARIOS[digest] = scn
    return scn


def run_case(job: dict, archive: bytes) -> dict:
    """Run one case (in a worker process): its summary figures, or the error it raised.

    ``job`` holds ``index``, ``case`` (axis -> value text), ``sets`` (the case's own), ``digest`` and
    ``origin``; ``archive`` is the sweep's self-contained .ssp (see rockiso.analysis.sweep)."""
    from ..run import run_scenario

    row = {"case": job["index"], **job["case"], "error": ""}
    try:
        scn = _worker_scenario(job["digest"], archive, job["origin"])
        summary = run_scenario(scn, sets=job["sets"]).summary()
        for out, figures in summary["outputs"].items():
            for m in METRICS:
                if figures.get(m) is not None:
                    row[f"{out}:{m}"] = figures[m]
        row["us_per_step"] = summary.get("us_per_step") or float("nan")
    except Exception as exc:  # recorded per case: one bad case does not lose the others
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    return row


def _exit_with_parent() -> None:
    """A pool worker leaves when its sweep process is gone (killed with SIGKILL, say), instead of
    running its case to the end for nobody: a thread waits on the parent's sentinel."""
    import multiprocessing
    from multiprocessing.connection import wait

    parent = multiprocessing.parent_process()
    if parent is None:  # pragma: no cover - not started by multiprocessing
        return

    def watch() -> None:
        wait([parent.sentinel])
        for scn in list(_WORKER_SCENARIOS.values()):  # the unpacked archive, best effort
            try:
                scn.unpacked.cleanup()
            except Exception:
                pass
        os._exit(1)
    threading.Thread(target=watch, daemon=True, name="rockiso-parent-watch").start()


def _pool_worker(conn, archive: bytes) -> None:
    """The loop of one local worker process: take a job, say so, run it, send the row back."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the sweep's to handle: it stops us
    _exit_with_parent()
    conn.send(("ready", os.getpid()))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        conn.send(("started", job["index"], os.getpid()))
        conn.send(("done", run_case(job, archive)))


# ----------------------------------------------------------------------------------- executors

@dataclass
class _Outcome:
    job: dict
    row: dict | None = None  # the case's row, or None when its worker was lost
    reason: str = ""


def _signal_name(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:  # pragma: no cover
            return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass
class _Slot:
    process: object
    conn: object
    pid: int | None = None
    ready: bool = False
    job: dict | None = None


class _LocalPool:
    """Worker processes of our own, one case at a time each, watched through their sentinels.

    Not ProcessPoolExecutor: when one of its workers dies it fails every pending case
    (BrokenProcessPool) without saying whose worker it was, and Python 3.11's executor cannot stop
    its workers on Ctrl-C. Here a dead worker loses only the case it was running, and is replaced."""

    kind = "local"

    def __init__(self, n: int, archive: bytes, on_event):
        import multiprocessing

        # spawn, not fork: a forked child would inherit the parent's threads and loaded libraries
        self.ctx = multiprocessing.get_context("spawn")
        self.archive, self.on_event = archive, on_event
        self.queue: deque = deque()
        self.start_failures = 0
        self.slots = [self._start() for _ in range(n)]

    def _start(self) -> _Slot:
        parent, child = self.ctx.Pipe()
        p = self.ctx.Process(target=_pool_worker, args=(child, self.archive), daemon=True,
                             name="rockiso-sweep-worker")
        p.start()
        child.close()
        return _Slot(p, parent)

    def submit(self, job: dict) -> None:
        self.queue.append(job)

    def _dispatch(self) -> None:
        for s in self.slots:
            if s.ready and s.job is None and self.queue:
                s.job = self.queue.popleft()
                try:
                    s.conn.send(s.job)
                except OSError:  # died just now: its sentinel says so at the next wait
                    pass

    def _receive(self, s: _Slot, out: list[_Outcome]) -> bool:
        """Read what ``s`` sent; False when its pipe is closed."""
        try:
            while s.conn.poll():
                msg = s.conn.recv()
                if msg[0] == "ready":
                    s.ready, s.pid = True, msg[1]
                    self.start_failures = 0
                elif msg[0] == "started":
                    self.on_event(SweepEvent("started", msg[1], attempt=s.job["attempt"], pid=msg[2]))
                elif msg[0] == "done":
                    out.append(_Outcome(s.job, msg[1]))
                    s.job = None
        except (EOFError, OSError):
            return False
        return True

    def outcomes(self, timeout: float) -> list[_Outcome]:
        from multiprocessing.connection import wait

        self._dispatch()
        out: list[_Outcome] = []
        ready = wait([s.conn for s in self.slots] + [s.process.sentinel for s in self.slots], timeout)
        for i, s in enumerate(self.slots):
            open_ = self._receive(s, out) if s.conn in ready else True
            if s.process.sentinel in ready or not open_:
                self._receive(s, out)  # a row sent just before the end still counts
                s.process.join(1)
                why = _signal_name(s.process.exitcode)
                if s.job is not None:
                    out.append(_Outcome(s.job, None, f"its worker process (pid {s.pid}) died: {why}"))
                if not s.ready:
                    self.start_failures += 1
                    if self.start_failures > 2 * len(self.slots):
                        raise RockisoError(f"the sweep's worker processes die as they start ({why}): "
                                           f"run one case with 'rockiso run' to see why")
                s.conn.close()
                self.slots[i] = self._start()
        self._dispatch()
        return out

    def alive(self) -> int:
        return sum(s.process.is_alive() for s in self.slots)

    def close(self, kill: bool = False) -> None:
        for s in self.slots:
            if not kill and s.job is None:
                try:
                    s.conn.send(None)
                except OSError:
                    pass
            else:
                s.process.terminate()
        for s in self.slots:
            s.process.join(5)
            if s.process.is_alive():  # pragma: no cover - ignored SIGTERM
                s.process.kill()
                s.process.join(5)
            s.conn.close()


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
