"""Writing files so that nothing is ever half-written, and temporary files that never outlive their
run: the one home of rockiso's atomic writes and temporary folders.

Every file rockiso writes (results, summaries, plots, exported archives, built FMUs, scenario files)
goes to a temporary file beside its target first and then takes the target's name with
``os.replace``, which is atomic on POSIX and Windows within one file system. The temporary file is
created with mode 0666, so the operating system applies the process umask as it does for
``open()`` (``tempfile.mkstemp`` would make it private, 0600, and reading the umask needs
``os.umask``, which changes it for every thread).

A run's result set is written into a staging folder beside ``--out`` (:func:`staging_folder`) and
swapped in whole (:func:`swap_in`: one atomic exchange on Linux), so ``--out`` holds the complete old
set or the complete new one, never a mix.

**Leftovers.** Every temporary item (a ``.part`` file or staging folder beside a target, a
``rockiso-*`` folder in $TMPDIR) is locked while in use: an ``flock`` on a lock file (``X.lock``
beside ``X.part``; ``.rockiso-lock`` inside a $TMPDIR folder) held by the process that uses it, which
the kernel releases when that process dies, even by SIGKILL. :func:`clean_stale_beside` and
:func:`clean_stale_temp_folders` remove the items whose lock nobody holds (a killed run's), never one
a live run holds; an item without a lock file (a run killed in the microseconds before it took its
lock, or an older rockiso) only when it is older than :data:`STALE_AGE`.
"""
from __future__ import annotations

import ctypes
import errno
import fcntl
import json
import math
import os
import secrets
import shutil
import tempfile
import time
import weakref
from pathlib import Path

from .errors import RockisoError

__all__ = ["temp_beside", "atomic_write_bytes", "atomic_write_files", "atomic_copy", "json_bytes",
           "staging_folder", "swap_in", "temp_folder", "TempFolder", "clean_stale_beside", "clean_stale_temp_folders",
           "remove_live_temporaries", "check_writable_folder", "check_temp_dir", "TEMP_SUFFIX", "STALE_AGE",
           "PROBE_BYTES"]

TEMP_SUFFIX = ".part"
LOCK_SUFFIX = ".lock"
FOLDER_LOCK = ".rockiso-lock"
#: s: an unlocked temporary item without a lock file is a leftover once it is this old.
STALE_AGE = 600.0

# path of every temporary item this process holds -> the fd of its lock (released on close)
_LOCKS: dict[Path, int] = {}
# temporary folders this process created and has not removed yet (removed before os._exit too)
_LIVE: set[Path] = set()


def _lock(path: Path, create: bool) -> int | None:
    """An exclusive flock on ``path`` (created if ``create``; then it must not exist yet): its fd,
    or None when another process holds it (or, without ``create``, it is gone)."""
    flags = os.O_RDWR | (os.O_CREAT | os.O_EXCL if create else 0)
    try:
        fd = os.open(path, flags, 0o666)
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return None
        raise
    return fd


def _release(item: Path) -> None:
    fd = _LOCKS.pop(item, None)
    if fd is not None:
        if item.suffix == TEMP_SUFFIX:
            Path(str(item)[:-len(TEMP_SUFFIX)] + LOCK_SUFFIX).unlink(missing_ok=True)
        os.close(fd)


def _new_beside(path: Path, make) -> Path:
    """A new temporary item ``.<name>.<random>.part`` beside ``path`` (``make(item)`` creates it),
    with its lock ``.<name>.<random>.lock`` taken first."""
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        stem = path.parent / f".{path.name}.{secrets.token_hex(6)}"
        try:
            fd = _lock(Path(str(stem) + LOCK_SUFFIX), create=True)
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
        item = Path(str(stem) + TEMP_SUFFIX)
        _LOCKS[item] = fd
        try:
            make(item)
        except BaseException:
            _release(item)
            raise
        return item
    raise FileExistsError(f"cannot create a temporary file beside {path}")  # pragma: no cover


