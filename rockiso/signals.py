"""SIGINT (Ctrl-C) and SIGTERM for the command line: the first one stops the command, cleanly; any
later one is ignored, so that the cleanup it started (freeing the FMUs, removing temporary folders,
leaving ``--out`` as it was) completes instead of ending in a traceback.

:func:`install` (called by ``rockiso.cli.main``) sets the handler for both signals. The first
signal raises KeyboardInterrupt where the program is, unless an engine is running FMU code
(:func:`deferring`): then it only sets :data:`FLAG`, which the engine checks between macro steps
(a KeyboardInterrupt raised inside pythonfmu's Python code crashes the process:
rockiso.fmu_src.pythonfmu_compat, 8). :func:`received` tells which signal it was, for the exit code
(130 after SIGINT, 143 after SIGTERM).

Outside the command line (rockiso as a library: a notebook, a sweep worker) nothing is installed and
:class:`rockiso.engines.common.DeferredInterrupt` defers Ctrl-C on its own during a run only.
"""
from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["install", "installed", "received", "deferring", "FLAG", "EXIT_CODES"]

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
