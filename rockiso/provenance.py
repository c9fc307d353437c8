"""What produced a result set: one record, the same in every result JSON (``run``'s summary.json and
the JSON of sweep, assess, design, operability), under the key ``"provenance"``.

:func:`provenance` reads it off a bound scenario, before anything runs:

- ``command_line``: the command as given (``rockiso run sea-state-5 --set ...``; for the Python API,
  the interpreter's ``sys.argv``), and the working folder;
- ``rockiso``: the version; ``python``, ``platform``;
- ``scenario``: the case's name (a copied template is named by its own folder), the template's name
  its SystemStructure.ssd carries, the path the user gave, and the sha256 of every file of it that
  was read (the .ssd, the .ssv files, the data files such as a ship's RAO, ``--rao`` included) and of
  them together (an .ssp: of the archive);
- ``experiment``: start, stop, step;
- ``components``: per component its FMU (model identifier, FMI version, GUID, file, sha256) and
  every parameter the FMU has with the value it runs with after ``--set`` (the scenario's, a
  ``--set``'s, or the FMU's start value), where each value came from when not the start, and for
  the isolator the values it derives at initialization (h = h_c + dh, h_c, I_phi, lambda1..3, ...);
- ``sets``: the ``--set`` texts; ``seeds``: every ``seed`` parameter (the sea's, the sensor's), or
  the seeds an ensemble runs.
"""
from __future__ import annotations

import hashlib
import os
import platform
import sys
from pathlib import Path

from .version import __version__
from .case import isolator_parameters
from .memo import FileMemo
from .models import qzs_mechanism
from .models.qzs_params import DERIVED, PLACEMENT
from .models.validation import ParameterError
from .scenario import data_files, parse_value

__all__ = ["provenance", "record_command_line", "command_line", "file_sha256"]

_COMMAND_LINE: list[str] | None = None


def record_command_line(argv: list[str]) -> None:
    """The command line the console command runs (rockiso.cli.main): what :func:`provenance` records."""
    global _COMMAND_LINE
    _COMMAND_LINE = [str(a) for a in argv]


def command_line() -> list[str]:
    """The command line of this process: the one recorded by the CLI, else ``sys.argv``."""
    return list(_COMMAND_LINE) if _COMMAND_LINE is not None else [str(a) for a in sys.argv]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# an FMU is hashed once per process while it is unchanged (a sweep's parent binds every case)
_FILE_SHA = FileMemo(_sha256)


def file_sha256(path: str | os.PathLike) -> str | None:
    """The sha256 of a file's content (None if it cannot be read)."""
    try:
        return _FILE_SHA(Path(path))
    except OSError:
        return None


def _scenario_files(scn) -> dict[str, Path]:
    """Every file of the scenario that a run reads: relative name -> file."""
    if scn.is_archive and scn.origin is not None:
        return {Path(scn.origin).name: Path(scn.origin)}
    out: dict[str, Path] = {}
    if scn.root is not None:
        root = Path(scn.root)
        if (root / "SystemStructure.ssd").is_file():
            out["SystemStructure.ssd"] = root / "SystemStructure.ssd"
        for comp in scn.components:
            if comp.parameter_file and (root / comp.parameter_file).is_file():
                out[comp.parameter_file] = root / comp.parameter_file
    for comp in scn.components:
        for name, path in data_files(scn, comp).items():
            out[f"resources/{name}"] = Path(path)
    return out


def _value(bc, name: str):
    p = bc.component.parameters.get(name)
    if p is not None:
        return p.value
    v = bc.variables[name]
    return parse_value(v.type, str(v.start)) if v.start is not None else None


def _isolator_derived(bc) -> dict:
    """What a QzsIsolator derives at initialization (rockiso.case.isolator_parameters, the FMU's own
    rule), or why it cannot (the FMU refuses the run then)."""
    try:
        params = isolator_parameters(bc)
        out = {n: getattr(params, n) for n in DERIVED + PLACEMENT}
        out["h_c"] = float(qzs_mechanism.critical_height(params))
    except (ParameterError, ArithmeticError, ValueError, TypeError, KeyError) as exc:
        return {"error": str(exc)}
    return out


def provenance(bound, seeds=None, argv: list[str] | None = None) -> dict:
    """The provenance record of a result set from ``bound`` (a BoundScenario, after ``--set``; see the
    module docstring). ``seeds``: the seeds an ensemble runs (default: every ``seed`` parameter of
    the components); ``argv``: the command line (default: :func:`command_line`)."""
    scn = bound.scenario
    files = {rel: file_sha256(p) for rel, p in sorted(_scenario_files(scn).items())}
    together = hashlib.sha256("".join(f"{rel}\0{sha}\n" for rel, sha in files.items()).encode()).hexdigest()
    components, sets, found_seeds = {}, [], {}
    for bc in bound.components:
        values, origins = {}, {}
        for v in bc.md.modelVariables:
            if v.causality != "parameter":
                continue
            values[v.name] = _value(bc, v.name)
            p = bc.component.parameters.get(v.name)
            if p is not None:
                origins[v.name] = p.origin or "the scenario"
                if p.origin.startswith("--set ") and p.origin[6:] not in sets:
                    sets.append(p.origin[6:])
            if v.name == "seed":
                found_seeds[f"{bc.name}.seed"] = values[v.name]
        md = bc.md
        entry = {"model": md.coSimulation.modelIdentifier, "fmi_version": str(md.fmiVersion),
                 "guid": md.guid, "fmu": str(bc.fmu), "fmu_sha256": file_sha256(bc.fmu),
                 "generation_tool": getattr(md, "generationTool", None),
                 "parameters": values, "set_by": origins}
        if md.coSimulation.modelIdentifier == "QzsIsolator":
            entry["derived"] = _isolator_derived(bc)
        components[bc.name] = entry
    data = {name: {"file": d.shown, "path": str(d.path), "sha256": file_sha256(d.path)}
            for name, d in sorted(scn.data.items())}
    return {
        "command_line": list(argv) if argv is not None else command_line(),
        "working_folder": os.getcwd(),
        "rockiso": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "scenario": {"name": scn.name, "template": scn.ssd_name or scn.name, "path": str(scn.origin or scn.root or ""),
                     "sha256": together, "files": files, "data": data},
        "experiment": {"start_time": scn.start_time, "stop_time": scn.stop_time, "step_size": scn.step_size},
        "sets": sets,
        "seeds": list(seeds) if seeds is not None else found_seeds,
        "components": components,
    }

