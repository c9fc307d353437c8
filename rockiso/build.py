"""Build the project's FMUs with pythonfmu, cached by the content of their sources.

Every folder ``fmu_src/<ModelIdentifier>/`` holding one slave file ``rockiso_*.py`` becomes
``<ModelIdentifier>.fmu``. pythonfmu runs all FMUs of a process in one interpreter with one shared
``sys.modules``, so nothing bundled may carry a generic or version-blind name. The builder therefore
stages, for a content hash ``H`` of everything that goes in (slave, base slave, the ``models/`` modules
the slave needs, requirements, readme, pythonfmu version, this builder)::

    resources/<slave>_<H12>.py          the slave, its rockiso.models / rockiso.fmu_src imports
                                        rewritten to rockiso_<H12>.models / rockiso_<H12>.fmu_src
    resources/rockiso_<H12>/            __init__.py (BUILD_HASH), models/..., fmu_src/*.py (the base)
    resources/requirements.txt          for ``pythonfmu deploy``
    resources/rockiso_guid.txt          "<model> <GUID>": the native loader refuses resources that
                                        are not its own FMU's
    resources/<name>                    data files the FMU reads (``data=`` of :func:`build_fmu`, e.g.
                                        a scenario's roll RAO table): in the hash too, so a build
                                        with other data is another cached FMU
    documentation/readme.md
    binaries/linux64/<model>.so         rockiso's native loader, with pythonfmu's binary and the
                                        start lock beside it (:mod:`rockiso.native_loader`; without
                                        a C compiler, pythonfmu's binary as it is)

Two FMUs, or two versions of one FMU, then never share a module unless their content is identical.
The FMU is built in a child process (pythonfmu's builder imports the slave and edits ``sys.path``),
stored in the cache (``fmu/`` in ``$ROCKISO_CACHE``, see rockiso.paths) and copied atomically into
the output folder. The GUID is derived from ``H``, so equal sources give equal modelDescriptions
apart from ``generationDateAndTime``.
"""
from __future__ import annotations

import ast
import fnmatch
import functools
import hashlib
import os
import re
import subprocess
import sys
from importlib.metadata import version as distribution_version
from pathlib import Path
from fmpy import read_model_description
from xml.etree import ElementTree
import zipfile

from . import memo, native_loader, terminals
from .errors import BuildError, RockisoError
from .files import atomic_copy, temp_folder
from .memo import FileMemo
from .paths import fmu_build_cache, package_folder, scenario_fmu_dir
from .scenario.writer import data_files
from .fmu_src.model_description import guid

__all__ = ["build_all", "build_fmu", "built_fmus", "pack_data_files", "check_build_target", "fmu_names", "is_cached", "content_hash", "fmu_src_dir", "models_dir", "slave_file", "BuildError"]

BUILDER_VERSION = "1"
SLAVE_PATTERN = "rockiso_*.py"
DEFAULT_REQUIREMENTS = "numpy\nscipy\n"
BUILD_OPTIONS = dict(canGetAndSetFMUstate=True, canSerializeFMUstate=True)
#: The FMI versions ``build_fmu(fmi=...)`` builds: 2 (pythonfmu 0.7.0, the default) and 3 (pythonfmu3).
FMI_VERSIONS = (2, 3)
#: pythonfmu3's names of the same flags; canHandleVariableCommunicationStepSize given explicitly
#: (pythonfmu3 0.3.4 writes it from the value of an unrelated option otherwise)
BUILD_OPTIONS_FMI3 = dict(canGetAndSetFMUState=True, canSerializeFMUState=True,
                          canHandleVariableCommunicationStepSize=True)
#: FMI 3.0: pythonfmu3 finds the slave class by a regular expression over its file, which must name
#: Fmi3Slave in the class line; the staged slave's class derives from base.Fmi3Slave (= RockisoSlave)
_CLASS_LINE_RE = re.compile(r"^class (\w+)\(_base\.RockisoSlave\):", re.M)

