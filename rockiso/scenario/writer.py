"""Write scenarios as SSP 1.0 files: ``SystemStructure.ssd`` and ``resources/<component>.ssv``.

Every file is written inside the scenario: a parameter file whose name is not a plain relative name
inside it (``../shared/common.ssv``, a name two components share, odd characters) is written as
``resources/<component>.ssv`` instead, and the SSD binds that name (:func:`portable`)."""
from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

from lxml import etree

from ..files import atomic_write_bytes
from .archive import is_safe_member_name, safe_file_name
from .model import BASE_UNITS, Component, Scenario
from .ssp_format import (FMU_TYPE, NAMES_ANNOTATION, NS, OMS_ANNOTATION, OSP_ANNOTATION, PARAMETER_SET_NAME,
                         SSD_NAME, STEP_ANNOTATION, identifier, is_identifier)
from .values import format_value

__all__ = ["portable", "scenario_files", "write_scenario", "for_tools", "data_files", "ssv_bytes"]


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _ssd_tree(scn: Scenario, own_names: dict | None = None) -> etree._Element:
    """The SSD; with ``own_names`` (:func:`for_tools`) also OMSimulator's simulation annotation on the
    system and, on the root, the scenario's and components' own names."""
    E = etree.Element
    prefixes = ("ssd", "ssc", "osp") + (("oms", "rockiso") if own_names is not None else ())
    root = E(_q("ssd", "SystemStructureDescription"), nsmap={k: NS[k] for k in prefixes},
             version="1.0", name=scn.name)
    system = etree.SubElement(root, _q("ssd", "System"), name=scn.name)
    if scn.description:
        system.set("description", scn.description)
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for comp in scn.components:
        cel = etree.SubElement(elements, _q("ssd", "Component"), name=comp.name, type=FMU_TYPE,
                               source=comp.source)
        if comp.description:
            cel.set("description", comp.description)
        if comp.connectors:
            cons = etree.SubElement(cel, _q("ssd", "Connectors"))
            for con in comp.connectors:
                x = etree.SubElement(cons, _q("ssd", "Connector"), name=con.name, kind=con.kind)
                typed = etree.SubElement(x, _q("ssc", con.type))
                if con.unit is not None:
                    typed.set("unit", con.unit)
        if comp.parameters:
            pb = etree.SubElement(cel, _q("ssd", "ParameterBindings"))
            etree.SubElement(pb, _q("ssd", "ParameterBinding"),
                             source=comp.ssv_path)
    if scn.connections:
        conns = etree.SubElement(system, _q("ssd", "Connections"))
        for c in scn.connections:
            cel = etree.SubElement(conns, _q("ssd", "Connection"), startElement=c.start_element,
                                   startConnector=c.start_connector, endElement=c.end_element,
                                   endConnector=c.end_connector)
            if c.suppress_unit_conversion:
                cel.set("suppressUnitConversion", "true")
            if c.transformed or c.factor != 1.0 or c.offset != 0.0:
                etree.SubElement(cel, _q("ssc", "LinearTransformation"), factor=repr(float(c.factor)),
                                 offset=repr(float(c.offset)))
    if own_names is not None:
        # OMSimulator takes a system's kind and step from this annotation only (without it:
        # "[NewSystem] internal error"); it reads the first <ssc:Annotation> of the system and
        # needs the prefixes as written here (it matches "oms:FixedStepMaster" literally).
        oms = etree.SubElement(etree.SubElement(etree.SubElement(
            etree.SubElement(system, _q("ssd", "Annotations")), _q("ssc", "Annotation"), type=OMS_ANNOTATION),
            _q("oms", "Annotations")), _q("oms", "SimulationInformation"))
        etree.SubElement(oms, _q("oms", "FixedStepMaster"), description="oms-ma",
                         stepSize=repr(float(scn.step_size)), relativeTolerance="0.0001")
    if scn.units:
        uel = etree.SubElement(root, _q("ssd", "Units"))
        for u in scn.units.values():
            base = {b: str(e) for b, e in zip(BASE_UNITS, u.exponents) if e}
            if u.factor != 1.0:
                base["factor"] = repr(float(u.factor))
            if u.offset != 0.0:
                base["offset"] = repr(float(u.offset))
            etree.SubElement(etree.SubElement(uel, _q("ssc", "Unit"), name=u.name), _q("ssc", "BaseUnit"),
                             **base)
    exp = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(float(scn.start_time)),
                           stopTime=repr(float(scn.stop_time)))
    ann = etree.SubElement(etree.SubElement(exp, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                           type=OSP_ANNOTATION)
    algo = etree.SubElement(ann, _q("osp", "Algorithm"))
    etree.SubElement(algo, _q("osp", "FixedStepAlgorithm"), baseStepSize=repr(float(scn.step_size)),
                     numWorkerThreads="0")
    if own_names is not None:
        names = etree.SubElement(etree.SubElement(etree.SubElement(root, _q("ssd", "Annotations")),
                                                  _q("ssc", "Annotation"), type=NAMES_ANNOTATION),
                                 _q("rockiso", "Names"), scenario=own_names["scenario"])
        for exported, own in own_names["components"].items():
            etree.SubElement(names, _q("rockiso", "Component"), name=exported, ownName=own)
    if scn.step_tolerance is not None:
        auto = etree.SubElement(exp.find(_q("ssd", "Annotations")), _q("ssc", "Annotation"),
                                type=STEP_ANNOTATION)
        etree.SubElement(auto, _q("rockisostep", "AdaptiveStep"), nsmap={"rockisostep": NS["rockisostep"]},
                         tolerance=repr(float(scn.step_tolerance)))
    return root


def _ssv_tree(comp: Component) -> etree._Element:
    root = etree.Element(_q("ssv", "ParameterSet"), nsmap={k: NS[k] for k in ("ssv", "ssc")},
                         version="1.0", name=PARAMETER_SET_NAME)
    params = etree.SubElement(root, _q("ssv", "Parameters"))
    for p in comp.parameters.values():
        pel = etree.SubElement(params, _q("ssv", "Parameter"), name=p.name)
        if p.description:
            pel.set("description", p.description)
        etree.SubElement(pel, _q("ssv", p.type), value=format_value(p.type, p.value))
    return root


def _xml_bytes(root) -> bytes:
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def ssv_bytes(comp: Component) -> bytes:
    """The .ssv file of one component's parameters, as a scenario folder holds it."""
    return _xml_bytes(_ssv_tree(comp))


def portable(scn: Scenario) -> Scenario:
    """A copy of ``scn`` whose parameter files have plain, distinct member names inside the scenario
    (compared ignoring case, as Windows and macOS do): names that already are keep them, the others
    become ``resources/<component>.ssv`` (with a number if that is taken). Each component gets a file of
    its own, so that ``--set`` on one of two components sharing a file does not reach the other."""
    scn = scn.copy()
    comps = [c for c in scn.components if c.parameters]
    used: set[str] = set()
    keep = []
    for comp in comps:
        name = comp.ssv_path
        ok = (is_safe_member_name(name) and name.endswith(".ssv") and name != SSD_NAME
              and name.lower() not in used)
        keep.append(ok)
        if ok:
            used.add(name.lower())
    for comp, ok in zip(comps, keep):
        if ok:
            continue
        base = f"resources/{safe_file_name(comp.name, 'component')}"
        name, n = f"{base}.ssv", 2
        while name.lower() in used:
            name, n = f"{base}_{n}.ssv", n + 1
        used.add(name.lower())
        comp.parameter_file = name
    return scn


def for_tools(scn: Scenario) -> tuple[Scenario, dict]:
    """A copy of ``scn`` whose scenario and component names are identifiers (what OMSimulator
    requires: ``sea-state-5`` becomes ``sea_state_5``), and the names it had: ``{"scenario": own
    name, "components": {identifier: own name}}`` (only the renamed ones), which the export keeps in
    an annotation so that reading it back gives the scenario as it was."""
    scn = scn.copy()
    own = {"scenario": scn.name, "components": {}}
    taken: set[str] = {c.name for c in scn.components if is_identifier(c.name)}
    renamed = {}
    for comp in scn.components:
        if not is_identifier(comp.name):
            new = identifier(comp.name, taken)
            taken.add(new)
            renamed[comp.name] = new
            own["components"][new] = comp.name
            comp.parameter_file = comp.parameter_file or f"resources/{comp.name}.ssv"
            comp.name = new
    scn.connections = [replace(c, start_element=renamed.get(c.start_element, c.start_element),
                               end_element=renamed.get(c.end_element, c.end_element))
                       for c in scn.connections]
    scn.name = identifier(scn.name)
    return scn, own


def scenario_files(scn: Scenario, for_other_tools: bool = False) -> dict[str, bytes]:
    """The scenario's files (relative path -> bytes): SystemStructure.ssd and resources/*.ssv, with the
    parameter files renamed where needed to stay inside the scenario (:func:`portable`).

    ``for_other_tools`` (``rockiso export``): identifier names and OMSimulator's annotation too
    (:func:`for_tools`); rockiso reads such a file back under the scenario's own names."""
    own_names = None
    if for_other_tools:
        scn, own_names = for_tools(scn)
    scn = portable(scn)
    files = {SSD_NAME: _xml_bytes(_ssd_tree(scn, own_names))}
    for comp in scn.components:
        if comp.parameters:
            files[comp.ssv_path] = ssv_bytes(comp)
    return files


def data_files(scn: Scenario, comp: Component) -> dict[str, Path]:
    """name -> file of the data files that String parameters of ``comp`` name by a plain file name
    (e.g. SeaWave's ``rao_file = "roll_rao.csv"``): a file the scenario carries from outside its
    folder (``Scenario.data``, e.g. ``--rao``), else one of the scenario folder's ``resources/``
    (inside the scenario, after links); nothing else for an archive or a scenario built in code."""
    out = {}
    for p in comp.parameters.values():
        name = str(p.value) if p.type == "String" else ""
        if name in scn.data:
            out[name] = Path(scn.data[name].path)
    if scn.is_archive or scn.root is None:
        return out
    top = os.path.realpath(scn.root)
    for p in comp.parameters.values():
        name = str(p.value) if p.type == "String" else ""
        if not name or name in out or name in (".", "..") or "/" in name or "\\" in name:
            continue
        path = Path(scn.root) / "resources" / name
        if path.is_file() and os.path.commonpath([os.path.realpath(path), top]) == top:
            out[name] = path
    return out


def write_scenario(scn: Scenario, folder: str | os.PathLike) -> Path:
    """Write the scenario as a folder (no FMUs): SystemStructure.ssd, resources/<component>.ssv and
    the data files its components name in its resources/ (:func:`data_files`), copied."""
    folder = Path(folder)
    files = scenario_files(scn)
    for comp in scn.components:
        for name, path in data_files(scn, comp).items():
            files.setdefault(f"resources/{name}", path.read_bytes())
    for rel, data in files.items():
        atomic_write_bytes(folder / rel, data)
    return folder
