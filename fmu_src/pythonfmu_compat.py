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
    in all, 1000 cycles: 39 MB). The slaves' metaclass (:class:`DefinedOnce`, below) returns the class of
    the first run for an identical class body. The same ``findClass`` also releases the module's
    dict once too often (a borrowed reference), which the leaked classes happened to make up for:
    :func:`reference_module_globals` adds that reference back, once per instance.
15. **What findClass keeps of every class it finds** (pythonfmu 0.7.0, ``PySlaveInstance.cpp``):
    for every class-valued name the re-executed module defines it makes a list of the class's
    MRO (``PySequence_List``) and, for each class in it, ``PyObject_Repr`` and
    ``PyUnicode_AsUTF8String`` of that, and never releases any of them; ``PyList_Insert`` into
    ``sys.path`` keeps its string too. For QzsIsolator that was 6.9 kB a cycle (eight classes
    imported by name into the slave's module). The slaves' modules import modules, not classes,
    so the slave is the one class found; its metaclass gives it and the base slave one repr
    string each (``DefinedOnce.__repr__``), so only the bytes copies are new; and
    :func:`release_mro_lists` frees the MRO lists (the one leaked object the garbage collector
    can see); :func:`release_path_entry` frees the sys.path string. ``clearLogBuffer`` keeps a
    reference to the text and the category of every message it passes on: the base slave's
    ``log`` passes one category string per status and interns the text, so a repeated message
    costs nothing more. The bytes copies (three a cycle, 0.2 MB per 1000) are what is left of
    findClass's leaks; under the native loader (Linux) findClass runs once per instance name and
    folder, as the loader reuses pythonfmu's instances (its "spares", 17).
16. **Instantiate/free grew the process's memory** (1.7 to 4.0 MB of RSS per 1000
    cycles, ``tests/test_leaks.py``), though nothing was lost for good:

    - *Dead slaves waited for the garbage collector.* pythonfmu's getter of every variable closes
      over the variable and the slave, so every slave is a reference cycle, freed only when the
      collector comes to its generation, often hundreds of instantiations later; the pages the
      dead slaves took meanwhile stay with the process. The base slave hands pythonfmu its log
      queue as a :class:`SlaveLogQueue` and from then on refers to it only weakly: when pythonfmu
      releases the queue (fmi2FreeInstance, fmi2Reset) the queue breaks the slave's cycles, and
      the slave is freed there and then.
    - *Python's table of interned strings doubled once* (0.5 MB, at about the 800th cycle): three
      interned strings were made and freed at every instantiation (the parts of the FMU's path that
      pathlib interns in finding the FMU's binary, and the names of the slave module's dotted
      imports that the parser interns when findClass recompiles it); a dict that gains and loses
      keys runs out of free slots and is rebuilt at three times its live keys, which had crossed
      2**15 / 3. :func:`.compiled.own_binary` uses ``os.path``, and :func:`finding_class` keeps
      the names of the module's first run alive.
    - *A bounded cache:* a tuple built from a generator is grown by resizing and, freed, joins
      Python's free list of its size (at most 2000 per size). The parameter tuples of
      ``models.validation`` are built from lists; tuples of one other size per FMU, built
      elsewhere (not traced further), still fill one such list, 0.1 to 0.4 MB, once.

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
17. **Every fmi2Instantiate rebuilds** what pythonfmu finds of the slave (15): the loader keeps the
    instances freed as spares and takes one back with pythonfmu's fmi2Reset (a new Python slave)
    for an instantiation with the same name, resources and visible flag (``native_fmi2.c``, 6).

In the host (rockiso.engines):

12. **sys.path grows** by one ``resources`` folder per instantiation and is never cleaned: the base
    slave keeps one entry per folder (so re-instantiating from one folder adds nothing), and the fmpy
    master takes its folders off again after a run.
13. **A KeyboardInterrupt inside FMU code** takes path 1 and crashes the process at exit: the engines
    defer Ctrl-C to the next macro step (``rockiso.engines.common.DeferredInterrupt``).