_PACKAGE_ROOT = Path(__file__).resolve().parent
_IMPORT_RE = re.compile(r"\brockiso\.(models|fmu_src)\b")
#: The largest data file packed (the FMU reads it into memory; SeaWave's RAO tables stop at 16 MiB too).
MAX_DATA_BYTES = 16 * 2 ** 20
#: A data file's name inside resources/: a plain file name of a data kind (it must not shadow the
#: slave, the bundled package or requirements.txt).
_DATA_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}\.(csv|nc|txt|json)")
#: The files of resources/ a data file must not replace: ours (the requirements, the owner file the
#: native loader checks) and pythonfmu's (the slave module's name).
RESERVED_DATA_NAMES = frozenset({"requirements.txt", "rockiso_guid.txt", "slavemodule.txt"})


@functools.lru_cache(maxsize=None)
def fmu_src_dir() -> Path:
    return package_folder("rockiso.fmu_src")  # -> fmu_src/


@functools.lru_cache(maxsize=None)
def models_dir() -> Path:
    return package_folder("rockiso.models")  # -> models/


_FMU_NAMES: dict = {}


def fmu_names() -> list[str]:
    """Model identifiers of all FMU folders under ``fmu_src/`` (sorted): those holding a slave file.

    Asked twice by every run's binding. The folders' listings are read again only when a folder's
    mtime changes (it changes when an entry is added, removed or renamed in it): one scandir and a
    stat per folder instead of pathlib's glob of each (0.5 of a reusing run's 5 ms)."""
    root = fmu_src_dir()
    with os.scandir(root) as entries:
        folders = sorted((e.name, e.path) for e in entries if e.is_dir())
    key = (str(root),) + tuple((name, os.stat(path).st_mtime_ns) for name, path in folders)
    names = _FMU_NAMES.get(key)
    if names is None:
        names = [name for name, path in folders
                 if any(fnmatch.fnmatchcase(f, SLAVE_PATTERN) for f in os.listdir(path))]
        _FMU_NAMES.clear()
        _FMU_NAMES[key] = names
    return list(names)


def slave_file(folder: Path) -> Path:
    slaves = sorted(folder.glob(SLAVE_PATTERN))
    if len(slaves) != 1:
        raise BuildError(f"{folder}: expected exactly one slave file {SLAVE_PATTERN}, "
                         f"found {[s.name for s in slaves]}")
    return slaves[0]


class _SourceFile:
    """One source file's bytes and digest, and its syntax tree when asked for."""

    __slots__ = ("data", "digest", "_tree", "_path")

    def __init__(self, path: Path):
        self._path = path
        self.data = path.read_bytes()
        self.digest = hashlib.sha256(self.data).digest()
        self._tree = None

    def tree(self) -> ast.AST:
        if self._tree is None:
            self._tree = ast.parse(self.data.decode(), str(self._path))
        return self._tree


# Every run asks whether the cached builds are current, which used to re-read and re-parse (ast)
# every source on every call (about 60 ms a run): each file is now read once per process while it
# stays the same (rockiso.memo), and its import analysis is kept per content.
_source = FileMemo(_SourceFile)
_has_loader = FileMemo(native_loader.has_loader)
_ANALYSED: dict[tuple, object] = {}  # (what, path, digest) -> import analysis of that content


def _analysed(what: str, path: Path, fn):
    """``fn(tree)`` for the current content of ``path``, computed once per content."""
    src = _source(path)
    key = (what, path, src.digest)
    if key not in _ANALYSED:
        _ANALYSED[key] = fn(src.tree())
    return _ANALYSED[key]


def _relative_imports(path: Path) -> tuple[set[str], set[str]]:
    """Modules a file of ``models/`` or ``fmu_src/`` imports relatively: (siblings, models).

    Siblings are named by ``from .x import`` / ``from . import x``; models/ modules by
    ``from ..models.x import`` (from fmu_src/) or ``from .x import`` (inside models/ itself, where
    they are siblings).
    """
    siblings, models = _analysed("relative", path, _relative_imports_of)
    return set(siblings), set(models)


