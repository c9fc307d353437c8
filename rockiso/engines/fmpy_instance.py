"""One FMU instance driven through fmpy's low-level FMI 2.0 or 3.0 API, for the fmpy master.

An FMI 3.0 FMU (``fmiVersion="3.0"``) gets ``fmpy.fmi3.FMU3Slave`` under the FMI 2.0 names the
engines call (:class:`FMU3SlaveAs2`: ``setReal`` is fmi3SetFloat64, ``getFMUstate`` fmi3GetFMUState,
``setupExperiment`` + ``enterInitializationMode`` fmi3EnterInitializationMode), and raw entry points
with the FMI 2.0 signatures the step loop uses (fmi3DoStep's extra out-arguments and fmi3GetFloat64's
nValues filled in here), so the master runs FMI 2.0 and 3.0 components alike.

It adds to ``fmpy.fmi2.FMU2Slave``: a log that errors can quote, RFC 3986 resource URIs (a plain
path for an FMU built without the native loader: rockiso.fmu_src.pythonfmu_compat, 9), parameters set one call each (so that a rejected
one is named exactly), raw entry points for the step loop, and a ``free`` that never raises.
"""
from __future__ import annotations

import ctypes
import itertools
import os
import re
import threading
import weakref
from pathlib import Path
from typing import Callable

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from fmpy.fmi2 import calloc, free

from ..binding import BoundComponent, fmi_version
from ..errors import RockisoError
from ..native_loader import has_loader
from ..paths import unpacked_fmu_cache

__all__ = ["FmuLog", "FmpyInstance", "make_callbacks", "STATUS_NAMES"]

STATUS_NAMES = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]

# Raw prototypes taking plain addresses: the step loop passes pointers into pre-built arrays without
# fmpy's per-call wrapper, argument conversion and status check (about 8 us a call less).
PROTO_DOSTEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                ctypes.c_int)
PROTO_GETSET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                                ctypes.c_void_p)


# FMI 3.0: fmi3DoStep(instance, t, h, noSetFMUStatePriorToCurrentPoint, *eventHandlingNeeded,
# *terminateSimulation, *earlyReturn, *lastSuccessfulTime); fmi3GetFloat64(instance, vr, nvr, values,
# nValues)
PROTO_DOSTEP3 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                 ctypes.c_bool, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                 ctypes.c_void_p)
PROTO_GETSET3 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                                 ctypes.c_void_p, ctypes.c_size_t)


class FMU3SlaveAs2(FMU3Slave):
    """fmpy's FMI 3.0 co-simulation slave under the FMI 2.0 names of the same calls, as the engines
    make them (scalar variables only: nValues = nvr)."""

    def setReal(self, vr, values):
        return self.setFloat64(vr, values)

    def getReal(self, vr):
        return self.getFloat64(vr)

    def setInteger(self, vr, values):
        return self.setInt32(vr, values)

    def getInteger(self, vr):
        return self.getInt32(vr)

    def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None):
        # FMI 3.0 has no fmi3SetupExperiment: the times go to fmi3EnterInitializationMode
        self._experiment = (tolerance, startTime, stopTime)

    def enterInitializationMode(self, tolerance=None, startTime=0.0, stopTime=None):
        tolerance, startTime, stopTime = getattr(self, "_experiment", (tolerance, startTime, stopTime))
        return super().enterInitializationMode(tolerance, startTime, stopTime)

    def getFMUstate(self):
        return self.getFMUState()

    def setFMUstate(self, state):
        return self.setFMUState(state)

    def freeFMUstate(self, state):
        return self.freeFMUState(state)


def _raw_fmi3(dll):
    """(do_step, get_real, set_real) of an FMI 3.0 library with the FMI 2.0 raw signatures."""
    do_step3 = PROTO_DOSTEP3(("fmi3DoStep", dll))
    get3 = PROTO_GETSET3(("fmi3GetFloat64", dll))
    set3 = PROTO_GETSET3(("fmi3SetFloat64", dll))
    flags = (ctypes.c_bool * 3)()  # eventHandlingNeeded, terminateSimulation, earlyReturn
    last = ctypes.c_double()  # lastSuccessfulTime
    size = ctypes.sizeof(ctypes.c_bool)
    out = (ctypes.addressof(flags), ctypes.addressof(flags) + size, ctypes.addressof(flags) + 2 * size,
           ctypes.addressof(last))

    def do_step(addr, t, h, no_set_prior):
        return do_step3(addr, t, h, bool(no_set_prior), *out)

    def get_real(addr, vrs, n, values):
        return get3(addr, vrs, n, values, n)

    def set_real(addr, vrs, n, values):
        return set3(addr, vrs, n, values, n)

    do_step.keep = (do_step3, flags, last)  # alive as long as the function
    # the library's own entry points, for the compiled step loop (rockiso.engines.step_loop)
    do_step.native, get_real.native, set_real.native = do_step3, get3, set3
    return do_step, get_real, set_real


