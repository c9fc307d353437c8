"""rockiso's one process pool: the worker processes of a sweep's cases, a frequency response's two
directions and a calibration's cases.

What it guarantees:

* **Spawned, not forked** (a forked child would inherit the parent's threads and loaded libraries).
* **No worker outlives its parent**, however the parent dies: on Linux the kernel sends the worker
  SIGTERM when its parent ends (``prctl(PR_SET_PDEATHSIG)``, even after SIGKILL); elsewhere, and as a
  second line, a thread of the worker waits on the parent's sentinel (a pipe the parent holds: it
  closes when the parent ends) and does the same. A worker still there :data:`GRACE` seconds later
  (stuck in foreign code) leaves with ``os._exit``.
* **Signals** (rockiso.signals): a worker ignores SIGINT from its first instruction (Ctrl-C at a
  terminal reaches the whole process group; stopping is the parent's decision) and stops on SIGTERM
  as the command line does: FMU code is left at the next macro step (``signals.deferring``), the
  ``finally`` blocks run, the worker leaves without a traceback. The parent holds SIGINT and SIGTERM
  back while it starts a worker (``signals.held``), so that no signal lands in the middle of sending
  the worker its start-up data.
* **A lost worker loses only its job**: the pool reports it (:class:`Outcome` ``lost``) and starts
  another worker in its place (not ProcessPoolExecutor: when one of its workers dies it fails every
  pending job without saying whose worker it was, and it cannot stop its workers on Ctrl-C).
* **Nothing left behind**: :meth:`WorkerPool.close` stops the workers (``kill``: SIGTERM, SIGKILL
  after :data:`GRACE`) and then removes the temporary folders of the ``temp_prefixes`` that no live
  process holds (rockiso.files' locks), e.g. those of a worker killed with SIGKILL.

Worker side: a job is ``fn(*args)`` with ``fn`` importable (pickled by name); inside it,
:func:`report` sends a progress message to the parent (``on_message(tag, message)``).

Example::

    from rockiso.workers import WorkerPool
    with WorkerPool(2) as pool:
        squares = pool.map(pow, [(2, 2), (3, 2)])
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
from collections import deque
from dataclasses import dataclass
from typing import Callable
from multiprocessing import resource_tracker
from multiprocessing.connection import wait
import multiprocessing
import pickle

from . import signals
from .errors import RockisoError
from .files import clean_stale_temp_folders, remove_live_temporaries

__all__ = ["WorkerPool", "Outcome", "report", "GRACE", "exit_reason"]

#: s: how long a stopped worker may take to leave before it is killed (SIGKILL); also how long a
#: worker whose parent has gone may take to stop before it leaves with os._exit.
GRACE = 30.0

_PR_SET_PDEATHSIG = 1

# ------------------------------------------------------------------------------ worker side

_CONN = None  # the worker's end of its pipe (in a worker process)
_JOB = [None]  # the id of the job the worker runs


def report(*message) -> None:
    """Send ``message`` to the parent's ``on_message(tag, message)`` (in a worker; elsewhere a no-op)."""
    if _CONN is not None and _JOB[0] is not None:
        _CONN.send(("message", _JOB[0], message))


def _leave(code: int) -> None:
    """End the worker: its temporary folders removed, its output flushed, no interpreter teardown
    (pythonfmu's objects torn down at exit have crashed processes: rockiso.cli.console)."""
    try:
        remove_live_temporaries()
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