def _relative_imports_of(tree: ast.AST) -> tuple[frozenset[str], frozenset[str]]:
    siblings, models = set(), set()
    for node in ast.walk(tree):
        if not (isinstance(node, ast.ImportFrom) and node.level):
            continue
        module = node.module or ""
        if node.level == 1:
            if module:
                siblings.add(module.split(".")[0])
            else:
                siblings.update(a.name for a in node.names)
        elif node.level == 2 and module.split(".")[0] == "models":
            rest = module[len("models"):].lstrip(".")
            if rest:
                models.add(rest.split(".")[0])
            else:
                models.update(a.name for a in node.names)
    return frozenset(siblings), frozenset(models)


def _closure(names: set[str], folder: Path) -> tuple[list[str], set[str]]:
    """The given modules of ``folder`` plus everything they import relatively, ``__init__``
    included; and the models/ modules they import from outside (for fmu_src/)."""
    todo, done, models = set(names) | {"__init__"}, set(), set()
    while todo:
        name = todo.pop()
        path = folder / f"{name}.py"
        if not path.is_file():
            continue  # a name imported from a module, not a module
        done.add(name)
        siblings, from_models = _relative_imports(path)
        todo |= siblings - done
        models |= from_models
    return sorted(done), models


def _slave_imports(path: Path) -> tuple[set[str], bool, set[str]]:
    """models/ modules the slave imports, whether it uses the base slave, and the fmu_src/ modules
    it imports. Rejects other rockiso imports."""
    result = _analysed("slave", path, lambda tree: _slave_imports_of(tree, path))
    if isinstance(result, BuildError):
        raise result
    models, uses_base, fmu_src = result
    return set(models), uses_base, set(fmu_src)


def _slave_imports_of(tree: ast.AST, path: Path):
    models, uses_base, fmu_src = set(), False, set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] != "rockiso" or len(parts) == 1 and isinstance(node, ast.ImportFrom):
                continue
            if len(parts) < 2 or parts[1] not in ("models", "fmu_src"):
                return BuildError(f"{path}: imports {name!r}; an FMU may only import rockiso.models "
                                  f"and rockiso.fmu_src (they are bundled), not the rest of rockiso")
            if parts[1] == "fmu_src":
                uses_base = True
                if len(parts) > 2:
                    fmu_src.add(parts[2])
            elif len(parts) > 2:
                models.add(parts[2])
    return frozenset(models), uses_base, frozenset(fmu_src)


def _data_files(data) -> dict[str, Path]:
    """``{"data/<name>": path}`` of the data files for resources/, names checked."""
    out = {}
    for name, path in sorted((data or {}).items()):
        if not _DATA_NAME_RE.fullmatch(name) or name.lower() in RESERVED_DATA_NAMES:
            raise BuildError(f"data file name {name!r}: valid is a plain file name (letters, digits, "
                             f"_ . -) ending .csv, .nc, .txt or .json, other than "
                             f"{', '.join(sorted(RESERVED_DATA_NAMES))} (the FMU's own files)")
        path = Path(path)
        if not path.is_file():
            raise BuildError(f"data file {name!r}: {path} is not a file")
        size = path.stat().st_size
        if size > MAX_DATA_BYTES:
            raise BuildError(f"data file {name!r}: {path} is {size / 2 ** 20:.1f} MiB; a data file packed "
                             f"into an FMU may be at most {MAX_DATA_BYTES // 2 ** 20} MiB")
        out[f"data/{name}"] = path
    return out


def _sources(model_identifier: str, data=None) -> tuple[Path, dict[str, bytes]]:
    """The slave file and every staged file (relative path -> bytes, before renaming) of one FMU."""
    slave, files = _source_files(model_identifier)
    files.update(_data_files(data))
    data = {name: _source(path).data for name, path in files.items()}
    data.setdefault("requirements.txt", DEFAULT_REQUIREMENTS.encode())
    return slave, data


