"""The files a scenario names, and the zip archives (``.ssp``, ``.fmu``) it is made of, handled so that
nothing a scenario says can reach outside it.

Rules (docs/scenario-files.md):

- A ``source`` in a scenario (``<ssd:Component source=...>``, ``<ssd:ParameterBinding source=...>``)
  is a relative path with ``/`` separators, resolved against the scenario's folder, never against
  the working directory. Absolute paths, URIs (``file:``, ``C:``), backslashes and NUL are refused.
- Inside an ``.ssp`` every source must also stay inside the archive: ``..`` that climbs out of it is
  refused. A folder scenario may name files beside it (``../shared/isolator.ssv``: a parameter file
  shared by several scenarios); an export copies them in under safe names (:func:`is_safe_member_name`).
- An archive is checked member by member before anything is unpacked: no absolute names, no ``..``,
  no backslashes, no symbolic links, no name given twice (ignoring case: it would overwrite on
  Windows and macOS), no file that is also a folder, no encryption, a known compression method, at
  most :data:`MAX_MEMBERS` members, and the declared unpacked size within the limit
  (:func:`max_unpacked_bytes`: ``$ROCKISO_SSP_MAX_UNPACKED``, default 256 MiB). Unpacking then counts
  the bytes it really writes and stops at the limit, whatever the archive declared.

Python's zipfile sanitises names in ``extractall`` by dropping ``..`` and leading ``/`` silently;
rockiso refuses them instead (an archive that names a file outside itself is broken or hostile, and
other tools, such as libcosim, do unpack such names outside their folder).
"""
from __future__ import annotations

import os
import posixpath
import re
import stat
import zipfile
from pathlib import Path
from fmpy import platform, platform_tuple, sharedLibraryExtension

from ..errors import RockisoError

__all__ = ["MAX_UNPACKED_ENV", "DEFAULT_MAX_UNPACKED", "MAX_MEMBERS", "max_unpacked_bytes",
           "reference_problem", "resolve_source", "check_archive", "check_fmu_archive", "extract_archive",
           "is_safe_member_name", "safe_file_name", "is_safe_file_name", "format_bytes"]

#: The environment variable that overrides the unpacked-size limit, e.g. ``2G``, ``500M``, ``1048576``.
MAX_UNPACKED_ENV = "ROCKISO_SSP_MAX_UNPACKED"
#: The default limit on the bytes an archive may unpack to: about 100x rockiso's own exports (2.5 MB).
DEFAULT_MAX_UNPACKED = 256 * 2**20
#: At most this many members in one archive (an archive of many empty files exhausts inodes).
MAX_MEMBERS = 10_000

_UNITS = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}
_COMPRESSIONS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED, zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA)
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")  # file:, http:, and Windows drives (C:)
_SAFE_PART = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


def format_bytes(n: int) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"


def max_unpacked_bytes() -> int:
    """The limit on the bytes one archive may unpack to: ``$ROCKISO_SSP_MAX_UNPACKED`` (a whole number
    of bytes, or with a suffix k, M, G, T for powers of 1024, e.g. ``1G``), else 256 MiB."""
    text = os.environ.get(MAX_UNPACKED_ENV, "").strip()
    if not text:
        return DEFAULT_MAX_UNPACKED
    m = re.fullmatch(r"([0-9]+)[ \t]*([kKmMgGtT]?)(i?[bB])?", text, re.ASCII)
    if not m or int(m.group(1)) < 1:
        raise RockisoError(f"{MAX_UNPACKED_ENV}={text!r} is invalid: valid is a positive number of bytes, "
                           f"optionally with a suffix k, M, G or T (e.g. 1G)")
    return int(m.group(1)) * _UNITS[m.group(2).lower()]


def _name_problem(name: str) -> str | None:
    """Why ``name`` (a path with ``/`` separators) is not a plain relative name, or None."""
    if not name:
        return "is empty"
    if "\0" in name or any(ord(c) < 32 for c in name):
        return "holds a control character"
    if "\\" in name:
        return "holds a backslash (use / between folders)"
    if name.startswith("/"):
        return "is an absolute path (name files relative to the scenario, e.g. resources/x.ssv)"
    if _SCHEME.match(name):
        return "is a URI or a drive (only relative paths are supported, e.g. resources/x.ssv)"
    return None


