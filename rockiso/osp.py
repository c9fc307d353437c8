"""The Open Simulation Platform's interface specification (OSP-IS) for our FMUs and scenarios.

``<Model>_OspModelDescription.xml`` (OSP-IS 1.0.1, osp-validator's OspModelDescription-1.0.1.xsd):
the FMU's angle, angular velocity and angular acceleration inputs and outputs as variable groups
(``AngularDisplacement``, ``AngularVelocity``, ``AngularAcceleration``, one per variable, named after
it) with their units, so that OSP tools connect them by meaning. ``OspSystemStructure.xml``
(libcosim's format 0.1): a scenario's simulators, initial values (its .ssv values), step and
connections, a ``VariableGroupConnection`` wherever both ends are groups of the same kind.

libcosim finds ``<modelName>_OspModelDescription.xml`` beside the FMU file (osp_config_parser.cpp),
so both are written into one folder with the FMUs (:func:`write_osp_folder`). Nothing is derived
but from the FMU's modelDescription and the bound scenario.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from lxml import etree

from .binding import BoundScenario
from .errors import RockisoError
from .files import release_temp, staging_folder, swap_in
from .scenario import BASE_UNITS, format_value
from .scenario.archive import is_safe_file_name, safe_file_name
from .scenario.writer import for_tools

__all__ = ["MD_NS", "SYSTEM_NS", "GROUP_OF_UNIT", "OSP_MARK", "variable_groups", "model_description_bytes",
           "model_description_name", "system_structure_bytes", "is_own_osp_file", "check_osp_folder",
           "write_osp_folder"]

MD_NS = "https://open-simulation-platform.com/OspModelDescription/1.0.1"
SYSTEM_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
#: the OSP-IS variable group of a variable by its unit
GROUP_OF_UNIT = {"rad": "AngularDisplacement", "rad/s": "AngularVelocity", "rad/s2": "AngularAcceleration"}
#: the comment before the root element of every OSP file rockiso writes: what tells an export it
#: may replace apart from a file or folder of the user's (or another tool's), which it never replaces
OSP_MARK = " written by rockiso "
# the schema's order of VariableGroups' children (a sequence in OspModelDescription-1.0.1.xsd)
_SCHEMA_ORDER = ("AngularVelocity", "AngularDisplacement", "AngularAcceleration")


def _unit(v) -> str | None:
    return getattr(v, "unit", None) or (getattr(v.declaredType, "unit", None) if v.declaredType else None)


def variable_groups(md) -> dict[str, tuple[str, str, str]]:
    """``{variable: (group kind, causality, unit)}`` of the FMU's Real inputs and outputs whose unit
    is an angle, angular velocity or angular acceleration (the group's name is the variable's)."""
    out = {}
    for v in md.modelVariables:
        unit = _unit(v)
        if v.type in ("Real", "Float64") and v.causality in ("input", "output") and unit in GROUP_OF_UNIT:
            out[v.name] = (GROUP_OF_UNIT[unit], v.causality, unit)
    return out


def _marked(root) -> bytes:
    root.addprevious(etree.Comment(OSP_MARK))
    return etree.tostring(root.getroottree(), xml_declaration=True, encoding="UTF-8", pretty_print=True)


def is_own_osp_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is an OSP file rockiso wrote (its :data:`OSP_MARK` comment before the root)."""
    try:
        with open(path, "rb") as f:
            head = f.read(256)
    except OSError:
        return False
    return f"<!--{OSP_MARK}-->".encode() in head


def model_description_name(md) -> str:
    """The file name libcosim looks for beside an FMU, ``<modelName>_OspModelDescription.xml``;
    RockisoError when the FMU's modelName is not a file name as it is (``../../x``, an absolute
    path, ``a/b``): a name made safe would be a file libcosim never reads, the name as it is a path
    outside the folder."""
    name = md.modelName
    if not is_safe_file_name(name):
        raise RockisoError(f"--format osp: the FMU {md.coSimulation.modelIdentifier!r} names its model {name!r}, "
                           f"which is not a file name; libcosim reads <modelName>_OspModelDescription.xml "
                           f"beside the FMU, so its modelName must be letters, digits and _ . - (export "
                           f"an .ssp instead)")
    return f"{name}_OspModelDescription.xml"