def _source_files(model_identifier: str) -> tuple[Path, dict[str, Path]]:
    """The slave file and the path of every staged file but a default requirements.txt."""
    folder = fmu_src_dir() / model_identifier
    if not folder.is_dir():
        raise BuildError(f"unknown FMU {model_identifier!r}: no folder {folder} "
                         f"(known: {', '.join(fmu_names()) or 'none'})")
    slave = slave_file(folder)
    model_names, uses_base, fmu_src_names = _slave_imports(slave)
    files: dict[str, Path] = {}
    if uses_base:
        fmu_src_modules, from_models = _closure({"base"} | fmu_src_names, fmu_src_dir())
        model_names |= from_models
        files.update({f"fmu_src/{n}.py": fmu_src_dir() / f"{n}.py" for n in fmu_src_modules})
    files.update({f"models/{n}.py": models_dir() / f"{n}.py"
                  for n in _closure(model_names, models_dir())[0]})
    files["slave"] = slave
    for name in ("requirements.txt", "readme.md"):
        if (folder / name).is_file():
            files[name] = folder / name
    for path in native_loader.step_sources(model_identifier):  # hashed; compiled, not staged
        files[f"native/{path.name}"] = path
    return slave, files


def _check_fmi(fmi: int) -> int:
    if fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi!r}: valid are {', '.join(map(str, FMI_VERSIONS))}")
    return fmi


def content_hash(model_identifier: str, data=None, fmi: int = 2) -> str:
    """sha256 over everything that determines the FMU (see the module docstring), ``data`` files
    (name in resources/ -> path) included.

    Cheap when nothing changed: the hash is kept per process with the signatures (rockiso.memo) of
    every file it was computed from and of the folders they were found in (a file added or removed
    changes its folder's), so a warm call makes one ``os.stat`` per file and nothing else."""
    key = (model_identifier, str(fmu_src_dir()), str(models_dir()),
           tuple(sorted((n, str(p)) for n, p in (data or {}).items())), _check_fmi(fmi))
    cached = _HASHES.get(key)
    if cached is not None and memo.signatures(cached[0]) == cached[1]:
        return cached[2]
    digest, paths = _content_hash(model_identifier, data, fmi)
    signatures = memo.signatures(paths)
    if memo.all_trusted(signatures):
        _HASHES[key] = (paths, signatures, digest)
    return digest


_HASHES: dict[tuple, tuple[tuple[str, ...], tuple, str]] = {}


def _content_hash(model_identifier: str, data=None, fmi: int = 2) -> tuple[str, tuple[str, ...]]:
    """The hash and the paths of every file and folder it depends on."""
    _, files = _source_files(model_identifier)
    files.update(_data_files(data))
    folders = {str(fmu_src_dir()), str(fmu_src_dir() / model_identifier), str(models_dir())}
    digests = {name: _source(path).digest for name, path in files.items()}
    digests.setdefault("requirements.txt", hashlib.sha256(DEFAULT_REQUIREMENTS.encode()).digest())
    h = hashlib.sha256()
    for key in (f"builder {BUILDER_VERSION}", f"pythonfmu {_pythonfmu_version()}",
                f"model {model_identifier}"):
        h.update(key.encode() + b"\0")
    if fmi == 3:  # (FMI 2.0 hashes stay what they were)
        h.update(f"fmi 3 pythonfmu3 {_pythonfmu3_version()}".encode() + b"\0")
    parts = (Path(__file__), Path(native_loader.__file__), *native_loader.sources(fmi),
             native_loader.lock_source())
    if fmi == 3:  # what an FMI 3.0 build writes besides (its terminals)
        parts += (_PACKAGE_ROOT / "terminals.py",)
    for part in parts:
        h.update(_source(part).data)
    for name in sorted(digests):
        h.update(name.encode() + b"\0" + digests[name])
    paths = tuple(sorted({str(p) for p in (*files.values(), *parts)} | folders))
    return h.hexdigest(), paths


