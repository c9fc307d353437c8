"""Read SSP 1.0 scenarios: a folder with ``SystemStructure.ssd`` and ``resources/*.ssv``, an ``.ssd``
file, or the same tree zipped as an ``.ssp``.

Only the portable subset that fmpy, libcosim and Ecos all load is accepted (docs/scenarios.md): one
flat ``<ssd:System>``, FMU components, Real/Integer/Boolean/String connectors (a Real one with an
optional ``unit``), connections (with an optional ``<ssc:LinearTransformation>`` and
``suppressUnitConversion``: scenarios/README.md, "Units and conversions"), ``<ssd:Units>``, one
``.ssv`` parameter binding per component, a DefaultExperiment with the OSP
``FixedStepAlgorithm`` annotation giving the step. Everything else is rejected with an error that
names the file, the element (with its line) and the problem.
"""
from __future__ import annotations

import os
import threading
from dataclasses import replace
from pathlib import Path

from lxml import etree

from ..errors import RockisoError
from ..files import TempFolder
from ..memo import all_trusted, signatures
from .archive import extract_archive, resolve_source
from .model import (BASE_UNITS, Component, Connection, Connector, Parameter, Scenario, Unit, in_archive,
                    steps_for)
from .ssp_format import FMU_TYPE, KINDS, NAMES_ANNOTATION, NS, OSP_ANNOTATION, SSD_NAME, TYPES
from .values import parse_double, parse_int, parse_value

__all__ = ["read_scenario", "read_parameter_set"]


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _where(path: Path, el) -> str:
    tag = etree.QName(el).localname
    prefix = next((p for p, uri in NS.items() if uri == etree.QName(el).namespace), "?")
    attrs = " ".join(f'{k}="{v}"' for k, v in el.attrib.items() if k in ("name", "source", "startElement",
                                                                          "startConnector", "endElement",
                                                                          "endConnector", "kind"))
    return f"{path}: line {el.sourceline}: <{prefix}:{tag}{' ' + attrs if attrs else ''}>"


# Every run reads its scenario again (0.8 of a reusing run's 5 ms of CPU): a folder's scenario is
# kept per process and handed out as a copy while every file it was read from keeps its signature
# (rockiso.memo: mtime, size, inode, device; a file written in the last RACY_SECONDS is read again).
_READ: dict = {}
_READ_LOCK = threading.Lock()
_parsed = threading.local()  # the files a read in progress on this thread parsed


def _parse_xml(path: Path, what: str):
    files = getattr(_parsed, "files", None)
    if files is not None:
        files.append(str(path))
    try:
        return etree.parse(str(path)).getroot()
    except OSError:
        raise RockisoError(f"{path}: cannot read the {what}: no such file") from None
    except etree.XMLSyntaxError as exc:
        raise RockisoError(f"{path}: not well-formed XML: {exc}") from None


def _float_attr(path: Path, el, name: str, default: float | None = None) -> float | None:
    text = el.get(name)
    if text is None:
        return default
    try:
        return parse_double(text)
    except ValueError as exc:
        raise RockisoError(f"{_where(path, el)}: {name}=\"{text}\" is {exc}") from None


def read_parameter_set(path: Path) -> dict[str, Parameter]:
    root = _parse_xml(path, "parameter set")
    if root.tag != _q("ssv", "ParameterSet"):
        raise RockisoError(f"{path}: the root element is <{etree.QName(root).localname}>, expected "
                           f"<ssv:ParameterSet> in namespace {NS['ssv']}")
    params: dict[str, Parameter] = {}
    for el in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = el.get("name")
        if not name:
            raise RockisoError(f"{_where(path, el)}: a Parameter needs a name")
        typed = [c for c in el if isinstance(c.tag, str) and etree.QName(c).namespace == NS["ssv"]]
        if len(typed) != 1 or etree.QName(typed[0]).localname not in TYPES:
            raise RockisoError(f"{_where(path, el)}: expected exactly one of <ssv:Real>, <ssv:Integer>, "
                               f"<ssv:Boolean>, <ssv:String> inside")
        type_ = etree.QName(typed[0]).localname
        text = typed[0].get("value")
        if text is None:
            raise RockisoError(f"{_where(path, typed[0])}: missing value attribute")
        try:
            value = parse_value(type_, text)
        except ValueError as exc:
            raise RockisoError(f"{_where(path, el)}: value=\"{text}\" is {exc}") from None
        if name in params:
            raise RockisoError(f"{_where(path, el)}: parameter '{name}' is given twice")
        params[name] = Parameter(name, type_, value, el.get("description", ""))
    return params


