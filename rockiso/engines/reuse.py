"""What a run of the fmpy engine need not redo: unpacking FMUs and instantiating them.

Measured on a warm process (2 pythonfmu FMUs, wave -> isolator), a run used to spend about 70 ms
before its first step and after its last: per FMU, unzipping into a fresh folder (3-5 ms), loading
its shared library (5 ms), fmi2Instantiate (4-6 ms: pythonfmu reads, compiles and executes the slave
module again) and deleting the folder afterwards (20-30 ms). Two reuses remove all of it after the
first run of a process:

* :func:`unpacked` unpacks each FMU once into ``unpacked/`` of the cache root (rockiso.paths), in a
  folder named by the SHA-256 of the FMU file, shared by runs and processes. It unpacks into a
  private temporary folder and renames it into place, so two processes unpacking the same FMU at
  once both end up with one complete folder (the second rename fails and its copy is deleted).
* :class:`InstancePool` keeps the instances of a run that completed: each is terminated and reset
  (every variable back at its start value) and handed to the next run of the same FMU under the
  same instance name, which then sets its parameters and initializes it as it would a new one. An
  instance of rockiso's own FMUs is reset by restoring the FMU state taken right after its
  fmi2Instantiate (fmi2SetFMUstate, about 0.3 ms); any other by fmi2Reset (for pythonfmu, a new
  instance of the slave class after its module is compiled and run again: 1.5-2 ms a FMU). An
  instance of a run that failed is freed, never reused (after an exception pythonfmu's state is not
  to be trusted: rockiso.fmu_src.pythonfmu_compat, 1). Idle instances are freed at exit.

``ROCKISO_REUSE_FMUS=0`` in the environment turns both off (a fresh folder and fresh instances
for every run, deleted after it), for debugging an FMU or measuring the difference.
"""
from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
import threading
from collections import OrderedDict
from pathlib import Path

from fmpy import extract

from ..binding import BoundComponent
from ..errors import RockisoError
from ..memo import FileMemo
from ..paths import unpacked_fmu_cache
from .fmpy_instance import FmpyInstance, FmuLog

__all__ = ["reuse_enabled", "unpacked", "fmu_digest", "InstancePool", "POOL", "COMPLETE"]

#: The file written last into an unpacked folder: the folder is complete when it exists.
COMPLETE = ".rockiso-unpacked"
#: Idle instances kept at most (per FMU and instance name, and in all).
MAX_IDLE_PER_KEY = 2
MAX_IDLE = 32


def reuse_enabled() -> bool:
    """Whether runs reuse unpacked FMUs and instances (``ROCKISO_REUSE_FMUS`` is not ``0``)."""
    return os.environ.get("ROCKISO_REUSE_FMUS", "1").strip() != "0"


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


#: The SHA-256 of an FMU file, computed once per process while the file is unchanged.
fmu_digest = FileMemo(_sha256_file)


def unpacked(fmu: str | os.PathLike, root: str | os.PathLike | None = None) -> Path:
    """The folder holding the unpacked ``fmu`` (see the module docstring); unpacks it if needed."""
    fmu = Path(fmu)
    digest = fmu_digest(fmu)
    root = Path(root) if root is not None else unpacked_fmu_cache()
    final = root / f"{fmu.stem}-{digest[:24]}"
    if _complete(final, digest):
        return final
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".part", dir=root))
    try:
        try:
            extract(str(fmu), unzipdir=str(tmp))
        except Exception as exc:
            raise RockisoError(f"{fmu}: cannot unpack the FMU into {root}: {exc}") from None
        (tmp / COMPLETE).write_text(digest + "\n")
        for attempt in range(2):
            try:
                os.rename(tmp, final)
                return final
            except OSError:
                if _complete(final, digest):  # another process was first: use its folder
                    return final
                if attempt:
                    raise
                # a folder that is not complete (deleted in part by hand): nobody can be using it
                shutil.rmtree(final, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    raise AssertionError("unreachable")  # pragma: no cover


def _complete(folder: Path, digest: str) -> bool:
    try:
        return (folder / COMPLETE).read_text().strip() == digest
    except OSError:
        return False


class InstancePool:
    """Idle, reset FMU instances, by (unpacked folder, GUID, instance name); see the module
    docstring. Thread-safe: an instance is handed to one run at a time."""

    def __init__(self) -> None:
        self._idle: OrderedDict[tuple[str, str, str], list[FmpyInstance]] = OrderedDict()
        self._lock = threading.Lock()
        self.created = 0  # instances made by acquire (for tests and benchmarks)
        self.reused = 0   # instances handed out again

    @staticmethod
    def _key(bc: BoundComponent, unzip_dir: Path) -> tuple[str, str, str]:
        return (str(unzip_dir), bc.md.guid, bc.name)

    def acquire(self, bc: BoundComponent, unzip_dir: Path, log: FmuLog) -> FmpyInstance:
        """An instantiated instance of ``bc`` (an idle one if there is one), logging into ``log``."""
        key = self._key(bc, unzip_dir)
        with self._lock:
            idle = self._idle.get(key)
            inst = idle.pop() if idle else None
            if idle is not None and not idle:
                del self._idle[key]
            if inst is not None:
                self.reused += 1
        if inst is not None:
            inst.use_log(bc, log)
            return inst
        inst = FmpyInstance(bc, unzip_dir, log=log)
        try:
            inst.instantiate()
            inst.keep_fresh_state()  # its reset at release is then a state restore
        except BaseException:
            inst.free()
            raise
        with self._lock:
            self.created += 1
        return inst

    def release(self, inst: FmpyInstance) -> None:
        """Take back the instance of a run that completed: reset it and keep it (or free it when
        the reset fails or the pool is full)."""
        try:
            inst.reset()
        except Exception:
            inst.free()
            return
        key = (str(inst._unzip), inst.bc.md.guid, inst.name)
        evicted: list[FmpyInstance] = []
        with self._lock:
            idle = self._idle.setdefault(key, [])
            self._idle.move_to_end(key)
            if len(idle) < MAX_IDLE_PER_KEY:
                idle.append(inst)
            else:
                evicted.append(inst)
            while sum(len(v) for v in self._idle.values()) > MAX_IDLE:
                oldest = next(iter(self._idle))
                evicted += self._idle.pop(oldest)
        for e in evicted:
            e.free()

    def clear(self) -> None:
        """Free every idle instance."""
        with self._lock:
            idle = [i for v in self._idle.values() for i in v]
            self._idle.clear()
        for inst in idle:
            inst.free()

    def idle_count(self) -> int:
        with self._lock:
            return sum(len(v) for v in self._idle.values())


#: The process's pool, used by the fmpy engine.
POOL = InstancePool()
# Before the interpreter finalizes: pythonfmu's instances hold Python objects of this interpreter.
atexit.register(POOL.clear)
