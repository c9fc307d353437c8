"""SIGINT (Ctrl-C) and SIGTERM for the command line: the first one stops the command, cleanly; any
later one is ignored, so that the cleanup it started (freeing the FMUs, removing temporary folders,
leaving ``--out`` as it was) completes instead of ending in a traceback.

:func:`install` (called by ``rockiso.cli.main``) sets the handler for both signals. The first
signal raises KeyboardInterrupt where the program is, unless an engine is running FMU code
(:func:`deferring`): then it only sets :data:`FLAG`, which the engine checks between macro steps
(a KeyboardInterrupt raised inside pythonfmu's Python code crashes the process:
rockiso.fmu_src.pythonfmu_compat, 8). :func:`received` tells which signal it was, for the exit code
(130 after SIGINT, 143 after SIGTERM).

In a worker process of :mod:`rockiso.workers` (:func:`install_worker`) SIGINT is ignored (Ctrl-C at a
terminal reaches the whole process group: stopping is the parent's decision) and SIGTERM, the parent's
way of stopping a worker (and the signal a worker gets when its parent dies), is handled as above.
:func:`held` holds both signals back (pending, not lost) while a worker process is being started.

Outside the command line (rockiso as a library: a notebook) nothing is installed and
:class:`rockiso.engines.common.DeferredInterrupt` defers Ctrl-C on its own during a run only.
"""
from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["install", "install_worker", "installed", "received", "deferring", "held", "FLAG", "EXIT_CODES"]

_BOTH = (signal.SIGINT, signal.SIGTERM)

#: The exit code after each signal: 128 + its number.
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}

#: Set by the first signal; engines poll ``FLAG[0]`` between macro steps (a list: one shared cell).
FLAG = [False]
_state = {"installed": False, "received": None, "deferring": 0}


def _handler(signum, frame) -> None:
    if _state["received"] is not None:
        return  # a second Ctrl-C (or a SIGTERM after one): let the cleanup finish
    _state["received"] = signum
    FLAG[0] = True
    if _state["deferring"]:
        return  # an engine is inside FMU code: it stops at the next macro step
    raise KeyboardInterrupt


def install():
    """Handle SIGINT and SIGTERM as the module docstring says (main thread only). Returns a function
    that puts the previous handlers back (for callers of ``rockiso.cli.main`` in their own process)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = {sig: signal.signal(sig, _handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    _state.update(installed=True, received=None, deferring=0)
    FLAG[0] = False

    def restore() -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _state.update(installed=False, deferring=0)
        FLAG[0] = False
    return restore


def install_worker() -> None:
    """In a worker process (rockiso.workers): SIGINT ignored, SIGTERM as the command line handles it;
    then both unblocked (a worker starts with them blocked, see :func:`held`: a SIGTERM sent while it
    was starting is delivered now, to this handler)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _handler)
    _state.update(installed=True, received=None, deferring=0)
    FLAG[0] = False
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _BOTH)


@contextlib.contextmanager
def held():
    """SIGINT and SIGTERM held back inside, acted on at the way out (a KeyboardInterrupt then, as the
    handler would have raised it). Used while a worker process is started: a KeyboardInterrupt in the
    middle of it would leave the worker half its start-up data (an UnpicklingError traceback from it).

    Two layers: the signals are blocked in this thread (a process started inside inherits them
    blocked, so that a Ctrl-C cannot raise KeyboardInterrupt in it before it is ready:
    :func:`install_worker` unblocks them), and, as the kernel may deliver a signal to another thread
    of the process (numpy's, say) whose Python handler then runs here between two partial writes,
    the handler defers (the command line's, or in its place Python's default SIGINT handler).
    Main thread only (elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came = []
    before = FLAG[0]
    previous = None
    if _state["installed"]:
        _state["deferring"] += 1
    elif signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: came.append(signum))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, _BOTH) if hasattr(signal, "pthread_sigmask") else None
    try:
        yield
    finally:
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # pending signals are handled now
        if _state["installed"]:
            _state["deferring"] -= 1
        elif previous is not None:
            signal.signal(signal.SIGINT, previous)
    if came or (_state["installed"] and FLAG[0] and not before):
        raise KeyboardInterrupt


def installed() -> bool:
    return _state["installed"]


def received() -> int | None:
    """The signal that stopped the command (SIGINT or SIGTERM), or None."""
    return _state["received"]


@contextlib.contextmanager
def deferring():
    """While inside, the first signal only sets :data:`FLAG` (see the module docstring)."""
    _state["deferring"] += 1
    try:
        yield FLAG
    finally:
        _state["deferring"] -= 1