@functools.lru_cache(maxsize=None)
def _pythonfmu3_version() -> str:
    try:
        return distribution_version("pythonfmu3")
    except Exception:
        raise BuildError("FMI 3.0 builds need pythonfmu3 (pip install pythonfmu3==0.3.4)") from None


@functools.lru_cache(maxsize=None)
def _pythonfmu_version() -> str:
    return distribution_version("pythonfmu")  # reads the installed metadata: once per process


def _stage(model_identifier: str, digest: str, stage: Path, data=None,
           fmi: int = 2) -> tuple[Path, list[Path], Path]:
    slave, files = _sources(model_identifier, data)
    tag = digest[:12]
    package = stage / f"rockiso_{tag}"
    package.mkdir()
    (package / "__init__.py").write_text(
        f'"""rockiso bundle of FMU {model_identifier}, build {digest}."""\n'
        f"BUILD_HASH = {digest!r}\nMODEL_IDENTIFIER = {model_identifier!r}\n"
        + ("FMI_VERSION = 3\n" if fmi == 3 else ""))  # read by fmu_src/fmi_layer.py
    for rel, data in files.items():
        if rel.startswith(("models/", "fmu_src/")):
            target = package / rel
            target.parent.mkdir(exist_ok=True)
            target.write_bytes(data)
    source = _IMPORT_RE.sub(rf"rockiso_{tag}.\1", files["slave"].decode())
    if fmi == 3:
        source, found = _CLASS_LINE_RE.subn(r"class \1(_base.Fmi3Slave):", source)
        if found != 1:
            raise BuildError(f"{slave}: an FMI 3.0 build needs the slave's class line to read "
                             f"'class {model_identifier}(_base.RockisoSlave):'")
    script = stage / f"{slave.stem}_{tag}.py"
    script.write_text(source)
    requirements = stage / "requirements.txt"
    requirements.write_bytes(files["requirements.txt"])
    # whose resources these are: the native loader refuses another FMU's (fmu_src/native_loader.c)
    owner = stage / "rockiso_guid.txt"

    owner.write_text(f"{model_identifier} {guid(model_identifier, digest)}\n")
    extra = []
    for rel, content in files.items():
        if rel.startswith("data/"):  # pythonfmu copies each project file into resources/
            extra.append(stage / rel[len("data/"):])
            extra[-1].write_bytes(content)
    doc = stage / "documentation"
    doc.mkdir()
    if "readme.md" in files:
        (doc / "readme.md").write_bytes(files["readme.md"])
    return script, [package, requirements, owner, *extra], doc


# The build child. An OSError (shutil.Error included: copytree gathers its members' errors into
# one) is the machine's, not pythonfmu's: it says so on its last stderr line for _child_failure.
_CHILD = """
import os, re, sys
from {package}.builder import FmuBuilder
script, dest, doc, *project = sys.argv[1:]
try:
    FmuBuilder.build_FMU(script, dest=dest, project_files=project, documentation_folder=doc, **{opts})
except OSError as exc:
    text = exc.strerror or (os.strerror(exc.errno) if exc.errno else None)
    if text is None:
        m = re.search(r"\\[Errno (\\d+)\\]", str(exc))
        text = os.strerror(int(m.group(1))) if m else str(exc).splitlines()[0][:300]
    sys.stderr.write("\\nrockiso-build-oserror: " + text + "\\n")
    sys.exit(3)
"""


def _child_failure(model_identifier: str, stderr: str, tmp_root: Path) -> BuildError:
    """The build child's failure: one line when it is the machine's (a full or unwritable
    temporary folder: the child's OSError, see _CHILD), else pythonfmu's whole report, which is a
    defect to look into."""
    last = stderr.strip().splitlines()[-1] if stderr.strip() else ""
    if last.startswith("rockiso-build-oserror: "):
        return BuildError(f"building {model_identifier} in the temporary folder {tmp_root} failed: "
                          f"{last.split(': ', 1)[1]}; free space there or set TMPDIR to a writable "
                          f"folder with space")
    return BuildError(f"pythonfmu failed to build {model_identifier}:\n{stderr.strip()}")