def reference_problem(source: str, confined: bool) -> str | None:
    """Why a scenario's ``source`` cannot be used, or None. ``confined``: it must stay inside the
    scenario (an .ssp); otherwise ``..`` may name files beside the scenario folder."""
    why = _name_problem(source)
    if why:
        return why
    if confined:
        norm = posixpath.normpath(source)
        if norm == ".." or norm.startswith("../"):
            return "climbs out of the archive (..): an .ssp's files must be inside it"
    return None


def resolve_source(root: Path, source: str, confined: bool) -> Path:
    """The file ``source`` names, relative to the scenario folder ``root``; raises ValueError with the
    reason if it is not a usable reference (see :func:`reference_problem`). With ``confined``, the
    resolved path (after any symbolic link in ``root``) must also lie inside ``root``."""
    why = reference_problem(source, confined)
    if why:
        raise ValueError(why)
    path = root / posixpath.normpath(source)
    if confined:
        real, top = os.path.realpath(path), os.path.realpath(root)
        if os.path.commonpath([real, top]) != top:
            raise ValueError("leads out of the archive")
    return path


def safe_file_name(text: str, default: str = "scenario") -> str:
    """``text`` as one portable file or folder name: letters, digits, ``_ . -`` (others become ``_``),
    never ``.`` or ``..`` or a hidden name. For names taken from a scenario (its ``name=``, a
    component's name) that become file names."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("._") or default


def is_safe_file_name(text: str) -> bool:
    """Whether ``text`` is one portable file name as it is (what :func:`safe_file_name` leaves
    unchanged): for names that must be kept as given (a file another tool looks up by that name),
    which are refused when they are not."""
    return isinstance(text, str) and bool(text) and safe_file_name(text, "") == text


def is_safe_member_name(name: str) -> bool:
    """Whether ``name`` is a normalised relative member name made of portable parts (what rockiso
    writes into archives)."""
    parts = name.split("/")
    return (posixpath.normpath(name) == name and all(_SAFE_PART.match(p) for p in parts)
            and ".." not in parts)


def _is_symlink(info: zipfile.ZipInfo) -> bool:
    return stat.S_ISLNK(info.external_attr >> 16)


def check_archive(path: Path, z: zipfile.ZipFile, limit: int | None = None) -> list[zipfile.ZipInfo]:
    """Check every member of the open archive ``z`` (see the module docstring) before anything is
    unpacked; return the members. ``path`` is what messages name."""
    limit = max_unpacked_bytes() if limit is None else limit
    infos = z.infolist()
    if len(infos) > MAX_MEMBERS:
        raise RockisoError(f"{path}: {len(infos)} members, more than the {MAX_MEMBERS} an archive may have")
    seen: dict[str, str] = {}
    files, folders = set(), set()
    total = 0
    for info in infos:
        name = info.filename
        why = _name_problem(name)
        norm = posixpath.normpath(name.rstrip("/")) if not why else ""
        if not why and (norm == ".." or norm.startswith("../") or "/../" in f"/{name}/"):
            why = "climbs out of the archive (..)"
        if not why and _is_symlink(info):
            why = "is a symbolic link (an archive's files must be plain files inside it)"
        if not why and info.flag_bits & 0x1:
            why = "is encrypted"
        if not why and info.compress_type not in _COMPRESSIONS:
            why = f"uses compression method {info.compress_type}, which rockiso cannot unpack"
        if why:
            raise RockisoError(f"{path}: member {name!r} {why}")
        key = norm.lower()
        if key in seen:
            raise RockisoError(f"{path}: member {name!r} is given twice (as {seen[key]!r}; names that "
                               f"differ in case only count as the same)")
        seen[key] = name
        if info.is_dir():
            folders.add(key)
        else:
            files.add(key)
            total += info.file_size
        parts = key.split("/")
        folders.update("/".join(parts[:i]) for i in range(1, len(parts)))
    clash = sorted(files & folders)
    if clash:
        raise RockisoError(f"{path}: member {seen[clash[0]]!r} is both a file and a folder")
    if total > limit:
        raise RockisoError(f"{path}: unpacks to {format_bytes(total)}, more than the limit of "
                           f"{format_bytes(limit)} (set {MAX_UNPACKED_ENV}, e.g. {MAX_UNPACKED_ENV}=2G, to "
                           f"allow more)")
    return infos


def check_fmu_archive(fmu: str | os.PathLike, limit: int | None = None) -> None:
    """Check an FMU's members as :func:`check_archive` does (the engines unpack FMUs themselves:
    fmpy with zipfile, libcosim with its own unzip). A file that is not a zip archive is left to the
    FMU readers, which say so."""
    fmu = Path(fmu)
    try:
        with zipfile.ZipFile(fmu) as z:
            check_archive(fmu, z, limit)
            names = z.namelist()
    except (zipfile.BadZipFile, OSError):
        return
    check_fmu_binary(fmu, names)


def _platforms() -> tuple[tuple[str, ...], str]:
    """This machine's platform folders under binaries/ (FMI 2's ``linux64``, FMI 3's ``x86_64-linux``)
    and its shared-library suffix, as fmpy loads them."""
    return (platform, platform_tuple), sharedLibraryExtension


def check_fmu_binary(fmu: Path, names: list[str]) -> None:
    """Refuse, before an engine tries to load it, an FMU archive without a shared library for this
    platform (fmpy would fail with a traceback, libcosim with 'Error loading dynamic library')."""
    folders, ext = _platforms()
    if any(posixpath.dirname(n).removeprefix("binaries/") in folders and n.endswith(ext)
           for n in names if n.startswith("binaries/")):
        return
    has = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]})
    raise RockisoError(f"{fmu}: the FMU has no binary for this platform (binaries/{folders[0]}/*{ext}); it has "
                       + (f"binaries for {', '.join(has)}" if has else "no binaries at all"))


def extract_archive(path: str | os.PathLike, dest: str | os.PathLike, limit: int | None = None) -> None:
    """Unpack the zip archive ``path`` into the folder ``dest`` after :func:`check_archive`, counting
    the bytes written: past ``limit`` (default :func:`max_unpacked_bytes`) it stops with an error,
    whatever sizes the archive declared. Raises RockisoError naming the archive and the member."""
    path, dest = Path(path), Path(dest)
    limit = max_unpacked_bytes() if limit is None else limit
    written = 0
    try:
        with zipfile.ZipFile(path) as z:
            for info in check_archive(path, z, limit):
                target = dest / posixpath.normpath(info.filename.rstrip("/"))
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with z.open(info) as src, open(target, "xb") as dst:
                    # copied by hand (not shutil.copyfileobj) to count the real bytes as they come
                    while True:
                        chunk = src.read(1 << 20)
                        if not chunk:
                            break
                        written += len(chunk)
                        if written > limit:
                            raise RockisoError(
                                f"{path}: member {info.filename!r} unpacks to more than it declared: "
                                f"stopped at the limit of {format_bytes(limit)} (set {MAX_UNPACKED_ENV} "
                                f"to allow more)")
                        dst.write(chunk)
    except zipfile.BadZipFile as exc:
        kind = ".ssp (zip)" if path.suffix == ".ssp" else "zip"
        raise RockisoError(f"{path}: not a valid {kind} archive: {exc}") from None
    except (EOFError, NotImplementedError, RuntimeError, ValueError) as exc:
        raise RockisoError(f"{path}: cannot unpack: {exc}") from None
    except FileExistsError as exc:  # pragma: no cover - check_archive refuses duplicates first
        raise RockisoError(f"{path}: member {exc.filename} is given twice") from None
    except OSError as exc:
        raise RockisoError(f"{path}: cannot unpack into {dest}: {exc.strerror or exc}") from None