def _die_with_parent(parent_pid: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    if os.getppid() != parent_pid:  # the parent ended before the line above
        _leave(1)

    parent = multiprocessing.parent_process()
    if parent is None:  # pragma: no cover - not started by multiprocessing
        return

    def watch() -> None:
        wait([parent.sentinel])
        os.kill(os.getpid(), signal.SIGTERM)  # stop as the parent would stop us
        threading.Event().wait(GRACE)
        _leave(1)
    threading.Thread(target=watch, daemon=True, name="rockiso-parent-watch").start()


def _picklable(exc: BaseException) -> BaseException:
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _worker_main(conn, parent_pid: int) -> None:
    """The life of one worker process: say it is ready, take its setup, then take a job, say so, run
    it and send its value (or error) back, until told to leave or stopped."""
    global _CONN
    _CONN = conn
    code = 0
    try:
        signals.install_worker()  # a SIGTERM sent while this process started is handled here
        _die_with_parent(parent_pid)
        conn.send(("ready", os.getpid()))
        _, setup, setup_args = conn.recv()  # large setup data (a sweep's archive) comes this way,
        if setup is not None:               # not with the process: see WorkerPool._start
            setup(*setup_args)
        while True:
            job = conn.recv()
            if job is None:
                break
            jid, fn, args = job
            _JOB[0] = jid
            conn.send(("started", jid, os.getpid()))
            try:
                value = fn(*args)
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # the job's own failure: the parent decides what it means
                conn.send(("error", jid, _picklable(exc)))
            else:
                conn.send(("done", jid, value))
            _JOB[0] = None
            if signals.FLAG[0]:  # SIGTERM came while the job deferred it: the parent stops us
                break
    except KeyboardInterrupt:  # SIGTERM: the parent stops us, or has gone
        code = 0
    except (EOFError, OSError):  # the parent's end of the pipe is closed: it has gone
        code = 1
    except BaseException as exc:  # a broken setup: one line, the parent says more
        try:
            conn.send(("broken", f"{type(exc).__name__}: {exc}"))
        except Exception:
            pass
        code = 1
    _leave(code)


# ------------------------------------------------------------------------------ parent side

@dataclass
class Outcome:
    """What became of one job: its ``value``, the ``error`` it raised, or ``lost`` (why its worker
    process died under it). ``tag`` is what the caller gave :meth:`WorkerPool.submit`."""

    tag: object
    value: object = None
    error: BaseException | None = None
    lost: str = ""


def exit_reason(code: int | None) -> str:
    """A process's exit code in words: "killed by SIGKILL", "exit code 1"."""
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
    job: tuple | None = None  # (id, fn, args)
    broken: str = ""


@dataclass
class _Job:
    id: int
    fn: Callable
    args: tuple
    tag: object = None


class WorkerPool:
    """``workers`` worker processes, one job at a time each (see the module docstring).

    ============== ===============================================================================
    setup          f(*setup_args) run once in each worker before its first job (e.g. keep the
                   sweep's archive); ``setup_args`` are sent to every worker once
    name           the processes' name
    on_start       f(tag, pid) when a worker takes a job
    on_message     f(tag, message) for each :func:`report` of a job
    temp_prefixes  $TMPDIR prefixes of the workers' temporary folders, cleaned after close
    ============== ===============================================================================
    """

    kind = "local"

    def __init__(self, workers: int, *, setup: Callable | None = None, setup_args: tuple = (),
                 name: str = "rockiso-worker", on_start: Callable | None = None,
                 on_message: Callable | None = None, temp_prefixes=()):
        if not (isinstance(workers, int) and workers >= 1):
            raise RockisoError(f"workers = {workers!r}: valid is a whole number >= 1")
        self.ctx = multiprocessing.get_context("spawn")
        self.setup, self.setup_args, self.name = setup, tuple(setup_args), name
        self.on_start, self.on_message = on_start, on_message
        self.temp_prefixes = tuple(temp_prefixes)
        self.queue: deque = deque()
        self.jobs: dict[int, _Job] = {}
        self._next = 0
        self.start_failures = 0
        self.slots: list[_Slot] = []
        self.closed = False
        try:
            for _ in range(workers):
                self._start(None)
        except BaseException:
            self.close(kill=True)
            raise

    # -- starting
    def _start(self, index: int | None) -> None:
        """Start a worker in slot ``index`` (None: a new slot). Its start-up data is kept small (the
        setup goes through the pipe once it is ready): multiprocessing writes it while holding the
        pipe's read end too, so a worker dying before it has read a large one would block us."""
        resource_tracker.ensure_running()  # not inside signals.held(): it unblocks the signals itself
        parent, child = self.ctx.Pipe()
        p = self.ctx.Process(target=_worker_main, args=(child, os.getpid()), daemon=True, name=self.name)
        with signals.held():  # a signal now would cut the worker's start-up data in half
            try:
                p.start()
            finally:
                child.close()
            slot = _Slot(p, parent)
            if index is None:
                self.slots.append(slot)
            else:
                self.slots[index] = slot

    # -- jobs
    def submit(self, fn: Callable, *args, tag=None) -> int:
        """Queue ``fn(*args)`` for the next free worker; its id."""
        job = _Job(self._next, fn, args, tag)
        self._next += 1
        self.jobs[job.id] = job
        self.queue.append(job)
        return job.id

    def _dispatch(self) -> None:
        for s in self.slots:
            if s.ready and s.job is None and self.queue:
                job = self.queue.popleft()
                s.job = (job.id, job.fn, job.args)
                try:
                    s.conn.send(s.job)
                except OSError:  # died just now: its sentinel says so at the next wait
                    pass

    def _receive(self, s: _Slot, out: list[Outcome]) -> bool:
        """Read what ``s`` sent; False when its pipe is closed."""
        try:
            while s.conn.poll():
                msg = s.conn.recv()
                kind = msg[0]
                if kind == "ready":
                    s.ready, s.pid = True, msg[1]
                    self.start_failures = 0
                    s.conn.send(("setup", self.setup, self.setup_args))
                elif kind == "started":
                    if self.on_start is not None:
                        self.on_start(self.jobs[msg[1]].tag, msg[2])
                elif kind == "message":
                    if self.on_message is not None:
                        self.on_message(self.jobs[msg[1]].tag, msg[2])
                elif kind in ("done", "error"):
                    job = self.jobs.pop(msg[1])
                    out.append(Outcome(job.tag, msg[2] if kind == "done" else None,
                                       msg[2] if kind == "error" else None))
                    s.job = None
                elif kind == "broken":
                    s.broken = msg[1]
        except (EOFError, OSError):
            return False
        return True

    def outcomes(self, timeout: float) -> list[Outcome]:
        """The jobs that ended within ``timeout`` s (waiting at most that long for one)."""
        self._dispatch()
        out: list[Outcome] = []
        ready = wait([s.conn for s in self.slots] + [s.process.sentinel for s in self.slots], timeout)
        for i, s in enumerate(self.slots):
            open_ = self._receive(s, out) if s.conn in ready else True
            if s.process.sentinel in ready or not open_:
                self._receive(s, out)  # a value sent just before the end still counts
                s.process.join(GRACE)
                why = exit_reason(s.process.exitcode)
                if s.job is not None:
                    job = self.jobs.pop(s.job[0])
                    out.append(Outcome(job.tag, lost=f"its worker process (pid {s.pid}) died: {why}"))
                if not s.ready:
                    self.start_failures += 1
                    if self.start_failures > 2 * len(self.slots):
                        detail = f": {s.broken}" if s.broken else ""
                        raise RockisoError(f"the worker processes die as they start ({why}{detail})")
                s.conn.close()
                self._start(i)
        self._dispatch()
        return out

    def pending(self) -> int:
        """Jobs submitted and not ended yet."""
        return len(self.jobs)

    def alive(self) -> int:
        return sum(s.process.is_alive() for s in self.slots)

    def map(self, fn: Callable, items) -> list:
        """``[fn(x) for x in items]`` over the workers, in order; the first error is raised here, a
        lost worker is a RockisoError."""
        ids = [self.submit(fn, x, tag=k) for k, x in enumerate(items)]
        values: dict[int, object] = {}
        while len(values) < len(ids):
            for o in self.outcomes(1.0):
                if o.lost:
                    raise RockisoError(f"a worker process was lost: {o.lost}")
                if o.error is not None:
                    raise o.error
                values[o.tag] = o.value
        return [values[k] for k in range(len(ids))]

    # -- the end
    def close(self, kill: bool = False) -> None:
        """Stop the workers: idle ones are told to leave; busy ones (all with ``kill``) get SIGTERM and
        stop at their next safe point; any still there after :data:`GRACE` s is killed. Then the
        workers' stale temporary folders go."""
        if self.closed:
            return
        self.closed = True
        for s in self.slots:
            if not kill and s.job is None:
                try:
                    s.conn.send(None)
                except OSError:
                    pass
            else:
                with contextlib.suppress(OSError):
                    s.process.terminate()
        for s in self.slots:
            s.process.join(GRACE)
            if s.process.is_alive():  # pragma: no cover - stuck in foreign code
                s.process.kill()
                s.process.join(GRACE)
            s.conn.close()
        if self.temp_prefixes:
            for prefix in self.temp_prefixes:
                clean_stale_temp_folders(prefix)

    def __enter__(self) -> "WorkerPool":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(kill=exc_type is not None)