class FmuLog:
    """Collects the FMUs' log messages so that an error can quote them (the last 50)."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, int, str]] = []

    def __call__(self, component, instance_name, status, category, message) -> None:
        try:
            text = message.decode("utf-8", "replace") if message else ""
            name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        except Exception:  # pragma: no cover - never raise into C
            return
        self.messages.append((name, int(status), text))
        del self.messages[:-50]

    def last_for(self, name: str) -> str:
        """The most telling recent message of an instance: the FMU's own error text rather than
        pythonfmu's generic "Fatal py exception ... unknown error" that follows it."""
        generic = ("unknown error", "Fatal py exception")
        mine = [(st, text.strip()) for inst, st, text in self.messages if inst == name and text.strip()]
        for st, text in reversed(mine):
            if st >= 2 and not any(g in text for g in generic):
                return text.splitlines()[-1]
        return mine[-1][1].splitlines()[-1] if mine else ""


# fmpy's logger proxy (fmpy.logging.addLoggerProxy: the C function that formats an FMU's variadic
# message) keeps ONE Python logger for the whole process, the one it was given last: every FMU
# instance's messages went to the logger of the instance created most recently, so an instance kept
# for reuse logged into another run's log (its error message was missing from its own run's error
# after an FMI 3.0 run). So the proxy is always given the same dispatcher, and
# each instance's callbacks carry their own componentEnvironment (FMI 2.0 passes it back as the
# logger's first argument), by which the dispatcher finds the instance's log.
_LOGS: dict[int, Callable] = {}
_LOGS_LOCK = threading.Lock()
_next_environment = itertools.count(1)


def _dispatch(environment, instance_name, status, category, message) -> None:
    log = _LOGS.get(environment or 0)
    if log is not None:
        log(environment, instance_name, status, category, message)


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


def _forget(environment: int) -> None:
    with _LOGS_LOCK:
        _LOGS.pop(environment, None)


def make_callbacks(log) -> fmi2CallbackFunctions:
    """FMI callbacks logging into ``log`` (keep the returned object alive while FMUs use it; ``log``
    gets the messages of the instances made with them, and only theirs)."""
    cb = fmi2CallbackFunctions()
    environment = next(_next_environment)
    with _LOGS_LOCK:
        _LOGS[environment] = log
    weakref.finalize(cb, _forget, environment)
    cb.componentEnvironment = environment
    cb.logger = _DISPATCH
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        # formats the variadic message in C; fmpy builds without its C logger lack it (kept lazy so
        # that its absence costs only the formatting, below)
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(cb))  # its one logger: always _DISPATCH
    except Exception:  # pragma: no cover
        pass
    return cb


def reuse_root_of(folder: Path) -> bool:
    """Whether ``folder`` is in the cache of unpacked FMUs (rockiso.engines.reuse)."""
    try:
        return Path(folder).resolve().is_relative_to(unpacked_fmu_cache().resolve())
    except OSError:
        return False


class _LogTarget:
    """The logger an instance was instantiated with, forwarding to the log of the run that uses it
    now (an instance reused through fmi2Reset keeps the callbacks it was created with)."""

    def __init__(self, log: FmuLog):
        self.log = log

    def __call__(self, *args) -> None:
        self.log(*args)