def model_description_bytes(md) -> bytes:
    """``<modelName>_OspModelDescription.xml`` of an FMU (its fmpy ModelDescription)."""
    groups = variable_groups(md)
    root = etree.Element(f"{{{MD_NS}}}OspModelDescription", nsmap={None: MD_NS}, version="1.0")
    used = {unit for _, _, unit in groups.values()}
    units = etree.SubElement(root, f"{{{MD_NS}}}UnitDefinitions")
    for u in md.unitDefinitions:
        if u.name in used:
            base = {b: str(int(getattr(u.baseUnit, b, 0) or 0)) for b in BASE_UNITS
                    if getattr(u.baseUnit, b, 0)}
            factor, offset = getattr(u.baseUnit, "factor", 1.0), getattr(u.baseUnit, "offset", 0.0)
            if factor not in (None, 1.0):
                base["factor"] = repr(float(factor))
            if offset not in (None, 0.0):
                base["offset"] = repr(float(offset))
            etree.SubElement(etree.SubElement(units, f"{{{MD_NS}}}Unit", name=u.name),
                             f"{{{MD_NS}}}BaseUnit", **base)
            used.discard(u.name)
    if used:
        raise RockisoError(f"{md.modelName}: unit(s) {', '.join(sorted(used))} of its variables are not in "
                           f"its <UnitDefinitions>")
    vg = etree.SubElement(root, f"{{{MD_NS}}}VariableGroups")
    for kind in _SCHEMA_ORDER:
        for name, (k, _, unit) in groups.items():
            if k == kind:
                group = etree.SubElement(vg, f"{{{MD_NS}}}{kind}", name=name)
                etree.SubElement(group, f"{{{MD_NS}}}Variable", ref=name, unit=unit)
    return _marked(root)


def _fmu_names(bound: BoundScenario) -> list[str]:
    """The FMU file name of each component in the folder: ``<modelIdentifier>.fmu``, or with the
    component's name where two components use different files of one model."""
    names, taken = [], {}
    for bc in bound.components:
        model = safe_file_name(bc.md.coSimulation.modelIdentifier, "model")
        name = f"{model}.fmu"
        if taken.get(name.lower(), bc.fmu) != bc.fmu:
            name = f"{safe_file_name(bc.component.name, 'component')}_{model}.fmu"
        taken[name.lower()] = bc.fmu
        names.append(name)
    return names


