"""The house's structure, read from the code's own imports (docs/architecture.md): no import circle,
no import from a lower room to a higher one, the physics importing nothing of the application, no
private name crossing modules, and every package folder shipped by a non-editable install.

A room is a folder of the repository (``models/``, ``fmu_src/``, ``rockiso/engines/``, ...) or a
module directly in ``rockiso/`` (``rockiso/run.py``). Imports are read from the source (``ast``),
at module top and inside functions alike: a lazy import is an arrow too.
"""
from __future__ import annotations

import ast
import re
import warnings
from pathlib import Path

from setuptools.config.pyprojecttoml import read_configuration

REPO = Path(__file__).resolve().parent.parent


def _setuptools() -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # [tool.setuptools] in pyproject.toml is "beta" to setuptools
        return read_configuration(REPO / "pyproject.toml")["tool"]["setuptools"]


#: {folder of the repository: the package it is in the distribution}, as pyproject maps them
PACKAGE_ROOTS = {folder: package for package, folder in _setuptools()["package-dir"].items()}

#: The rooms from the bottom up: a room may import its own floor's rooms and those below, never one
#: above. Data flows physics -> FMU -> scenario -> engine -> results -> analysis (docs/architecture.md);
#: the batch machinery is a floor below the analyses, the command line above everything it drives.
FLOORS = [
    ["models/", "rockiso/data/"],
    ["fmu_src/"],
    ["rockiso/errors.py", "rockiso/version.py", "rockiso/paths.py", "rockiso/memo.py", "rockiso/progress.py",
     "rockiso/terminals.py", "rockiso/quantities.py", "rockiso/signals.py"],
    ["rockiso/files.py"],
    ["rockiso/scenario/", "rockiso/native_loader.py", "rockiso/workers.py"],
    ["rockiso/build.py", "rockiso/binding.py", "rockiso/case.py", "rockiso/plots.py", "scenarios/"],
    ["rockiso/export.py", "rockiso/osp.py", "rockiso/provenance.py", "rockiso/docgen.py"],
    ["rockiso/engines/"],
    ["rockiso/results.py"],
    ["rockiso/run.py"],
    ["rockiso/sweep/"],
    ["rockiso/analysis/"],
    ["rockiso/cli/"],
    ["rockiso/__main__.py", "rockiso/__init__.py"],
]
#: rooms that import nothing of the rest: the pure physics (numpy/scipy; an FMU bundles it) and the
#: script that made the shipped scatter diagram
SELF_CONTAINED = {"models/", "rockiso/data/"}


