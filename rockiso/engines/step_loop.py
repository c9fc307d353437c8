"""The fixed-step Jacobi loop compiled (``step_loop.c``), so that a macro step costs the FMUs' own
calls and no Python.

The Python loop (:func:`rockiso.engines.fmpy_master.run_jacobi`) makes 8 ctypes calls per macro step
for three FMUs, each marshalling its arguments and releasing and taking back the GIL; at 10 ms steps
that is about a quarter of a run's CPU time (120 s of sea-state-5: 1.9-2.0 s of CPU with the Python
loop, 1.45-1.6 s with this one, on a shared machine; benchmarks/README.md has the engine comparison). The compiled loop makes the same FMI calls in the same order
on the same function pointers (fmpy's loaded libraries), one ctypes call per slice of steps, so
the results are bit-identical (tests/test_step_loop.py).

It is compiled once per content of ``step_loop.c`` with the C compiler the FMU build uses
(:func:`rockiso.native_loader.find_compiler`) into ``<cache>/step-loop/`` (rockiso.paths). Without
a compiler, or with ``ROCKISO_STEP_LOOP=python``, runs take the Python loop, with the same results
(:func:`why_not` says why). Hand-written rather than a library: cffi or Cython would add a build
dependency for 40 lines of C.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import threading
from pathlib import Path
from ..native_loader import find_compiler
from ..paths import step_loop_cache

__all__ = ["library", "why_not", "Port", "SLICE_STEPS"]

SOURCE = Path(__file__).with_name("step_loop.c")
# steps per call into C: between slices the loop checks for Ctrl-C and reports progress
SLICE_STEPS = 256


class Port(ctypes.Structure):
    """``rk_port`` of step_loop.c: one FMU's entry points and where its values live in a row."""

    _fields_ = [("do_step", ctypes.c_void_p), ("component", ctypes.c_void_p),
                ("get", ctypes.c_void_p), ("out_vrs", ctypes.c_void_p), ("n_out", ctypes.c_size_t),
                ("out_column", ctypes.c_size_t),
                ("set", ctypes.c_void_p), ("in_vrs", ctypes.c_void_p), ("n_in", ctypes.c_size_t),
                ("in_column", ctypes.c_size_t), ("fmi3", ctypes.c_int)]


_lock = threading.Lock()
_state: dict = {}


def _compile(target: Path) -> str | None:
    """Compile step_loop.c into ``target`` (atomically: a temporary file beside it, renamed);
    None, or the reason it could not."""
    compiler = find_compiler()
    if compiler is None:
        return "no C compiler (cc, gcc, clang or $CC) was found"
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"the cache folder {target.parent} cannot be made: {exc.strerror or exc}"
    tmp = target.with_name(f".{target.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        proc = subprocess.run([*compiler, "-O2", "-shared", "-fPIC", "-Wall", "-o", str(tmp), str(SOURCE)],
                              capture_output=True, text=True,
                              env=dict(os.environ, TMPDIR=str(target.parent)))
        if proc.returncode != 0:
            return f"compiling {SOURCE.name} failed ({' '.join(compiler)}): {proc.stderr.strip()[:500]}"
        os.replace(tmp, target)
    except OSError as exc:
        return f"compiling {SOURCE.name} into {target.parent} failed: {exc.strerror or exc}"
    finally:
        try:
            tmp.unlink()
        except OSError:
            pass
    return None


def _load():
    if os.environ.get("ROCKISO_STEP_LOOP", "").strip().lower() == "python":
        return None, "ROCKISO_STEP_LOOP=python"

    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
    target = step_loop_cache() / f"rockiso_step_loop_{digest}.so"
    if not target.is_file():
        why = _compile(target)
        if why is not None:
            return None, why
    try:
        lib = ctypes.CDLL(str(target))  # CDLL: the GIL is released while the FMUs step, as in fmpy
    except OSError as exc:
        return None, f"{target} cannot be loaded: {exc}"
    fn = lib.rockiso_jacobi
    fn.restype = ctypes.c_long
    fn.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p,
                   ctypes.c_long, ctypes.c_long, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
    return fn, None


def library():
    """The compiled ``rockiso_jacobi`` (a ctypes function), or None (then :func:`why_not`)."""
    key = (os.environ.get("ROCKISO_STEP_LOOP", ""), os.environ.get("ROCKISO_CACHE", ""))
    with _lock:
        if key not in _state:
            _state[key] = _load()
        return _state[key][0]


def why_not() -> str | None:
    """Why runs take the Python loop (None when the compiled loop is used)."""
    library()
    key = (os.environ.get("ROCKISO_STEP_LOOP", ""), os.environ.get("ROCKISO_CACHE", ""))
    return _state[key][1]