def system_structure_bytes(bound: BoundScenario) -> bytes:
    """``OspSystemStructure.xml`` of a bound scenario, its FMUs named as :func:`_fmu_names` says.
    Refuses what libcosim's format cannot carry as a variable connection: a linear transformation
    or a unit conversion on a connection, a start time other than 0 is carried (StartTime)."""
    scn, own = for_tools(bound.scenario)
    by_name = {bc.component.name: bc for bc in bound.components}
    E = etree.SubElement
    q = lambda tag: f"{{{SYSTEM_NS}}}{tag}"  # noqa: E731
    root = etree.Element(q("OspSystemStructure"), nsmap={None: SYSTEM_NS}, version="0.1")
    E(root, q("StartTime")).text = repr(float(scn.start_time))
    E(root, q("EndTime")).text = repr(float(scn.stop_time))
    E(root, q("BaseStepSize")).text = repr(float(scn.step_size))
    E(root, q("Algorithm")).text = "fixedStep"
    sims = E(root, q("Simulators"))
    for comp, fmu in zip(scn.components, _fmu_names(bound)):
        sim = E(sims, q("Simulator"), name=comp.name, source=fmu)
        values = E(sim, q("InitialValues"))
        for p in comp.parameters.values():
            E(E(values, q("InitialValue"), variable=p.name), q(p.type), value=format_value(p.type, p.value))
    conns = E(root, q("Connections"))
    groups = {}
    for c in scn.connections:
        a = by_name[own["components"].get(c.start_element, c.start_element)]
        b = by_name[own["components"].get(c.end_element, c.end_element)]
        ua, ub = _unit(a.variables[c.start_connector]), _unit(b.variables[c.end_connector])
        if c.factor != 1.0 or c.offset != 0.0 or (ua != ub and not c.suppress_unit_conversion):
            raise RockisoError(f"--format osp: connection {c} converts its value ({ua} -> {ub}, factor "
                               f"{c.factor:g}, offset {c.offset:g}); OspSystemStructure.xml's connections "
                               f"pass values unchanged: export it as an .ssp instead")
        ga = groups.setdefault(a.component.name, variable_groups(a.md)).get(c.start_connector)
        gb = groups.setdefault(b.component.name, variable_groups(b.md)).get(c.end_connector)
        if ga and gb and ga[0] == gb[0]:
            conn = E(conns, q("VariableGroupConnection"))
            tag = "VariableGroup"
        else:
            conn = E(conns, q("VariableConnection"))
            tag = "Variable"
        E(conn, q(tag), simulator=c.start_element, name=c.start_connector)
        E(conn, q(tag), simulator=c.end_element, name=c.end_connector)
    return _marked(root)


_OSP_FILES = ("OspSystemStructure.xml",)


def check_osp_folder(out: str | os.PathLike) -> Path:
    """``out`` if an OSP export may be written as it: a new folder, an empty one, or one holding
    nothing but an OSP export rockiso wrote (its OspSystemStructure.xml marked, the FMUs and their
    descriptions beside it), which is replaced whole; RockisoError naming ``--out`` otherwise (a
    folder of the user's or another tool's export is never replaced)."""
    out = Path(out)
    if not out.exists():
        return out
    if not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder; --format osp writes a folder")
    entries = sorted(out.iterdir())
    if not entries:
        return out
    if not is_own_osp_file(out / "OspSystemStructure.xml"):
        raise RockisoError(f"--out {out}: holds files and no OSP export rockiso wrote (an "
                           f"OspSystemStructure.xml marked '<!--{OSP_MARK}-->'); rockiso replaces only its "
                           f"own exports: choose a new or empty folder")
    others = [p.name for p in entries if not (p.is_file() and not p.is_symlink() and (
        p.name in _OSP_FILES or p.suffix == ".fmu" or p.name.endswith("_OspModelDescription.xml")))]
    if others:
        shown = ", ".join(others[:5]) + (", ..." if len(others) > 5 else "")
        raise RockisoError(f"--out {out}: holds other files than an OSP export ({shown}); the export "
                           f"replaces the whole folder: choose a new or empty folder")
    return out


def write_osp_folder(bound: BoundScenario, out: str | os.PathLike) -> Path:
    """``out``/OspSystemStructure.xml with the FMUs and their ``<modelName>_OspModelDescription.xml``
    beside it. ``out`` must be a new folder, an empty one or one holding an OSP export rockiso wrote
    (:func:`check_osp_folder`), which is replaced whole (written beside it, then swapped in: never a
    mix of two exports, nothing partial)."""
    out = check_osp_folder(out)
    descriptions = [model_description_name(bc.md) for bc in bound.components]
    structure = system_structure_bytes(bound)
    stage = staging_folder(out)
    try:
        for bc, name, description in zip(bound.components, _fmu_names(bound), descriptions):
            if not (stage / name).exists():
                shutil.copyfile(bc.fmu, stage / name)
            (stage / description).write_bytes(model_description_bytes(bc.md))
        (stage / "OspSystemStructure.xml").write_bytes(structure)
        swap_in(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        release_temp(stage)
        raise
    return out