def _build_uncached(model_identifier: str, digest: str, target: Path, data=None, fmi: int = 2) -> None:
    # locked: a killed build's folder goes at the next build of the model
    with temp_folder(f"rockiso_build_{model_identifier}_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        script, project, doc = _stage(model_identifier, digest, stage, data, fmi)
        out = Path(tmp) / f"{model_identifier}.fmu"
        child = _CHILD.format(package="pythonfmu3", opts=BUILD_OPTIONS_FMI3) if fmi == 3 else \
            _CHILD.format(package="pythonfmu", opts=BUILD_OPTIONS)
        # pythonfmu3's dest is the folder of <model>.fmu; pythonfmu's the file itself
        cmd = [sys.executable, "-c", child, str(script), str(out.parent if fmi == 3 else out),
               str(doc), *map(str, project)]
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", TMPDIR=str(tmp))  # its temporaries in ours
        proc = subprocess.run(cmd, cwd=stage, capture_output=True, text=True, env=env)
        if proc.returncode != 0 or not out.is_file():
            raise _child_failure(model_identifier, proc.stderr, Path(tmp).parent)
        _check_identifier(out, model_identifier)
        native_loader.install(out, model_identifier, fmi)  # native_fmi2.c or native_fmi3.c
        if fmi == 3:
            _add_terminals(out)
        atomic_copy(out, target)


def _add_terminals(fmu: Path) -> None:
    """FMI 3.0: the FMU's rocking-motion terminals (rockiso.terminals), when it has any."""
    md = read_model_description(str(fmu), validate=False)
    if terminals.motion_terminals(md):
        with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
            z.writestr(terminals.PATH, terminals.terminals_bytes(md))


def _check_identifier(fmu: Path, model_identifier: str) -> None:
    with zipfile.ZipFile(fmu) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    found = root.find("CoSimulation").get("modelIdentifier")
    if found != model_identifier:
        raise BuildError(f"fmu_src/{model_identifier}: the slave class is named {found!r}; "
                         f"it must be named after its folder, {model_identifier!r}")


def build_fmu(model_identifier: str, out_dir: str | os.PathLike, force: bool = False,
              data=None, fmi: int = 2) -> Path:
    """Build ``fmu_src/<model_identifier>/`` into ``out_dir/<model_identifier>.fmu`` and return its path.

    ``data`` (name -> file) are data files packed into the FMU's resources/ under that name (plain
    file names ending .csv, .nc, .txt, .json). The build is reused from the cache when its content
    hash matches, unless ``force``. ``fmi=3`` builds the FMI 3.0 variant from the same sources
    (pythonfmu3; see fmu_src/fmi_layer.py), cached apart from the FMI 2.0 one.
    """
    digest = content_hash(model_identifier, data, fmi)
    cached = _cached_path(model_identifier, digest, fmi)
    if force or not cached.is_file():
        _build_uncached(model_identifier, digest, cached, data, fmi)
    target = Path(out_dir) / f"{model_identifier}.fmu"
    if force or not _same_file_stats(cached, target):
        check_build_target(target)
        atomic_copy(cached, target, keep_mtime=True)
    if not _has_loader(target):  # built or cached: the user must know (looked at once per file)
        native_loader.warn_if_plain(target, model_identifier)
    return target


def check_build_target(target: str | os.PathLike) -> Path:
    """``target`` if a build may be written there: nothing yet, or an FMU rockiso built (it holds
    ``resources/rockiso_guid.txt``), which is replaced; BuildError otherwise, so that a folder given
    to build into never loses an FMU of the user's (or another tool's) of the same name."""
    target = Path(target)
    if not (target.exists() or target.is_symlink()):
        return target
    try:
        with zipfile.ZipFile(target) as z:
            own = "resources/rockiso_guid.txt" in z.namelist()
    except (OSError, zipfile.BadZipFile, ValueError):
        own = False
    if not (own and target.is_file() and not target.is_symlink()):
        raise BuildError(f"{target}: exists and is not an FMU rockiso built (it has no "
                         f"resources/rockiso_guid.txt); rockiso replaces only its own builds: move it or "
                         f"build into another folder")
    return target


def _same_file_stats(a: Path, b: Path) -> bool:
    """Whether ``b`` is a copy of ``a`` made by :func:`build_fmu` (same size and mtime): every run
    asks for the current FMUs, and copying them again each time was a third of the binding's cost."""
    try:
        sa, sb = a.stat(), b.stat()
    except OSError:
        return False
    return sa.st_size == sb.st_size and sa.st_mtime_ns == sb.st_mtime_ns


def build_all(out_dir: str | os.PathLike, force: bool = False, fmi: int = 2,
              names=None) -> dict[str, Path]:
    """Build every FMU of ``fmu_src/`` (or those of them in ``names``) into ``out_dir`` (FMI 2.0,
    or 3.0 with ``fmi=3``); returns ``{model_identifier: path}``."""
    wanted = None if names is None else set(names)
    return {name: build_fmu(name, out_dir, force, fmi=fmi) for name in fmu_names()
            if wanted is None or name in wanted}


def is_cached(model_identifier: str, fmi: int = 2) -> bool:
    """Whether the current sources of this FMU are already built in the cache."""
    return _cached_path(model_identifier, content_hash(model_identifier, fmi=fmi), fmi).is_file()


def _cached_path(model_identifier: str, digest: str, fmi: int = 2) -> Path:
    version = "-fmi3" if fmi == 3 else ""
    return fmu_build_cache() / f"{model_identifier}{version}-{digest[:16]}-{_machine_tag()}.fmu"


@functools.lru_cache(maxsize=None)
def _machine_tag() -> str:
    # the binaries also depend on the machine (a C compiler or not, the recorded interpreter);
    # looked up once per process (it searches PATH for a compiler)
    return hashlib.sha256(native_loader.variant().encode()).hexdigest()[:8]


def built_fmus(fmu_dir: str | os.PathLike | None = None, fmi: int = 2, names=None) -> dict[str, Path]:
    """modelIdentifier -> .fmu of the project's FMUs (or of those in ``names``), built (or found up
    to date) in ``fmu_dir`` (``fmi=3``: the FMI 3.0 builds, in its subfolder ``fmi3/``)."""
    out = Path(fmu_dir) if fmu_dir else scenario_fmu_dir()
    if fmi == 3:
        out = out / "fmi3"
    try:
        return {k: Path(v) for k, v in build_all(out, fmi=fmi, names=names).items()}
    except RockisoError:
        raise
    except Exception as exc:
        raise RockisoError(f"building the FMUs into {out} failed: {type(exc).__name__}: {exc}") from exc


def pack_data_files(bound, fmu_dir: str | os.PathLike | None = None, only: set[str] | None = None) -> None:
    """Give each project-FMU component of the bound scenario ``bound`` (of ``only``, if given) that
    names scenario data files (``rockiso.scenario.data_files``: a String parameter naming a file of
    the scenario's resources/) a build of its FMU carrying them, in ``fmu_dir`` (cached by content;
    an FMI 3.0 component gets an FMI 3.0 build), rebinding it (``bound.use_fmu``)."""
    scn = bound.scenario
    project = set(fmu_names())
    base = Path(fmu_dir) if fmu_dir else scenario_fmu_dir()
    for bc in list(bound.components):
        if only is not None and bc.name not in only:
            continue
        model = bc.md.coSimulation.modelIdentifier
        data = data_files(scn, bc.component) if model in project else {}
        if not data:
            continue
        try:
            fmi = 3 if str(bc.md.fmiVersion).startswith("3") else 2
            folder = base / f"{model}-{'fmi3-' if fmi == 3 else ''}data-{content_hash(model, data, fmi)[:16]}"
            fmu = build_fmu(model, folder, data=data, fmi=fmi)
        except BuildError as exc:
            raise RockisoError(f"component '{bc.name}': {exc}") from None
        bound.use_fmu(bc.name, fmu)
