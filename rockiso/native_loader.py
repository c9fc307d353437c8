"""The native loading layer of the Linux FMUs: compile ``fmu_src/native_*.c`` into an FMU.

pythonfmu's linux64 binary needs libpython already in the host's global scope, which only Python
hosts provide (``native_fmi2.c``'s head comment says everything the layer does, ``native_loader.h``
what each of its parts holds). :func:`install` turns a
freshly built pythonfmu FMU into one that any FMI host can load::

    binaries/linux64/<model>.so            the loader, compiled here with the system C compiler
    binaries/linux64/<model>.pythonfmu.so  pythonfmu's binary, renamed
    binaries/linux64/<model>.startlock.so  the lock that all rockiso FMUs of a process share while
                                           one of them starts Python (``native_start_lock.c``)
    binaries/linux64/<model>.python        the interpreter that built the FMU (``sys.executable``),
                                           the loader's second choice after ``$ROCKISO_PYTHON``

Without a C compiler the FMU keeps pythonfmu's plain binary (Python hosts only): :func:`install`
then returns False and :func:`warn_if_plain` (called by rockiso.build for every FMU it hands out,
built or cached) says so. Such a build is cached under its own key (:func:`variant`), so it is
replaced by a loader build as soon as a compiler is found. The Windows binary is never touched: its
DLL imports python3.dll, which Windows' loader resolves by itself.
"""
from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path
from xml.etree import ElementTree
import fmpy

from .errors import BuildError, RockisoWarning
from .paths import cache_root, package_folder
from .files import temp_folder

PLATFORM = "binaries/linux64"
#: FMI 3.0's name of the same platform folder (an FMI 3.0 build's loader is native_fmi3.c)
PLATFORM_FMI3 = "binaries/x86_64-linux"
COMPILERS = ("cc", "gcc", "clang")


class NoCompilerWarning(RockisoWarning):
    """No C compiler: an FMU was built with pythonfmu's plain binary (Python hosts only)."""


# The loader's parts in fmu_src/ (native_loader.h names what each holds); all of them, header
# included, are part of the FMU's content hash.
PARTS = ("native_loader.h", "native_inner.h", "native_fmi2.c", "native_forward.c", "native_fast.c",
         "native_instances.c", "native_python.c", "native_text.c", "native_state.c")
#: An FMI 3.0 build's: the same with native_fmi3.c for native_fmi2.c.
PARTS_FMI3 = tuple("native_fmi3.c" if p == "native_fmi2.c" else p for p in PARTS)


def sources(fmi: int = 2) -> tuple[Path, ...]:
    """The loader's C sources and header (:data:`PARTS`, or :data:`PARTS_FMI3` for ``fmi=3``)."""
    return tuple(package_folder("rockiso.fmu_src") / name for name in (PARTS_FMI3 if fmi == 3 else PARTS))


def step_sources(model_identifier: str) -> tuple[Path, ...]:
    """The C files of the FMU's own folder (``fmu_src/<model>/*.c``: its communication step
    compiled, which the slave finds in its binary, rockiso.fmu_src.compiled), compiled into its
    loader; part of its content hash."""
    return tuple(sorted((package_folder("rockiso.fmu_src") / model_identifier).glob("*.c")))


#: How the loader and the FMUs' compiled steps are compiled: no fused multiply-add (the compiled
#: steps round every operation as the Python steps do, to compare them bit for bit), hidden symbols
#: but the FMI functions and what the slave looks up.
CFLAGS = ("-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Wextra")


def step_library(model_identifier: str) -> Path | None:
    """The FMU's compiled step alone (:func:`step_sources`), compiled once per content into the
    cache (``<cache>/compiled-steps/``): what tests and benchmarks compare against the Python step
    without building an FMU. None without a C compiler or without such sources."""
    sources = step_sources(model_identifier)
    compiler = find_compiler()
    if not sources or compiler is None:
        return None
    h = hashlib.sha256(" ".join(CFLAGS).encode())
    for path in sources:
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    target = cache_root() / "compiled-steps" / f"{model_identifier}_{h.hexdigest()[:16]}.so"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    proc = subprocess.run([*compiler, *CFLAGS, "-o", str(tmp), *map(str, sources), "-lm"], capture_output=True,
                          text=True, env=dict(os.environ, TMPDIR=str(target.parent)))
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise BuildError(f"compiling the step of {model_identifier} failed ({' '.join(compiler)}):\n{proc.stderr.strip()}")
    os.replace(tmp, target)
    return target


def platform_folder(fmi: int = 2) -> str:
    return PLATFORM_FMI3 if fmi == 3 else PLATFORM


def lock_source() -> Path:
    """The start lock's C source (part of the FMU's content hash)."""
    return package_folder("rockiso.fmu_src") / "native_start_lock.c"