class FmpyInstance:
    """One instantiated FMU of a bound scenario, unpacked in ``unzip_dir``.

    Without ``callbacks`` it owns its FMI callbacks (they must live as long as the instance), which
    log into ``log``, and :meth:`use_log` points them at another run's log when the instance is
    reused (rockiso.engines.reuse); given ``callbacks`` (made by :func:`make_callbacks` and kept
    alive by the caller) are used as they are. :meth:`reset` takes a terminated instance back to the
    instantiated state (fmi2Reset).
    """

    def __init__(self, bc: BoundComponent, unzip_dir: Path, callbacks=None, log: FmuLog | None = None):
        log = log if log is not None else FmuLog()
        self.bc, self.name, self.log = bc, bc.name, log
        self.fmi = fmi_version(bc.md)
        cls = FMU3SlaveAs2 if self.fmi == 3 else FMU2Slave
        self.fmu = cls(guid=bc.md.guid, unzipDirectory=str(unzip_dir),
                       modelIdentifier=bc.md.coSimulation.modelIdentifier, instanceName=bc.name)
        self.instantiated = False
        self.initialized = False
        # an FMI 3.0 instance logs through fmi3LogMessageCallback, always its own (into ``log``)
        self._target = _LogTarget(log) if callbacks is None or self.fmi == 3 else None
        self._callbacks = make_callbacks(self._target) if callbacks is None else callbacks
        self._unzip = unzip_dir
        self.addr = 0
        # an FMU state taken right after fmi2Instantiate (keep_fresh_state), restored by reset
        self._fresh = None

    def use_log(self, bc: BoundComponent, log: FmuLog) -> None:
        """Serve another run: its bound component (same FMU, same name) and its log (an instance
        with callbacks of its own only)."""
        if self._target is None:
            raise RuntimeError(f"{self.name}: an instance on the caller's callbacks logs where they do")
        self.bc, self.log = bc, log
        self._target.log = log

    def own_fmu(self) -> bool:
        """Whether this is an FMU of rockiso's (its resources name it: rockiso_guid.txt), whose FMU
        state holds every variable, the FMI state machine and the slave's dynamic state, and may be
        taken right after fmi2Instantiate (rockiso.fmu_src.base, fmu_state)."""
        return self.fmi == 2 and bool(self.bc.md.coSimulation.canGetAndSetFMUstate) and \
            Path(self._unzip, "resources", "rockiso_guid.txt").is_file()

    def keep_fresh_state(self) -> None:
        """Take the state of the instance just instantiated, for :meth:`reset` to restore (an
        instance of rockiso's own FMUs only: see :meth:`own_fmu`)."""
        if self.instantiated and self._fresh is None and self.own_fmu():
            self._fresh = self.call("fmi2GetFMUstate", self.fmu.getFMUstate)

    def reset(self) -> None:
        """fmi2Terminate (if initialized), then the instance as after fmi2Instantiate, with every
        variable at its start value. With a state kept by :meth:`keep_fresh_state` that state is set
        (fmi2SetFMUstate: 0.1 ms), else fmi2Reset (pythonfmu reads, compiles and runs the slave's
        module again and makes a new instance of its class: 1.5-2 ms a FMU). tests/test_reuse.py
        checks that runs on instances reset either way equal those on fresh instances, bit for bit.
        Raises RockisoError if a call fails."""
        f = self.fmu
        if self.initialized:
            self.call("fmi2Terminate", f.terminate)
            self.initialized = False
        if self._fresh is not None:
            self.call("fmi2SetFMUstate", f.setFMUstate, self._fresh)
            return
        self.call("fmi2Reset", f.reset)

    def fail(self, what: str, status: int | None = None) -> RockisoError:
        """The error for a call that failed: the component, the call, its status, the FMU's message."""
        msg = self.log.last_for(self.name)
        st = "" if status is None else \
            f" with status {STATUS_NAMES[status] if 0 <= status < 6 else status}"
        return RockisoError(f"component '{self.name}' ({self.bc.fmu.name}): {what} failed{st}"
                            f"{': ' + msg if msg else ''}")

    def call(self, what: str, fn, *args):
        """``fn(*args)`` through fmpy's wrapper; a non-OK status becomes :meth:`fail`'s error."""
        try:
            return fn(*args)
        except FMICallException as exc:
            raise self.fail(what, exc.status) from None

    def _log3(self, env, status, category, message) -> None:
        self._target(None, self.name.encode(), status, category, message)

    def _instantiate3(self) -> None:
        """fmi3InstantiateCoSimulation: the resources as a plain path ending in a separator (FMI 3.0
        names no URI). pythonfmu3's binary decodes "%20" in it into a space, so a path holding "%20"
        is refused here rather than left to miss its folder."""
        resources = str(Path(self._unzip, "resources").resolve()) + os.sep
        if "%20" in resources:
            where = "ROCKISO_CACHE" if reuse_root_of(self._unzip) else "TMPDIR"
            raise RockisoError(f"component '{self.name}': the FMU was unpacked into {resources}, whose name "
                               f"holds '%20', which pythonfmu3's binary reads as a space; set {where} to a "
                               f"folder without one")
        f = self.fmu
        f.logMessage = fmi3LogMessageCallback(self._log3)  # alive as long as the instance
        f.intermediateUpdate = fmi3IntermediateUpdateCallback()
        none = (ctypes.c_uint32 * 0)()
        f.component = f.fmi3InstantiateCoSimulation(
            self.name.encode(), f.guid.encode(), resources.encode(), False, True, False, False,
            none, 0, None, f.logMessage, f.intermediateUpdate)
        if not f.component:
            raise self.fail("fmi3InstantiateCoSimulation")
        self.instantiated = True
        self.addr = f.component if isinstance(f.component, int) else \
            ctypes.cast(f.component, ctypes.c_void_p).value
        self.raw_do_step, self.raw_get_real, self.raw_set_real = _raw_fmi3(f.dll)

    def instantiate(self) -> None:
        if self.fmi == 3:
            return self._instantiate3()
        resources = Path(self._unzip, "resources").resolve()
        if has_loader(self._unzip):
            uri = resources.as_uri()  # RFC 3986, percent-encoded: the loader decodes any of it
        else:
            # pythonfmu's own binary decodes only %20 and crashes on other escapes: a plain path
            uri = "file://" + resources.as_posix() if resources.as_posix().startswith("/") \
                else "file:///" + resources.as_posix()
            if re.search("%[0-9A-Fa-f]{2}", uri):  # it would decode it and miss the folder
                where = "ROCKISO_CACHE" if reuse_root_of(self._unzip) else "TMPDIR"
                raise RockisoError(f"component '{self.name}': the FMU was unpacked into {resources}, "
                                   f"whose name holds a %-escape, and it was built without rockiso's "
                                   f"native loader (no C compiler); set {where} to a folder without one")
        f = self.fmu
        f.callbacks = self._callbacks
        f.component = f.fmi2Instantiate(self.name.encode(), 1, f.guid.encode(), uri.encode(),
                                        ctypes.byref(self._callbacks), 0, 1)
        if not f.component:
            raise self.fail("fmi2Instantiate")
        self.instantiated = True
        self.addr = f.component if isinstance(f.component, int) else \
            ctypes.cast(f.component, ctypes.c_void_p).value
        self.raw_do_step = PROTO_DOSTEP(("fmi2DoStep", f.dll))
        self.raw_get_real = PROTO_GETSET(("fmi2GetReal", f.dll))
        self.raw_set_real = PROTO_GETSET(("fmi2SetReal", f.dll))

    def set_parameters(self) -> None:
        """The scenario's values: one call per type (a run of 30 parameters made 30 calls, 0.2 ms);
        when the FMU refuses one, again one call per parameter so that the rejected one is named
        exactly (each value set again is the one already set: the result is the same)."""
        setters = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                   "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}
        by_type: dict[str, tuple[list, list]] = {}
        for p in self.bc.component.parameters.values():
            vrs, values = by_type.setdefault(p.type, ([], []))
            vrs.append(self.bc.variables[p.name].valueReference)
            values.append(p.value)
        try:
            for kind, (vrs, values) in by_type.items():
                setters[kind](vrs, values)
            return
        except FMICallException:
            pass
        for p in self.bc.component.parameters.values():
            vr = self.bc.variables[p.name].valueReference
            self.call(f"setting parameter {p.name} = {p.value!r}{' (' + p.origin + ')' if p.origin else ''}",
                      setters[p.type], [vr], [p.value])

    def setup(self, start_time: float, stop_time: float) -> None:
        if self.fmi == 3:
            self.call("fmi3EnterInitializationMode", self.fmu.enterInitializationMode, None, start_time,
                      stop_time)
            self.initialized = True
            return
        self.call("fmi2SetupExperiment", self.fmu.setupExperiment, None, start_time, stop_time)
        self.call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)
        self.initialized = True

    def free(self) -> None:
        """Terminate (if initialized), free the instance and unload the library; never raises."""
        f = self.fmu
        if self.instantiated:
            v3 = self.fmi == 3
            try:
                if self.initialized:
                    (f.fmi3Terminate if v3 else f.fmi2Terminate)(f.component)
            except Exception:
                pass
            try:
                (f.fmi3FreeInstance if v3 else f.fmi2FreeInstance)(f.component)
            except Exception:
                pass
            self.instantiated = False
        try:
            f.freeLibrary()
        except Exception:
            pass