def temp_beside(path: str | os.PathLike) -> Path:
    """Create a new, empty temporary file in the folder of ``path`` (made if missing), locked until
    :func:`atomic_write_bytes` (or the caller's :func:`release_temp`) is done with it; return it."""
    def make(item: Path) -> None:
        os.close(os.open(item, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    return _new_beside(Path(path), make)


def release_temp(item: Path) -> None:
    """Give up the lock of a temporary item from :func:`temp_beside` or :func:`staging_folder`."""
    _release(Path(item))


def _atomically(path: Path, fill) -> Path:
    """Give ``path`` new content at once: ``fill(tmp)`` writes a locked temporary file beside it,
    which then replaces ``path``; on any failure the temporary file goes and ``path`` is as it was."""
    tmp = temp_beside(path)
    try:
        fill(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        _release(tmp)
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path``: the old content or the new one, never a part of either."""
    return _atomically(Path(path), lambda tmp: tmp.write_bytes(data))


def atomic_copy(src: str | os.PathLike, dst: str | os.PathLike, keep_mtime: bool = False) -> Path:
    """Copy the file ``src`` to ``dst`` atomically (its content, not its mode; its modification
    time too with ``keep_mtime``, so that a later (size, mtime) comparison can skip the copy)."""
    def fill(tmp: Path) -> None:
        shutil.copyfile(src, tmp)
        if keep_mtime:
            st = os.stat(src)
            os.utime(tmp, ns=(st.st_atime_ns, st.st_mtime_ns))
    return _atomically(Path(dst), fill)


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
            _release(tmp)
    return {name: out_dir / name for name in payload}


def json_bytes(obj) -> bytes:
    """``obj`` as indented JSON, strictly: a non-finite float (which ``json`` would write as the
    non-JSON ``NaN``/``Infinity``) becomes null. The one JSON writer of rockiso's files."""
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x
    return (json.dumps(clean(obj), indent=2, allow_nan=False) + "\n").encode()


# ----------------------------------------------------------------------------- result folders

def staging_folder(target: str | os.PathLike) -> Path:
    """A new, empty, locked folder ``.<name>.<random>.part`` beside ``target`` (whose parent is
    made if missing), to fill and then :func:`swap_in`. Stale ones of killed runs are removed first."""
    target = Path(target)
    clean_stale_beside(target)
    return _new_beside(target, lambda item: item.mkdir())


_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def swap_in(staging: str | os.PathLike, target: str | os.PathLike) -> None:
    """Make the folder ``staging`` (from :func:`staging_folder`) take the place of ``target``: in
    one atomic exchange where the system has it (Linux), so that ``target`` holds the complete old
    set or the complete new one at every instant; the old set is then removed. Elsewhere (or on a
    file system without the exchange) the old folder is first renamed aside, then the new one in:
    ``target`` is briefly missing, never mixed."""
    staging, target = Path(staging), Path(target)
    try:
        if target.exists() or target.is_symlink():
            if not _exchange(staging, target):
                aside = _new_beside(target, lambda item: None)
                try:
                    os.replace(target, aside)
                    try:
                        os.replace(staging, target)
                    except BaseException:
                        os.replace(aside, target)  # the old set back where it was
                        raise
                    shutil.rmtree(aside, ignore_errors=True)
                finally:
                    _release(aside)
                return
            shutil.rmtree(staging, ignore_errors=True)  # now the old set
        else:
            os.replace(staging, target)
    finally:
        _release(staging)


def clean_stale_beside(target: str | os.PathLike) -> list[Path]:
    """Remove the temporary items beside ``target`` (``.<name>.*.part`` and their locks) that no
    live process holds (see the module docstring); returns what was removed."""
    target = Path(target)
    removed = []
    try:
        entries = list(target.parent.glob(f".{glob_escape(target.name)}.*"))
    except OSError:
        return removed
    now = time.time()
    ours = set(_LOCKS) | {Path(str(k)[:-len(TEMP_SUFFIX)] + LOCK_SUFFIX) for k in _LOCKS
                          if str(k).endswith(TEMP_SUFFIX)}
    for item in entries:
        name = str(item)
        if item in ours:
            continue
        if name.endswith(TEMP_SUFFIX):
            lock = Path(name[:-len(TEMP_SUFFIX)] + LOCK_SUFFIX)
        elif name.endswith(LOCK_SUFFIX) and not Path(name[:-len(LOCK_SUFFIX)] + TEMP_SUFFIX).exists():
            lock = item  # a lock left alone (killed between taking it and creating its item)
        else:
            continue
        try:
            st = item.lstat()
        except OSError:
            continue
        if st.st_uid != os.getuid():
            continue
        if lock.exists():
            fd = _lock(lock, create=False)
            if fd is None:
                continue  # a live run holds it
            try:
                _remove(item)
                lock.unlink(missing_ok=True)
            finally:
                os.close(fd)
            removed.append(item)
        elif now - st.st_mtime > STALE_AGE:
            _remove(item)
            removed.append(item)
    return removed


def glob_escape(name: str) -> str:
    return "".join(f"[{c}]" if c in "*?[]" else c for c in name)


def _remove(item: Path) -> None:
    if item.is_dir() and not item.is_symlink():
        shutil.rmtree(item, ignore_errors=True)
    else:
        item.unlink(missing_ok=True)


# ----------------------------------------------------------------------------- $TMPDIR folders

class TempFolder:
    """A new temporary folder ``<prefix>*`` in $TMPDIR (or ``dir``), as an object: for one that lives
    longer than a ``with`` block (an unpacked .ssp kept by its Scenario, a worker's unpacked FMUs).
    ``path`` (and ``name``, its text, as tempfile.TemporaryDirectory has it); locked while it lives,
    removed by :meth:`cleanup`, when it is garbage, at exit, or before the command line's os._exit
    (:func:`remove_live_temporaries`). Stale folders of the same prefix left by killed runs are removed
    first (:func:`clean_stale_temp_folders`)."""

    def __init__(self, prefix: str, dir: str | os.PathLike | None = None):
        clean_stale_temp_folders(prefix, dir)
        self.path = Path(tempfile.mkdtemp(prefix=prefix, dir=dir))
        self.name = str(self.path)
        _LIVE.add(self.path)
        self._finalizer = weakref.finalize(self, _remove_temp_folder, self.path)
        try:
            _LOCKS[self.path] = _lock(self.path / FOLDER_LOCK, create=True)
        except BaseException:
            self.cleanup()
            raise

    def cleanup(self) -> None:
        self._finalizer()

    def __enter__(self) -> Path:
        return self.path

    def __exit__(self, *exc) -> None:
        self.cleanup()


def _remove_temp_folder(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)
    _LIVE.discard(path)
    fd = _LOCKS.pop(path, None)
    if fd is not None:
        os.close(fd)


def temp_folder(prefix: str, dir: str | os.PathLike | None = None) -> TempFolder:
    """``with temp_folder(prefix) as path:`` a :class:`TempFolder`, removed on the way out."""
    return TempFolder(prefix, dir)


def clean_stale_temp_folders(prefix: str, dir: str | os.PathLike | None = None) -> list[Path]:
    """Remove this user's ``<prefix>*`` folders in $TMPDIR (or ``dir``) that no live run holds."""
    root = Path(dir or tempfile.gettempdir())
    removed = []
    try:
        entries = list(root.glob(glob_escape(prefix) + "*"))
    except OSError:
        return removed
    now = time.time()
    for item in entries:
        if item in _LIVE:
            continue
        try:
            st = item.lstat()
        except OSError:
            continue
        if not item.is_dir() or item.is_symlink() or st.st_uid != os.getuid():
            continue
        lock = item / FOLDER_LOCK
        if lock.exists():
            fd = _lock(lock, create=False)
            if fd is None:
                continue
            try:
                shutil.rmtree(item, ignore_errors=True)
            finally:
                os.close(fd)
            removed.append(item)
        elif now - st.st_mtime > STALE_AGE:
            shutil.rmtree(item, ignore_errors=True)
            removed.append(item)
    return removed


def remove_live_temporaries() -> None:
    """Remove every temporary item this process still holds (before ``os._exit``, which skips the
    ``finally`` blocks' and finalizers' cleanup of whatever is still open)."""
    for path in list(_LIVE):
        _remove_temp_folder(path)
    for item in list(_LOCKS):
        if item.suffix == TEMP_SUFFIX:
            _remove(item)
        _release(item)


#: bytes a folder must take before a command starts writing into it: the probe written (and removed)
#: by :func:`check_writable_folder`, so that a full disk is found before the work, not after it.
PROBE_BYTES = 64 * 1024


def _probe(folder: Path, size: int) -> None:
    """Create, fill with ``size`` bytes and remove a file in ``folder``: OSError if it cannot be
    done (read-only file system, no permission, a full disk). The one true test: os.access says
    nothing of a full disk, nor, for root, of a read-only folder."""
    name = folder / f".rockiso-probe-{os.getpid()}-{secrets.token_hex(4)}"
    fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        block = b"\0" * min(size, 1 << 16)
        left = size
        while left > 0:
            left -= os.write(fd, block[:left])
    finally:
        os.close(fd)
        os.unlink(name)


def human_size(n: float) -> str:
    """``"1.5 MiB"``, ``"640.0 kiB"``, ``"512 bytes"``."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n:.0f} bytes"


def check_writable_folder(folder: Path, option: str, need: int = PROBE_BYTES,
                          what: str = "the results") -> None:
    """Fail before a run (not after it) if the folder ``option`` names, or holds, cannot be created or
    written: its nearest existing ancestor must be a writable folder that takes ``need`` bytes (a
    probe file of up to :data:`PROBE_BYTES` is written there and removed: a full or read-only disk is
    found by the write itself; beyond it the disk's free space, shutil.disk_usage, must hold ``need``:
    ``what`` is what needs it, named in the error with the figures)."""
    p = Path(folder)
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise RockisoError(f"{option}: {p} exists and is not a folder")
    try:
        _probe(p, min(need, PROBE_BYTES))
    except OSError as exc:
        raise RockisoError(f"{option}: cannot write into {p}: {exc.strerror or exc}") from None
    if need > PROBE_BYTES:
        try:
            free = shutil.disk_usage(p).free
        except OSError as exc:
            raise RockisoError(f"{option}: cannot tell the free space of {p}: {exc.strerror or exc}") from None
        if free < need:
            raise RockisoError(f"{option}: {p} has {human_size(free)} free; {what} need up to "
                               f"{human_size(need)}: free some space or choose another folder")


#: the variables Python's tempfile reads, in its order
TEMP_VARIABLES = ("TMPDIR", "TEMP", "TMP")


def check_temp_dir() -> Path:
    """The temporary folder, checked: the first of $TMPDIR, $TEMP, $TMP that is set must be a
    writable folder with room (:func:`check_writable_folder`'s probe), else RockisoError naming it.
    Python's tempfile would silently fall back to /tmp (or the working folder) instead, so that a
    run succeeds writing outside the TMPDIR it was given."""
    for var in TEMP_VARIABLES:
        value = os.environ.get(var)
        if value:
            where = Path(value)
            break
    else:
        var, where = None, Path(tempfile.gettempdir())
    named = f"{var}={where}" if var else f"the temporary folder {where}"
    advice = f": set {var or 'TMPDIR'} to a writable folder with room"
    if not where.is_dir():
        raise RockisoError(f"{named} is not a folder{advice}")
    try:
        _probe(where, PROBE_BYTES)
    except OSError as exc:
        raise RockisoError(f"{named} cannot be written ({exc.strerror or exc}){advice}") from None
    return where
