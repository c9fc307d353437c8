"""Values derived from a file, computed once per process while the file stays the same.

Every run binds its scenario to the FMUs: it asks whether the cached builds are current (which
reads and analyses every FMU source), reads each FMU's modelDescription and identifies each FMU by
its content. None of that changes between runs unless a file does, so :class:`FileMemo` keeps the
result per file and computes it again only when the file's (mtime, size, inode, device) change.

Like git's index, an entry is not trusted when it was recorded less than :data:`RACY_SECONDS` after
the file's mtime: a second write within the file system's timestamp granularity (often a few
milliseconds) would leave all four unchanged, so a file written just now is read again each time
until it has aged.
"""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Callable, Generic, TypeVar

__all__ = ["FileMemo", "RACY_SECONDS", "signatures", "all_trusted"]

RACY_SECONDS = 2.0
T = TypeVar("T")


def signatures(paths) -> tuple:
    """(mtime, size, inode, device) of each path (None for one that does not exist)."""
    out = []
    for p in paths:
        try:
            st = os.stat(p)
        except OSError:
            out.append(None)
            continue
        out.append((st.st_mtime_ns, st.st_size, st.st_ino, st.st_dev))
    return tuple(out)


def all_trusted(sigs) -> bool:
    """Whether every signature is of a file that exists and was written more than
    :data:`RACY_SECONDS` ago (see the module docstring)."""
    limit = time.time_ns() - int(RACY_SECONDS * 1e9)
    return all(s is not None and s[0] < limit for s in sigs)


class FileMemo(Generic[T]):
    """``memo(path)`` is ``compute(path)``, computed again only when the file changed (see above)."""

    def __init__(self, compute: Callable[[Path], T]):
        self._compute = compute
        self._entries: dict[Path, tuple[tuple[int, int, int, int], bool, T]] = {}
        self._lock = threading.Lock()

    def __call__(self, path: str | os.PathLike) -> T:
        path = Path(path)
        st = os.stat(path)
        signature = (st.st_mtime_ns, st.st_size, st.st_ino, st.st_dev)
        entry = self._entries.get(path)
        if entry is not None and entry[0] == signature and entry[1]:
            return entry[2]
        value = self._compute(path)
        trusted = st.st_mtime_ns < time.time_ns() - int(RACY_SECONDS * 1e9)
        with self._lock:
            self._entries[path] = (signature, trusted, value)
        return value

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