"""
from __future__ import annotations

import ctypes
import gc
import sys
import traceback
import weakref
from abc import ABCMeta
from typing import Any

from .compiled import has_symbol
from .fmi_layer import Slave as Fmi2Slave  # Fmi3Slave in an FMI 3.0 build (fmi_layer)
from .fmi_layer import Status as Fmi2Status  # Fmi3Status in an FMI 3.0 build (fmi_layer)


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


def release_mro_lists(cls: type, mro: list | None = None) -> int:
    """Free the lists of ``cls``'s MRO (or of ``mro``) that pythonfmu's findClass made and dropped
    (15): lists equal to it that nothing refers to but their one leaked reference. Returns how
    many."""
    mro = list(cls.__mro__) if mro is None else mro
    found = [r for r in gc.get_referrers(cls) if type(r) is list and r is not mro and r == mro]
    released = 0
    for lst in found:
        # held by `found`, this loop, getrefcount's argument, and the leaked reference: nothing
        # else (no container, frame or object the collector knows of) holds it
        if gc.get_referrers(lst) == [found] and sys.getrefcount(lst) == 4:
            ctypes.pythonapi.Py_DecRef(ctypes.py_object(lst))
            released += 1
    return released


def release_path_entry(folder: str | None) -> None:
    """Keep one ``sys.path`` entry per resources folder (12), releasing the string pythonfmu
    inserted for this instantiation when an older entry for the folder is there (15): pythonfmu
    keeps a reference to every string it inserts, so the string would outlive its removal."""
    if not folder or sys.path.count(folder) < 2:
        return
    newest = sys.path[0] if sys.path and sys.path[0] == folder else None
    if newest is None:  # not where pythonfmu puts it: keep the first entry, drop the later ones
        first = sys.path.index(folder)
        sys.path[first + 1:] = [p for p in sys.path[first + 1:] if p != folder]
        return
    del sys.path[0]
    rest = sys.path.index(folder)
    sys.path[rest + 1:] = [p for p in sys.path[rest + 1:] if p != folder]
    # held by `newest`, getrefcount's argument and pythonfmu's leaked reference, nothing else
    if type(newest) is str and sys.getrefcount(newest) == 3 and not gc.get_referrers(newest):
        ctypes.pythonapi.Py_DecRef(ctypes.py_object(newest))


class SlaveLogQueue(list):
    """The log queue of a slave once pythonfmu's C++ holds it (16): the slave refers to it only
    weakly, so pythonfmu's reference is the last one, and when pythonfmu lets the instance go
    (fmi2FreeInstance, fmi2Reset) the queue dies with it and breaks the reference cycles of the
    slave: pythonfmu's getter of every variable closes over the variable and the slave, and the
    base slave's setters over the slave. Unbroken, the collector frees a slave only at a later
    collection (often of the oldest generation, hundreds of instantiations later), and the
    memory of the dead instances piles up in between."""

    __slots__ = ("owner", "__weakref__")

    def __del__(self) -> None:
        ref = getattr(self, "owner", None)
        owner = ref() if ref is not None else None
        if owner is None:
            return
        variables = owner.__dict__.get("vars")
        for var in (variables.values() if isinstance(variables, dict) else ()):
            var.__dict__.clear()  # its getter, setter, and the rest
        owner.__dict__.clear()


def native_loader_present(binary: int | None) -> bool:
    """Whether an FMU instance runs under rockiso's native loader (2): ``binary``, the handle of its
    own ``binaries/linux64/<model>.so`` loaded in this process (:func:`.compiled.own_binary`; None
    on other platforms and for an instance made outside an FMU), exports ``rockiso_loader_abi``."""
    return binary is not None and has_symbol(binary, "rockiso_loader_abi")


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


# ------------------------------------------------------------------- the slaves' class (14, 15, 16)
class DefinedOnce(ABCMeta):
    """The metaclass of the slaves: a class statement run again with the same body returns the
    class it made the first time (14: pythonfmu 0.7 re-executes the slave's module
    at every fmi2Instantiate and keeps each new class alive, about 30 kB an instance)."""

    _made: dict = {}

    def __new__(mcls, name, bases, namespace, **kwargs):
        key = (namespace.get("__module__"), namespace.get("__qualname__", name))
        body = class_body(namespace)
        made = mcls._made.get(key)
        if made is not None and made[1] == body and made[0].__bases__ == bases:
            cell = namespace.get("__classcell__")
            if cell is not None:  # the methods' __class__ (for super()) is the class returned
                cell.cell_contents = made[0]
            return made[0]
        cls = super().__new__(mcls, name, bases, namespace, **kwargs)
        mcls._made[key] = (cls, body)
        cls._rockiso_repr = f"<class '{cls.__module__}.{cls.__qualname__}'>"
        return cls

    def __repr__(cls) -> str:
        # one string per class, not a new one at every call: pythonfmu's findClass keeps every
        # repr it makes of the slave's MRO (15)
        return cls.__dict__.get("_rockiso_repr") or super().__repr__()

    # What pythonfmu's findClass reads of the slave it finds (15), between the
    # end of the slave module's run (finding_class) and the instance's __init__ (found_class):
    # the class and a stand-in for Fmi2Slave with one repr string, so that what findClass keeps
    # is two short bytes objects and a list of two (which found_class frees). At any other time,
    # and for any other class, the true MRO.
    _finding: set = set()

    @property
    def __mro__(cls):  # noqa: PLW3201 (the attribute findClass reads)
        if cls in DefinedOnce._finding:
            return (cls, FMI2SLAVE_FOR_FIND_CLASS)
        return type.__dict__["__mro__"].__get__(cls)


class Fmi2SlaveForFindClass:
    """Stands for Fmi2Slave in the MRO findClass reads: its repr is the one findClass matches
    ("<class '....Fmi2Slave'>"), the same string object at every call."""

    __slots__ = ()
    TEXT = f"<class '{Fmi2Slave.__module__}.{Fmi2Slave.__qualname__}'>"

    def __repr__(self) -> str:
        return self.TEXT

    # pythonfmu's builder imports the slave's module too, then asks ``Fmi2Slave in getmro(cls)``
    def __eq__(self, other) -> bool:
        return other is self or other is Fmi2Slave

    def __hash__(self) -> int:
        return hash(Fmi2Slave)


FMI2SLAVE_FOR_FIND_CLASS = Fmi2SlaveForFindClass()


# By slave module name: the code of its first run and the parts of the dotted names in it, interned
# (16).
MODULE_CODE: dict = {}


def finding_class(cls: type) -> None:
    """Called last in a slave's module: pythonfmu's findClass reads the slave's MRO next.

    Also keeps the code of the module's first run (the import) alive: pythonfmu compiles the
    module's text again at every fmi2Instantiate, and the names its parser interns (an import's
    dotted module name, and each part of it) would otherwise be new interned strings each time,
    freed again after the run; that churn makes Python's table of interned strings double once
    (16)."""
    DefinedOnce._finding.add(cls)
    if cls.__module__ not in MODULE_CODE:
        code = sys._getframe(1).f_code
        MODULE_CODE[cls.__module__] = (code, {sys.intern(p) for n in code.co_names for p in n.split(".")})


# Instantiations between two searches for the MRO lists findClass leaked (15).
# The search (gc.get_referrers) scans every object the collector tracks: 20-70 ms in a host that
# has numpy, scipy and matplotlib loaded, at every fmi2Instantiate and fmi2Reset, which was most
# of a short run's cost. The lists are small (one pointer per class of the MRO): leaving up to 64 of
# them between searches costs a few kB, and every search frees all of those found.
RELEASE_MRO_EVERY = 64
FOUND_COUNT: dict = {}


def found_class(cls: type) -> None:
    """In the instance's __init__: findClass is done; free the lists of the MRO it read, every
    :data:`RELEASE_MRO_EVERY` instantiations of the class (the first included)."""
    if cls in DefinedOnce._finding:
        DefinedOnce._finding.discard(cls)
    n = FOUND_COUNT.get(cls, 0)
    FOUND_COUNT[cls] = n + 1
    if n % RELEASE_MRO_EVERY == 0:
        release_mro_lists(cls, [cls, FMI2SLAVE_FOR_FIND_CLASS])
        release_mro_lists(cls)  # a class found without finding_class (its whole MRO read)


def class_body(namespace) -> tuple:
    """What a class body defined, comparable between two runs of the same source (whose code
    objects differ in their file name: pythonfmu compiles the module's text under its name)."""
    return tuple(sorted((k, fingerprint(v)) for k, v in namespace.items()
                        if k not in ("__classcell__", "__module__", "__qualname__")))


def fingerprint(value) -> Any:
    code = getattr(value, "__code__", None) or getattr(getattr(value, "__func__", None), "__code__", None)
    if code is None and isinstance(value, type(fingerprint.__code__)):
        code = value
    if code is None:
        if hasattr(value, "__dict__") and not isinstance(value, type):  # not its address-bearing repr
            return (type(value).__qualname__, tuple(sorted((k, fingerprint(v))
                                                           for k, v in vars(value).items())))
        return repr(value)
    return (code.co_code, code.co_names, code.co_varnames,
            tuple(fingerprint(c) if hasattr(c, "co_code") else repr(c) for c in code.co_consts))



class LogQueueOwner:
    """The slaves' log queue as pythonfmu's C++ must hold it (16): a :class:`SlaveLogQueue`, which
    the slave refers to only weakly once pythonfmu holds it (a base class of the base slave)."""

    @property
    def log_queue(self) -> list:
        """pythonfmu's queue of messages for the importer (its ``log`` appends to it)."""
        d = self.__dict__
        queue = d.get("_log_queue")
        if queue is None:
            ref = d.get("_log_queue_ref")
            queue = ref() if ref is not None else None
        if queue is None:  # not set yet (or released with the instance)
            self.log_queue = []
            queue = d["_log_queue"]
        return queue

    @log_queue.setter
    def log_queue(self, value: list) -> None:  # pythonfmu's __init__: self.log_queue = []
        queue = SlaveLogQueue(value)
        queue.owner = weakref.ref(self)
        self.__dict__["_log_queue"] = queue
        self.__dict__.pop("_log_queue_ref", None)

    def _get_log_queue(self) -> list:
        """What pythonfmu's C++ calls once, right after ``__init__``, and holds until it lets the
        instance go: from then on the slave refers to the queue only weakly (16)."""
        queue = self.log_queue
        self.__dict__["_log_queue_ref"] = weakref.ref(queue)
        self.__dict__.pop("_log_queue", None)
        return queue