def _read_ssd(root_dir: Path, name_hint: str, confined: bool = False) -> Scenario:
    path = root_dir / SSD_NAME
    root = _parse_xml(path, "system structure")
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise RockisoError(f"{path}: the root element is <{etree.QName(root).localname}>, expected "
                           f"<ssd:SystemStructureDescription> in namespace {NS['ssd']}")
    if root.get("version") not in ("1.0", "2.0"):
        raise RockisoError(f"{_where(path, root)}: version=\"{root.get('version')}\": expected \"1.0\" "
                           f"(or \"2.0\", which keeps 1.0's namespaces)")
    systems = root.findall("ssd:System", NS)
    if len(systems) != 1:
        raise RockisoError(f"{_where(path, root)}: expected one <ssd:System>, found {len(systems)}")
    system = systems[0]
    components: list[Component] = []
    elements = system.find("ssd:Elements", NS)
    for el in (elements if elements is not None else []):
        if not isinstance(el.tag, str):
            continue
        if el.tag != _q("ssd", "Component"):
            raise RockisoError(f"{_where(path, el)}: only <ssd:Component> elements are supported "
                               f"(no nested systems or signal dictionaries)")
        components.append(_read_component(path, root_dir, el, confined))
    if not components:
        raise RockisoError(f"{_where(path, system)}: the system has no components")
    names = [c.name for c in components]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise RockisoError(f"{_where(path, system)}: component name(s) {', '.join(sorted(dup))} used twice")
    connections = []
    for el in system.iterfind("ssd:Connections/ssd:Connection", NS):
        connections.append(_read_connection(path, el, {c.name: c for c in components}))
    targets = [(c.end_element, c.end_connector) for c in connections]
    for c in connections:
        if targets.count((c.end_element, c.end_connector)) > 1:
            raise RockisoError(f"{path}: input {c.end_element}.{c.end_connector} is the end of more than "
                               f"one connection")
    connected = set(targets)
    for comp in components:
        for con in comp.connectors:
            if con.kind == "input" and (comp.name, con.name) not in connected:
                raise RockisoError(f"{path}: component '{comp.name}': input connector '{con.name}' is not "
                                   f"connected (unconnected input connectors break fmpy.ssp): connect it "
                                   f"or remove the connector")

    units = _read_units(path, root)
    for comp in components:
        for con in comp.connectors:
            if con.unit is not None and units and con.unit not in units:
                raise RockisoError(f"{path}: component '{comp.name}': connector '{con.name}' has "
                                   f"unit=\"{con.unit}\", which <ssd:Units> does not define (it defines "
                                   f"{', '.join(units)})")

    start, stop, step, tolerance = 0.0, None, None, None
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        start = _float_attr(path, exp, "startTime", 0.0)
        stop = _float_attr(path, exp, "stopTime")
        for algo in exp.iterfind("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS):
            step = _float_attr(path, algo, "baseStepSize")
            if step is not None and step <= 0:
                raise RockisoError(f"{_where(path, algo)}: baseStepSize must be > 0")
        for auto in exp.iterfind("ssd:Annotations/ssc:Annotation/rockisostep:AdaptiveStep", NS):
            tolerance = _float_attr(path, auto, "tolerance")
            if tolerance is None or not tolerance > 0:
                raise RockisoError(f"{_where(path, auto)}: <rockisostep:AdaptiveStep tolerance=...> must be "
                                   f"a number > 0 (the coupling error allowed)")
    if stop is None:
        raise RockisoError(f"{path}: <ssd:DefaultExperiment stopTime=...> is missing")
    if step is None:
        raise RockisoError(f"{path}: the step is missing: add <ssc:Annotation type=\"{OSP_ANNOTATION}\">"
                           f"<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize=\"0.01\"/> to the "
                           f"DefaultExperiment")
    name, components, connections = _own_names(path, root, components, connections)
    scn = Scenario(name=name or root.get("name") or name_hint, components=components, connections=connections,
                   start_time=start, stop_time=stop, step_size=step,
                   description=system.get("description", "") or root.get("description", ""),
                   root=root_dir, units=units, step_tolerance=tolerance)
    try:
        steps_for(start, stop, step)
    except RockisoError as exc:
        raise RockisoError(f"{_where(path, exp)}: {exc}") from None
    return scn


def _own_names(path: Path, root, components: list[Component], connections: list[Connection]):
    """An export's names back to the scenario's own (``rockiso export`` writes identifiers for other
    tools and keeps the own names in an ``org.rockiso.names`` annotation): (scenario name or None,
    components, connections)."""
    names = root.find(f"ssd:Annotations/ssc:Annotation[@type='{NAMES_ANNOTATION}']/rockiso:Names", NS)
    if names is None:
        return None, components, connections
    back = {}
    for el in names.iterfind("rockiso:Component", NS):
        exported, own = el.get("name"), el.get("ownName")
        if not own or "." in own or not any(c.name == exported for c in components):
            raise RockisoError(f"{_where(path, el)}: expected name= one of the components and ownName= "
                               f"a name without dots")
        back[exported] = own
    taken = [back.get(c.name, c.name) for c in components]
    if len(set(taken)) != len(taken):
        raise RockisoError(f"{_where(path, names)}: the components' own names are not distinct: "
                           f"{', '.join(taken)}")
    for c in components:
        c.name = back.get(c.name, c.name)
    connections = [replace(c, start_element=back.get(c.start_element, c.start_element),
                           end_element=back.get(c.end_element, c.end_element)) for c in connections]
    return names.get("scenario") or None, components, connections


def _read_units(path: Path, root) -> dict[str, Unit]:
    """The ``<ssd:Units>`` of the SSD: name -> Unit."""
    units: dict[str, Unit] = {}
    for uel in root.iterfind("ssd:Units/ssc:Unit", NS):
        name = uel.get("name")
        base = uel.find("ssc:BaseUnit", NS)
        if not name or base is None:
            raise RockisoError(f"{_where(path, uel)}: a unit needs a name and an <ssc:BaseUnit>")
        exps = []
        for b in BASE_UNITS:
            text = base.get(b, "0")
            try:
                exps.append(parse_int(text))
            except ValueError:
                raise RockisoError(f"{_where(path, base)}: {b}=\"{text}\" is not an integer exponent") from None
        factor = _float_attr(path, base, "factor", 1.0)
        offset = _float_attr(path, base, "offset", 0.0)
        if factor == 0.0:
            raise RockisoError(f"{_where(path, base)}: factor=\"0\": a unit's factor must not be 0")
        if name in units:
            raise RockisoError(f"{_where(path, uel)}: unit '{name}' is defined twice")
        units[name] = Unit(name, tuple(exps), factor, offset)
    return units


def _read_component(path: Path, root_dir: Path, el, confined: bool) -> Component:
    name = el.get("name")
    if not name or "." in name:
        raise RockisoError(f"{_where(path, el)}: a component needs a name without dots")
    type_ = el.get("type", FMU_TYPE)
    if type_ != FMU_TYPE:
        raise RockisoError(f"{_where(path, el)}: type=\"{type_}\": only FMUs ({FMU_TYPE}) are supported")
    source = el.get("source")
    if not source or not source.endswith(".fmu"):
        raise RockisoError(f"{_where(path, el)}: source=\"{source}\": expected resources/<Model>.fmu")
    _source_path(path, root_dir, el, source, confined)
    comp = Component(name=name, source=source, description=el.get("description", ""))
    for cel in el.iterfind("ssd:Connectors/ssd:Connector", NS):
        cname, kind = cel.get("name"), cel.get("kind")
        if not cname or kind not in KINDS:
            raise RockisoError(f"{_where(path, cel)}: a connector needs a name and a kind among "
                               f"{', '.join(KINDS)}")
        typed = [c for c in cel if isinstance(c.tag, str) and etree.QName(c).namespace == NS["ssc"]
                 and etree.QName(c).localname in TYPES]
        if len(typed) != 1:
            raise RockisoError(f"{_where(path, cel)}: expected one of <ssc:Real/>, <ssc:Integer/>, "
                               f"<ssc:Boolean/>, <ssc:String/> inside")
        if comp.connector(cname):
            raise RockisoError(f"{_where(path, cel)}: connector '{cname}' declared twice")
        unit = typed[0].get("unit")
        if unit is not None and etree.QName(typed[0]).localname != "Real":
            raise RockisoError(f"{_where(path, cel)}: only a Real connector has a unit")
        comp.connectors.append(Connector(cname, kind, etree.QName(typed[0]).localname, unit or None))
    bindings = el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
    if len(bindings) > 1:
        raise RockisoError(f"{_where(path, el)}: one ParameterBinding per component is supported "
                           f"(libcosim applies only the first)")
    for b in bindings:
        src = b.get("source")
        if not src:
            raise RockisoError(f"{_where(path, b)}: inline ParameterValues are not supported: bind a "
                               f"resources/<component>.ssv file with source=")
        if b.get("prefix"):
            raise RockisoError(f"{_where(path, b)}: prefix is not supported")
        ssv_path = _source_path(path, root_dir, b, src, confined)
        if not ssv_path.is_file():
            raise RockisoError(f"{_where(path, b)}: parameter file {src} does not exist ({ssv_path})")
        comp.parameters = {n: replace(p, origin=f"<ssv:Parameter name=\"{n}\"> of {src}")
                           for n, p in read_parameter_set(ssv_path).items()}
        comp.parameter_file = src
        for p in comp.parameters.values():
            con = comp.connector(p.name)
            if con is None or con.kind != "parameter":
                raise RockisoError(f"{ssv_path}: parameter '{p.name}' has no <ssd:Connector "
                                   f"name=\"{p.name}\" kind=\"parameter\"> in component '{name}' of {path}")
            if con.type != p.type:
                raise RockisoError(f"{ssv_path}: parameter '{p.name}' is {p.type} but its connector in "
                                   f"{path} is {con.type}")
    return comp


def _source_path(path: Path, root_dir: Path, el, source: str, confined: bool) -> Path:
    """The file a ``source`` names, relative to the scenario folder; inside it for an .ssp."""
    try:
        return resolve_source(root_dir, source, confined)
    except ValueError as exc:
        raise RockisoError(f"{_where(path, el)}: source {exc}") from None


def _read_connection(path: Path, el, comps: dict[str, Component]) -> Connection:
    a = {k: el.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector")}
    if not all(a.values()):
        raise RockisoError(f"{_where(path, el)}: a connection needs startElement, startConnector, "
                           f"endElement and endConnector (connections to the system boundary are not "
                           f"supported)")
    transforms = [c for c in el if isinstance(c.tag, str) and etree.QName(c).localname.endswith("Transformation")]
    factor, offset = 1.0, 0.0
    for t in transforms:
        if t.tag != _q("ssc", "LinearTransformation") or len(transforms) > 1:
            raise RockisoError(f"{_where(path, el)}: only one <ssc:LinearTransformation> is supported on a "
                               f"connection (no mapping transformations)")
        factor = _float_attr(path, t, "factor", 1.0)
        offset = _float_attr(path, t, "offset", 0.0)
    suppress_text = el.get("suppressUnitConversion", "false")
    if suppress_text not in ("true", "false", "1", "0"):
        raise RockisoError(f"{_where(path, el)}: suppressUnitConversion=\"{suppress_text}\": expected true "
                           f"or false")
    for side, want in (("start", ("output", "inout")), ("end", ("input", "inout"))):
        cname = a[f"{side}Element"]
        comp = comps.get(cname)
        if comp is None:
            raise RockisoError(f"{_where(path, el)}: unknown component '{cname}'; the components are "
                               f"{', '.join(comps)}")
        con = comp.connector(a[f"{side}Connector"])
        if con is None:
            raise RockisoError(f"{_where(path, el)}: component '{cname}' declares no connector "
                               f"'{a[side + 'Connector']}'; add <ssd:Connector name=\"{a[side + 'Connector']}\" "
                               f"kind=\"{want[0]}\">")
        if con.kind not in want:
            raise RockisoError(f"{_where(path, el)}: connector {cname}.{con.name} is kind=\"{con.kind}\"; "
                               f"the {side} of a connection must be an {want[0]}")
    sc = comps[a["startElement"]].connector(a["startConnector"])
    ec = comps[a["endElement"]].connector(a["endConnector"])
    if sc.type != ec.type:
        raise RockisoError(f"{_where(path, el)}: connects {sc.type} {a['startElement']}.{a['startConnector']} to "
                           f"{ec.type} {a['endElement']}.{a['endConnector']}: the types must match")
    if transforms and sc.type != "Real":
        raise RockisoError(f"{_where(path, el)}: a LinearTransformation needs Real connectors, not {sc.type}")
    return Connection(a["startElement"], a["startConnector"], a["endElement"], a["endConnector"],
                      factor, offset, suppress_text in ("true", "1"), bool(transforms))


def _copy(scn: Scenario) -> Scenario:
    new = scn.copy()
    new.units = dict(scn.units)
    return new


def _read_kept(root_dir: Path, name_hint: str) -> Scenario:
    """:func:`_read_ssd` of a folder, read again only when a file it read changed (see _READ).
    A scenario that fails to read is never kept: its error comes again from a new read."""
    key = (os.path.abspath(root_dir), name_hint)
    with _READ_LOCK:
        kept = _READ.get(key)
    if kept is not None:
        files, sigs, scn = kept
        if signatures(files) == sigs:
            return _copy(scn)
    _parsed.files = []
    try:
        scn = _read_ssd(root_dir, name_hint)
        files = tuple(_parsed.files)
    finally:
        _parsed.files = None
    sigs = signatures(files)
    if all_trusted(sigs):
        with _READ_LOCK:
            _READ[key] = (files, sigs, _copy(scn))
            while len(_READ) > 64:
                del _READ[next(iter(_READ))]
    return scn


def read_scenario(path: str | os.PathLike) -> Scenario:
    """Read a scenario folder (with SystemStructure.ssd), an .ssd file, or an .ssp archive.

    An .ssp is checked member by member and against the unpacked-size limit before it is unpacked
    into a temporary folder (:mod:`rockiso.scenario.archive`); every ``source`` it names must lie
    inside it. A folder's sources are resolved against the folder."""
    path = Path(path)
    if path.is_file() and path.suffix == ".ssp":
        tmp = TempFolder("rockiso-ssp-")  # locked: a killed run's copy goes at the next read
        try:
            extract_archive(path, tmp.name)
            if not (Path(tmp.name) / SSD_NAME).is_file():
                raise RockisoError(f"{path}: the archive has no {SSD_NAME} at its root")
            scn = _read_ssd(Path(tmp.name), path.stem, confined=True)
        except RockisoError as exc:
            tmp.cleanup()
            raise RockisoError(in_archive(str(exc), tmp.name, path)) from None
        except BaseException:
            tmp.cleanup()
            raise
        scn.unpacked = tmp
    elif path.is_file() and path.suffix == ".ssd":
        scn = _read_kept(path.parent, path.parent.name)
    elif path.is_dir():
        if not (path / SSD_NAME).is_file():
            raise RockisoError(f"{path}: not a scenario folder: it has no {SSD_NAME}")
        scn = _read_kept(path, path.name)
    else:
        raise RockisoError(f"{path}: no such scenario folder, .ssd or .ssp file")
    scn.origin = path
    return scn