def _sources() -> dict[str, Path]:
    """{module name: file} of every Python file of the distribution's folders (and the FMU folders'
    slaves and declarations, named as if their folder were a package)."""
    found = {}
    for folder, package in PACKAGE_ROOTS.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            parts = list(path.relative_to(REPO / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


SOURCES = _sources()
TREES = {name: ast.parse(path.read_text(), str(path)) for name, path in SOURCES.items()}


def room(module: str) -> str:
    parts = SOURCES[module].relative_to(REPO).parts
    if parts[0] != "rockiso":
        return f"{parts[0]}/"
    return "/".join(parts) if len(parts) == 2 else f"rockiso/{parts[1]}/"


def _imported(module: str, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The modules of ours an import statement names (a ``from X import y`` names X.y when that is a
    module, else X)."""
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        base = node.module or ""
        if node.level:
            package = module.split(".") if SOURCES[module].name == "__init__.py" else module.split(".")[:-1]
            package = package[:len(package) - node.level + 1]
            base = ".".join(package + ([base] if base else []))
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in SOURCES else base for a in node.names]
    found = []
    for name in names:
        while name and name not in SOURCES:
            name = name.rpartition(".")[0]
        if name and name != module:
            found.append(name)
    return found


def _graph() -> dict[str, set[str]]:
    return {module: {target for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))
                     for target in _imported(module, node)}
            for module, tree in TREES.items()}


GRAPH = _graph()


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each a circle of imports."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_is_read_whole():
    assert len(SOURCES) > 100 and sum(map(len, GRAPH.values())) > 400  # 123 modules, 500 arrows today
    assert "rockiso.engines.fmpy_core" in GRAPH["rockiso.engines.fmpy_master"]  # a relative import
    assert "rockiso.models.qzs_params" in GRAPH["rockiso.case"]  # through the package mapping


def test_no_import_circle_between_modules_or_rooms():
    assert _circles(GRAPH) == []
    rooms = {}
    for module, targets in GRAPH.items():
        rooms.setdefault(room(module), set()).update(room(t) for t in targets if room(t) != room(module))
    assert _circles(rooms) == []


def test_no_room_imports_a_room_above_it():
    floor = {name: i for i, names in enumerate(FLOORS) for name in names}
    unplaced = {room(m) for m in SOURCES} - set(floor)
    assert not unplaced, f"a new room: give it its floor in FLOORS: {sorted(unplaced)}"
    up = sorted(f"{m} ({room(m)}) imports {t} ({room(t)})" for m, targets in GRAPH.items() for t in targets
                if floor[room(t)] > floor[room(m)])
    assert not up, "\n".join(up)
    assert floor["rockiso/sweep/"] < floor["rockiso/analysis/"]


def test_the_physics_imports_nothing_of_the_application_and_the_fmus_only_the_physics():
    outside = sorted(f"{m} imports {t}" for m, targets in GRAPH.items() if room(m) in SELF_CONTAINED
                     for t in targets if room(t) != room(m))
    assert not outside, outside
    fmus = sorted(f"{m} imports {t}" for m, targets in GRAPH.items() if room(m) == "fmu_src/"
                  for t in targets if room(t) not in ("fmu_src/", "models/"))
    assert not fmus, fmus


# ------------------------------------------------------------------------------ private names

#: what the house's rule says, as a line-by-line search: grep -rnE "^\s*from [.a-z_]+ import .*\b_[a-zA-Z]" rockiso
PRIVATE_IMPORT_LINE = re.compile(r"^\s*from [.a-z_]+ import .*\b_[a-zA-Z]")


def test_no_private_name_is_imported_across_modules():
    lines = [f"{path.relative_to(REPO)}:{n}: {line}" for path in sorted((REPO / "rockiso").rglob("*"))
             if path.is_file() and "__pycache__" not in path.parts
             for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1)
             if PRIVATE_IMPORT_LINE.search(line)]
    assert not lines, "\n".join(lines)
    # the same read by the syntax, in every folder of ours: a private name imported from a module of
    # ours, or reached as an attribute of a module or class imported from one
    crossing = []
    for module, tree in TREES.items():
        ours = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and _imported(module, node):
                crossing += [f"{module}:{node.lineno} imports {a.name}" for a in node.names if _private(a.name)]
                ours.update(a.asname or a.name for a in node.names)
            elif isinstance(node, ast.Import):
                ours.update(a.asname or a.name.partition(".")[0] for a in node.names if _imported(module, node))
        crossing += [f"{module}:{node.lineno} reaches {node.value.id}.{node.attr}" for node in ast.walk(tree)
                     if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                     and node.value.id in ours and _private(node.attr)]
    assert not crossing, "\n".join(crossing)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_the_private_name_search_finds_what_it_should():
    assert PRIVATE_IMPORT_LINE.search("    from .fmpy_master import _Ports, plan_run")
    assert PRIVATE_IMPORT_LINE.search("from ..engines import x, _y")
    assert not PRIVATE_IMPORT_LINE.search("from .fmpy_master import Ports, plan_run")
    assert not PRIVATE_IMPORT_LINE.search("from __future__ import annotations")


# ------------------------------------------------------------------------------ the distribution

def test_every_package_folder_is_in_the_distribution():
    """setuptools' explicit packages list is what a wheel (a non-editable install) holds; an editable
    install finds a folder missing from it all the same, so only this says it is missing."""
    listed = set(_setuptools()["packages"])
    folders = {".".join([PACKAGE_ROOTS[p.relative_to(REPO).parts[0]], *p.relative_to(REPO).parts[1:-1]])
               for root in PACKAGE_ROOTS for p in (REPO / root).rglob("__init__.py")}
    assert folders - listed == set(), "add them to [tool.setuptools] packages in pyproject.toml"
