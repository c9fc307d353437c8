"""Every place where rockiso works around a behaviour of pythonfmu 0.7.0, and why.

pythonfmu is pinned (pyproject.toml) because the workarounds below depend on its internals. Those
that live in the FMU are implemented here; the host side ones are listed with where they live.

In the FMU (this module, used by :mod:`.base`):

1. **Exceptions are released twice.** When a Python callback raises, pythonfmu's C++ wrapper turns
   it into fmi2Fatal and, in ``handle_py_exception`` -> ``cleanPyObject``, releases its references to
   the instance, its class and its log queue; ``fmi2FreeInstance`` (and ``fmi2Reset``) release them
   once more. The second release frees live objects and the host crashes later, in the garbage
   collector. :func:`keep_alive_after_exception` holds two extra references for the life of the
   process: a small leak per rejected call instead of a crash.
2. **The exception text is lost** ("unknown error") whenever anything was logged earlier in the same
   call, and nothing is logged unless the importer turned logging on. :func:`report` logs the
   message itself (once per exception) before the exception leaves the callback.
3. **An output without a setter is writable**: ``register_variable`` gives every non-constant
   variable a setter, so fmi2SetReal would overwrite an output. :mod:`.variables` gives outputs a
   setter that the base slave makes reject the call.
4. **The modelDescription lacks** units, ranges, ``<InitialUnknowns>`` (fmpy's validator fails
   without them) and round-tripping start values (``%.16g``): :mod:`.model_description`.
5. **Instance attributes that are pythonfmu's plumbing** (``vars``, ``log_queue``, ...) must not be
   part of an FMU state: :data:`PLUMBING`.

In the host (rockiso.engines):

6. **Resource URIs with percent-escapes** other than ``%20`` make ``fmi2Instantiate`` segfault: the
   fmpy master passes ``file:///`` URIs with a plain path.
7. **sys.path grows** by one ``resources`` folder per instantiation and is never cleaned: the fmpy
   master takes its folders off again after a run.
8. **A KeyboardInterrupt inside FMU code** takes path 1 and crashes the process at exit: the engines
   defer Ctrl-C to the next macro step (``rockiso.engines.common.DeferredInterrupt``).
"""
from __future__ import annotations

import traceback
from typing import Any

from pythonfmu.enums import Fmi2Status

#: Instance attributes of a pythonfmu slave that are its plumbing, not simulation state (5).
PLUMBING = frozenset({"vars", "log_queue", "instance_name", "resources", "visible"})

# See keep_alive_after_exception (1).
_KEEPALIVE: list = []


def keep_alive_after_exception(slave: Any) -> None:
    """Hold the references pythonfmu will release once too often after an exception (1)."""
    for _ in range(2):  # two distinct tuples: two references to each object
        _KEEPALIVE.append((slave, type(slave), slave.log_queue))


def report(slave: Any, exc: BaseException, status: Fmi2Status = Fmi2Status.error,
           quiet: tuple[type, ...] = ()) -> None:
    """Log an exception's text so that it reaches the importer, once per exception (2).

    Exceptions of the ``quiet`` types are user-facing (a bad value, a call in the wrong state) and
    are logged without a traceback.
    """
    if getattr(exc, "_rockiso_reported", False):
        return
    try:
        exc._rockiso_reported = True  # type: ignore[attr-defined]
    except AttributeError:
        pass
    text = f"{slave.modelName} {slave.instance_name!r}: {exc}"
    if not isinstance(exc, quiet):
        text += "\n" + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    slave.log(text, status)
