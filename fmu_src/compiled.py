"""The compiled code an FMU carries in its native binary, seen from the slave's Python.

On Linux, with a C compiler at build time, ``binaries/<platform>/<model>.so`` is rockiso's native
loader (``native_*.c``) compiled together with the C files of the FMU's own folder
(``fmu_src/<Model>/*.c``: its communication step; rockiso.native_loader). The slave finds its own
binary already loaded in the process (:func:`own_binary`), takes the step's functions from it
(:func:`function`) and runs the step compiled; without that binary (no compiler at build time,
another platform, an instance made outside an FMU) it runs the Python step of ``rockiso.models``,
and :func:`why_python` says why.

``ROCKISO_FMU_STEP=python`` in the environment makes every slave run its Python step (to compare
the two, or to rule the compiled one out).

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import ctypes
import os
import sys

import _ctypes

#: The environment variable that makes every slave run its Python step ("python").
STEP_ENV = "ROCKISO_FMU_STEP"

# (handle, name) -> the ctypes function, made once per process: a CFUNCTYPE is a new class, and
# pythonfmu makes a new slave at every fmi2Instantiate (pythonfmu_compat, 16: no new objects per
# instance that outlive it)
_FUNCTIONS: dict = {}
_PROTOTYPES: dict = {}


def forced_python() -> bool:
    """Whether ``ROCKISO_FMU_STEP=python`` asks for the Python step."""
    return os.environ.get(STEP_ENV, "").strip().lower() == "python"


def own_binary(slave) -> int | None:
    """The dlopen handle of this FMU instance's own native binary when it is loaded in the process
    (``binaries/linux64/<model>.so``, ``binaries/x86_64-linux`` in an FMI 3.0 build), else None:
    on other platforms, or for an instance made outside an FMU (no resources folder)."""
    resources = getattr(slave, "resources", None)
    if not resources or not sys.platform.startswith("linux"):
        return None
    from .fmi_layer import FMI_VERSION

    platform = "x86_64-linux" if FMI_VERSION == 3 else "linux64"  # FMI 3.0's name of the folder
    # os.path and _ctypes, not pathlib and ctypes.CDLL: pathlib interns every part of the path and
    # CDLL makes a class per library, both new objects at every instantiation (pythonfmu_compat, 16)
    path = os.path.join(os.path.dirname(os.path.normpath(resources)), "binaries", platform, slave.modelName + ".so")
    try:  # RTLD_NOLOAD: the library already loaded (glibc matches it by file), never a new load
        return _ctypes.dlopen(path, os.RTLD_NOLOAD)
    except OSError:
        return None
    # the handle is never closed, as ctypes.CDLL never closed it: each instance holds one reference
    # to the loaded library, and fmpy's FMU2Slave, whose freeInstance unloads the library it
    # loaded once, can instantiate again only thanks to these references


def has_symbol(handle: int, name: str) -> bool:
    try:
        _ctypes.dlsym(handle, name)
    except OSError:
        return False
    return True


def function(handle: int, name: str, restype, *argtypes):
    """The C function ``name`` of the library ``handle`` as a ctypes function (the GIL released
    while it runs); OSError when the library has no such symbol."""
    key = (handle, name)
    fn = _FUNCTIONS.get(key)
    if fn is None:
        signature = (restype, *argtypes)
        prototype = _PROTOTYPES.get(signature)
        if prototype is None:
            prototype = _PROTOTYPES[signature] = ctypes.CFUNCTYPE(restype, *argtypes)
        fn = _FUNCTIONS[key] = prototype(_ctypes.dlsym(handle, name))
    return fn


def check_layout(handle: int, symbol: str, structure: type, fields: tuple[str, ...]) -> None:
    """Raise RuntimeError unless the C layout function ``symbol`` (which writes sizeof and the
    offsets of ``fields``) agrees with the ctypes ``structure`` that mirrors it."""
    out = (ctypes.c_int64 * (1 + len(fields)))()
    function(handle, symbol, None, ctypes.c_void_p)(ctypes.addressof(out))
    mine = (ctypes.sizeof(structure), *(getattr(structure, f).offset for f in fields))
    if tuple(out) != mine:
        raise RuntimeError(f"{symbol}: the compiled layout {tuple(out)} is not the Python mirror's {mine}")


_checked: set = set()


def why_python(handle: int | None, step: str, layout: str, structure: type, fields: tuple[str, ...]) -> str | None:
    """None when the library ``handle`` carries the compiled step ``step`` (its C layout checked
    against ``structure`` once, :func:`check_layout`), else why the Python step runs instead."""
    if handle is None:
        return "the FMU's binary is not loaded (not on Linux, or an instance made outside an FMU)"
    if forced_python():
        return f"{STEP_ENV}=python"
    if not has_symbol(handle, "rockiso_loader_abi"):
        return "the FMU's binary is pythonfmu's own: it was built without a C compiler"
    if not has_symbol(handle, step):
        return f"its binary has no {step}"
    if (handle, step) not in _checked:
        check_layout(handle, layout, structure, fields)
        _checked.add((handle, step))
    return None
