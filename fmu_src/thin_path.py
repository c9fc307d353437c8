"""The slave's side of the thin path (``native_fast.c``): its Real variables in memory the native
loader can read, and the block that tells the loader what it may do without Python.

Every Real variable of a slave is stored in one C array of doubles by value reference
(:class:`RealStore`), behind a descriptor on the slave's class (:class:`RealSlot`), so that
``slave.phi`` and the loader's fmi2GetReal read the same double and fmi2SetReal of an input
writes it for both: there is nothing to copy back and forth. The :class:`FastBlock` says which
value references are inputs (the loader stores fmi2SetReal of those) or other Real variables (it
answers fmi2GetReal of those), their limits, where the next step must start, and the slave's
compiled step, if it has one (the loader then runs fmi2DoStep without Python while every input and
the time are as the slave would accept them). The slave marks the block active only in
stepComplete; anything the loader does not serve goes to Python as before.

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import ctypes
import math

from . import compiled

FAST_MAGIC = 0x524B4650  # "RKFP": native_loader.h
FAST_VERSION = 1
FAST_INPUT, FAST_READ = 2, 1  # kinds by value reference (0: not served by the loader)
ATTACH = "rockiso_attach"

#: fmi2DoStep's compiled step: int step(void *kernel, double *values, const double *limits, double t, double h)
STEP_FUNCTION = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                 ctypes.c_double, ctypes.c_double)


class FastBlock(ctypes.Structure):
    """native_loader.h's FastBlock, field for field."""

    _fields_ = [("magic", ctypes.c_uint32), ("version", ctypes.c_uint32), ("active", ctypes.c_int32),
                ("n", ctypes.c_uint32), ("values", ctypes.c_void_p), ("limits", ctypes.c_void_p),
                ("kinds", ctypes.c_void_p), ("inputs", ctypes.c_void_p), ("n_inputs", ctypes.c_uint32),
                ("reserved", ctypes.c_uint32), ("next_time", ctypes.c_double), ("time_tolerance", ctypes.c_double),
                ("step", ctypes.c_void_p), ("kernel", ctypes.c_void_p), ("steps", ctypes.c_uint64),
                ("forwarded", ctypes.c_uint64)]


class RealSlot:
    """The descriptor of one Real variable on a slave's class: its value is ``_reals[index]``
    (the value reference) of the instance."""

    __slots__ = ("index",)

    def __init__(self, index: int):
        self.index = index

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        return obj._reals.values[self.index]

    def __set__(self, obj, value) -> None:
        obj._reals.values[self.index] = value


class RealStore:
    """The C arrays of one slave's Real variables by value reference: values, limits and kinds,
    grown while the slave declares its variables (and then fixed: the block points at them)."""

    def __init__(self, size: int = 64):
        self.size = 0
        self.values = self.limits = self.kinds = None
        self.inputs: list[int] = []
        self._grow(size)

    def _grow(self, size: int) -> None:
        values, limits, kinds = (ctypes.c_double * size)(), (ctypes.c_double * size)(), (ctypes.c_uint8 * size)()
        limits[:] = [math.inf] * size
        if self.size:
            values[:self.size], limits[:self.size], kinds[:self.size] = \
                self.values[:], self.limits[:], self.kinds[:]
        self.values, self.limits, self.kinds, self.size = values, limits, kinds, size

    def declare(self, vr: int, kind: int, limit: float) -> None:
        while vr >= self.size:
            self._grow(2 * self.size)
        self.kinds[vr], self.limits[vr] = kind, limit
        if kind == FAST_INPUT:
            self.inputs.append(vr)


def install_slot(cls: type, name: str, vr: int) -> None:
    """The class attribute ``name`` of the slave class ``cls``: a :class:`RealSlot` for ``vr``
    (the same for every instance: value references are given in declaration order)."""
    slot = cls.__dict__.get(name)
    if isinstance(slot, RealSlot):
        if slot.index != vr:
            raise RuntimeError(f"{cls.__name__}.{name}: value reference {vr}, but {slot.index} before")
        return
    for klass in type.mro(cls):  # (not __mro__: the slaves' metaclass stands in for it while pythonfmu looks)
        if name in klass.__dict__:
            raise RuntimeError(f"the Real variable {name!r} of {cls.__name__} would hide "
                               f"{klass.__name__}.{name}")
    setattr(cls, name, RealSlot(vr))


class ThinPath:
    """One slave's block and its attachment to the instance of the native loader."""

    def __init__(self, binary: int | None, store: RealStore, time_tolerance: float):
        self.store = store
        self.block = b = FastBlock()
        b.magic, b.version = FAST_MAGIC, FAST_VERSION
        b.time_tolerance = time_tolerance
        b.next_time = math.nan
        self._attach = (compiled.function(binary, ATTACH, ctypes.c_int, ctypes.c_void_p)
                        if binary is not None and compiled.has_symbol(binary, ATTACH) and not compiled.forced_python()
                        else None)
        self.attached = False
        self._inputs = None
        self._kernel_ref = None  # what keeps the compiled step's state alive while the block points at it

    @property
    def possible(self) -> bool:
        """Whether this slave runs under a loader with a thin path (and it is not turned off)."""
        return self._attach is not None

    def sync(self, active: bool, step=None) -> None:
        """Called after every call that can change what the loader may do: ``active`` (the slave
        in stepComplete) and the slave's compiled step (``(function address, kernel, owner)`` or
        None). Attaches the block on the first call (the loader forwarded this call)."""
        if self._attach is None:
            return
        b, store = self.block, self.store
        if not self.attached:
            self._inputs = (ctypes.c_uint32 * max(1, len(store.inputs)))(*store.inputs)
            b.n, b.n_inputs = store.size, len(store.inputs)
            b.values, b.limits = ctypes.addressof(store.values), ctypes.addressof(store.limits)
            b.kinds, b.inputs = ctypes.addressof(store.kinds), ctypes.addressof(self._inputs)
            self.attached = bool(self._attach(ctypes.addressof(b)))
            if not self.attached:
                return
        if step is None:
            b.step = b.kernel = None
            self._kernel_ref = None
        else:
            b.step, b.kernel, self._kernel_ref = step
        b.active = int(active)
