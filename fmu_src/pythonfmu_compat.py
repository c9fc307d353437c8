"""Every place where rockiso works around a behaviour of pythonfmu 0.7.0, and why.

pythonfmu is pinned (pyproject.toml) because the workarounds below depend on its internals. Those
that live in the FMU's Python code are implemented here; the others are listed with where they live.

In the FMU's Python code (this module, used by :mod:`.base`):

1. **Exceptions are released twice.** When a Python callback raises, pythonfmu's C++ wrapper turns
   it into fmi2Fatal and, in ``handle_py_exception`` -> ``cleanPyObject``, releases its references to
   the instance, its class and its log queue; ``fmi2FreeInstance`` (and ``fmi2Reset``) release them
   once more. The second release frees live objects and the host crashes later, in the garbage
   collector. :func:`keep_alive_after_exception` holds two extra references for the life of the
   process: a small leak per raised exception instead of a crash.
2. **No fmi2Error.** pythonfmu returns fmi2OK, fmi2Discard (do_step returned False) or fmi2Fatal
   (anything raised), so a rejected value would end every instance in the process. Under rockiso's
   native loader (2a) a rejection is logged with fmi2Error and the callback returns normally;
   :func:`native_loader_present` tells the base slave whether the loader is there (else it raises).
3. **The exception text is lost** ("unknown error") whenever anything was logged earlier in the same
   call. :func:`report` logs the message itself (once per exception) before the exception leaves.
4. **An output without a setter is writable**: ``register_variable`` gives every non-constant
   variable a setter, so fmi2SetReal would overwrite an output. :mod:`.variables` gives outputs a
   setter that the base slave makes reject the call.
5. **Unknown value references** raise a KeyError and the first bad one ends a multi-value call: the
   base slave's ``set_xxx``/``get_xxx`` check each one.
6. **The modelDescription lacks** units, ranges, ``<InitialUnknowns>`` (fmpy's validator fails
   without them) and round-tripping start values (``%.16g``): :mod:`.model_description`.
7. **The state (de)serializers are static methods** without the instance, so they cannot report:
   bytes are checked when they are set (:mod:`.fmu_state`, ``RockisoSlave._restore``).
14. **The slave's module runs again at every fmi2Instantiate** (its ``findClass`` executes the
    module's source to find the class) and the list it builds of each new class's MRO is never
    released, so every instantiation kept a new class alive (30 kB; 40 kB per instantiate/free cycle
    in all, 1000 cycles: 39 MB). The slaves' metaclass (``base._DefinedOnce``) returns the class of
    the first run for an identical class body. The same ``findClass`` also releases the module's
    dict once too often (a borrowed reference), which the leaked classes happened to make up for:
    :func:`reference_module_globals` adds that reference back, once per instance.

In the native loader (``fmu_src/native_*.c``, Linux; ``native_fmi2.c``'s head comment has the details):

2a. a logged fmi2Error becomes the call's status (2);
8. **Unresolved libpython**: the binary needs libpython in the host's global scope (only Python
   hosts have it); the loader finds a Python and loads its libpython globally first.
9. **Resource URIs**: only ``%20`` is decoded and ``file://`` stripped, so other escapes (a ``+``,
   ``#``, non-ASCII letter in the path) crashed ``fmi2Instantiate``; the loader decodes any RFC 3986
   file URI.
10. **Logging only when the importer turned it on**, with exact category matches: the loader
    passes warnings and errors on always, and handles fmi2SetDebugLogging itself.
11. **Calls that crash it**: NULL or foreign instance and state pointers, NULL arrays, a
    serialization buffer larger than the state, fmi2GetBooleanStatus(fmi2Terminated) true after a
    discarded step: checked or answered by the loader.

In the host (rockiso.engines):

12. **sys.path grows** by one ``resources`` folder per instantiation and is never cleaned: the base
    slave keeps one entry per folder (so re-instantiating from one folder adds nothing), and the fmpy
    master takes its folders off again after a run.
13. **A KeyboardInterrupt inside FMU code** takes path 1 and crashes the process at exit: the engines
    defer Ctrl-C to the next macro step (``rockiso.engines.common.DeferredInterrupt``).
"""
from __future__ import annotations

import ctypes
import os
import sys
import traceback
from pathlib import Path
from typing import Any

from pythonfmu.enums import Fmi2Status


# See keep_alive_after_exception (1).
_KEEPALIVE: list = []


def keep_alive_after_exception(slave: Any) -> None:
    """Hold the references pythonfmu will release once too often after an exception (1)."""
    for _ in range(2):  # two distinct tuples: two references to each object
        _KEEPALIVE.append((slave, type(slave), slave.log_queue))


def reference_module_globals(slave: Any) -> None:
    """Give the slave's module dict the reference pythonfmu's ``findClass`` releases once too often
    at every fmi2Instantiate (14): it decrefs the borrowed ``PyModule_GetDict``. Each leaked class
    used to hold the dict alive; without that leak the dict would be freed after a dozen
    instantiations. Called once per instance (the base slave's ``__init__``); a fmi2Reset adds one
    too many, which only keeps the dict alive (it lives as long as the process anyway)."""
    module = sys.modules.get(type(slave).__module__)
    if module is not None:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(module.__dict__))


def native_loader_present(slave: Any) -> bool:
    """Whether this FMU instance runs under rockiso's native loader (2): its own
    ``binaries/linux64/<model>.so`` is loaded in this process and exports ``rockiso_loader_abi``.
    False on other platforms and for an instance made outside an FMU (no resources folder)."""
    resources = getattr(slave, "resources", None)
    if not resources or not sys.platform.startswith("linux"):
        return False
    path = Path(resources).parent / "binaries" / "linux64" / f"{slave.modelName}.so"
    try:  # RTLD_NOLOAD: the library already loaded (glibc matches it by file), never a new load
        return hasattr(ctypes.CDLL(str(path), mode=os.RTLD_NOLOAD), "rockiso_loader_abi")
    except OSError:
        return False


def report(slave: Any, exc: BaseException, status: Fmi2Status = Fmi2Status.error,
           quiet: tuple[type, ...] = ()) -> None:
    """Log an exception's text so that it reaches the importer, once per exception (3).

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