def find_compiler() -> list[str] | None:
    """The C compiler command: ``$CC`` if set (split like a shell word list, so ``ccache gcc`` and
    ``gcc -m64`` work) and its program is found, else the first of cc, gcc, clang on PATH; None
    if there is none (a ``$CC`` that is not found is not passed over for another compiler)."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        words = _words(cc)
        found = shutil.which(words[0])
        return [found, *words[1:]] if found else None
    for name in COMPILERS:
        found = shutil.which(name)
        if found:
            return [found]
    return None


def _words(cc: str) -> list[str]:
    try:
        return shlex.split(cc) or [cc]
    except ValueError:  # an unbalanced quote: take it as one name
        return [cc]


def _why_no_compiler() -> str:
    cc = os.environ.get("CC", "").strip()
    if cc:
        return f"CC={cc}: {_words(cc)[0]} is not an executable file or on PATH"
    return f"none of {', '.join(COMPILERS)} on PATH"


def variant() -> str:
    """What besides the sources decides the FMU's binaries: a loader or not, and the recorded
    interpreter (part of the cache key, not of the GUID)."""
    if sys.platform != "linux" or find_compiler() is None:
        return "plain"
    return f"loader python={sys.executable}"


def _include_dir() -> Path:
    return Path(fmpy.__file__).resolve().parent / "c-code"


def compile_loader(model_identifier: str, guid: str, out: Path, compiler: list[str], fmi: int = 2) -> None:
    """Compile the loader for one FMU into ``out`` (a shared library) with the command
    ``compiler`` (:func:`find_compiler`), the FMU's own compiled step (:func:`step_sources`) with it."""

    common = [*compiler, *CFLAGS]
    for cmd in ([*common, "-Wno-unused-parameter", "-Wno-format-truncation", f"-I{_include_dir()}",
                 f'-DROCKISO_MODEL_IDENTIFIER="{model_identifier}"', f'-DROCKISO_GUID="{guid}"',
                 *([f'-DROCKISO_PLATFORM_DIR="{PLATFORM_FMI3.rpartition("/")[2]}"',
                    '-DROCKISO_DEPLOY_TOOL="pythonfmu3"', "-DPY_MIN_MINOR=9"] if fmi == 3 else []),
                 "-o", str(out), *(str(p) for p in sources(fmi) if p.suffix == ".c"),
                 *map(str, step_sources(model_identifier)), "-ldl", "-lpthread", "-lm"],
                [*common, "-o", str(lock_path(out)), str(lock_source()), "-lpthread"]):
        # the compiler's own temporary files beside ``out`` (a locked rockiso folder): a build
        # stopped by a signal kills the compiler, and they go with the folder
        proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, TMPDIR=str(out.parent)))
        if proc.returncode != 0:
            raise BuildError(f"compiling the native loader of {model_identifier} failed "
                             f"({' '.join(compiler)}):\n{proc.stderr.strip()}")


def lock_path(loader: Path) -> Path:
    """Where :func:`compile_loader` puts the start lock beside the loader ``<model>.so``."""
    return loader.with_name(f"{loader.stem}.startlock.so")


def install(fmu: Path, model_identifier: str, fmi: int = 2) -> bool:
    """Put the loader into the pythonfmu FMU ``fmu`` (rewritten in place; ``fmi=3``: the pythonfmu3
    FMU, binaries/x86_64-linux); False, leaving the FMU as it is, when no C compiler is found."""
    compiler = find_compiler()
    if compiler is None:
        return False
    platform = platform_folder(fmi)
    binary = f"{platform}/{model_identifier}.so"
    with zipfile.ZipFile(fmu) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
        entries = [(info, z.read(info)) for info in z.infolist()]

    with temp_folder("rockiso_loader_") as tmp:  # locked: a killed build's goes at the next build
        loader = Path(tmp) / f"{model_identifier}.so"
        token = root.get("instantiationToken") if fmi == 3 else root.get("guid")
        compile_loader(model_identifier, token, loader, compiler, fmi)
        rewritten = Path(tmp) / "out.fmu"
        with zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as out:
            for info, data in entries:
                if info.filename == binary:
                    for name, content in ((binary, loader.read_bytes()),
                                          (f"{platform}/{model_identifier}.startlock.so",
                                           lock_path(loader).read_bytes()),
                                          (f"{platform}/{model_identifier}.pythonfmu.so", data)):
                        copy = zipfile.ZipInfo(name, info.date_time)
                        copy.external_attr, copy.compress_type = info.external_attr, info.compress_type
                        out.writestr(copy, content)
                    copy = zipfile.ZipInfo(f"{platform}/{model_identifier}.python", info.date_time)
                    copy.compress_type = info.compress_type
                    out.writestr(copy, sys.executable + "\n")
                else:
                    out.writestr(info, data)
        shutil.copyfile(rewritten, fmu)
    return True


def has_loader(fmu: Path) -> bool:
    """Whether an FMU file (or unpacked folder) carries the loader on Linux
    (``binaries/linux64/<model>.pythonfmu.so`` beside ``<model>.so``). Only then may its resource
    URI hold any percent-escape: pythonfmu's own binary decodes ``%20`` alone and crashes on the
    rest (rockiso.fmu_src.pythonfmu_compat). Built without a C compiler, an FMU lacks it."""
    path = Path(fmu)
    if path.is_dir():
        return any(any((path / p).glob("*.pythonfmu.so")) for p in (PLATFORM, PLATFORM_FMI3))
    with zipfile.ZipFile(path) as z:
        return any(n.startswith((f"{PLATFORM}/", f"{PLATFORM_FMI3}/")) and n.endswith(".pythonfmu.so")
                   for n in z.namelist())


def warn_if_plain(fmu: Path, model_identifier: str) -> None:
    """On Linux, a :class:`NoCompilerWarning` when ``fmu`` has pythonfmu's plain binary."""
    if sys.platform == "linux" and not has_loader(fmu):
        warnings.warn(f"no C compiler found ({_why_no_compiler()}): {model_identifier}.fmu has "
                      f"pythonfmu's plain linux64 binary, which only Python hosts (fmpy, libcosimpy) "
                      f"can load; install gcc (or fix CC) and build again to get the native loader",
                      NoCompilerWarning, stacklevel=3)
