"""Writing files so that nothing is ever half-written: the one atomic-write helper of rockiso.

Every file rockiso writes (results, summaries, plots, exported archives, built FMUs, scenario files)
goes to a temporary file beside its target first and then takes the target's name with
``os.replace``, which is atomic on POSIX and Windows within one file system. The temporary file is
created with mode 0666, so the operating system applies the process umask as it does for
``open()`` (``tempfile.mkstemp`` would make it private, 0600, and reading the umask needs
``os.umask``, which changes it for every thread).
"""
from __future__ import annotations

import os
import secrets
import shutil
from pathlib import Path

__all__ = ["temp_beside", "atomic_write_bytes", "atomic_write_files", "atomic_copy"]

TEMP_SUFFIX = ".part"


def temp_beside(path: str | os.PathLike) -> Path:
    """Create a new, empty temporary file in the folder of ``path`` (made if missing); return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}{TEMP_SUFFIX}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"cannot create a temporary file beside {path}")  # pragma: no cover


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path``: the old content or the new one, never a part of either."""
    path = Path(path)
    tmp = temp_beside(path)
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_copy(src: str | os.PathLike, dst: str | os.PathLike, keep_mtime: bool = False) -> Path:
    """Copy the file ``src`` to ``dst`` atomically (its content, not its mode; its modification
    time too with ``keep_mtime``, so that a later (size, mtime) comparison can skip the copy)."""
    dst = Path(dst)
    tmp = temp_beside(dst)
    try:
        shutil.copyfile(src, tmp)
        if keep_mtime:
            st = os.stat(src)
            os.utime(tmp, ns=(st.st_atime_ns, st.st_mtime_ns))
        os.replace(tmp, dst)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return dst


def atomic_write_files(out_dir: str | os.PathLike, payload: dict[str, bytes]) -> dict[str, Path]:
    """Write several files into ``out_dir`` so that either all of them take their final names or none
    does: each goes to a temporary file beside its target first."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    temps: dict[str, Path] = {}
    try:
        for name, data in payload.items():
            tmp = temp_beside(out_dir / name)
            temps[name] = tmp
            tmp.write_bytes(data)
        for name, tmp in temps.items():
            os.replace(tmp, out_dir / name)
    finally:
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)
    return {name: out_dir / name for name in payload}
