"""SSP 1.0 scenarios: read, check, override and write the portable subset.

A scenario is a folder with ``SystemStructure.ssd`` and ``resources/<component>.ssv`` (or the same tree
zipped as ``.ssp``). Only the subset that fmpy, libcosim and Ecos all load is accepted (see
``shared/notes/cosim-ssp.md``): one flat ``<ssd:System>``, FMU components, Real/Integer/Boolean/String
connectors, plain connections, one ``.ssv`` parameter binding per component, a DefaultExperiment with
the OSP ``FixedStepAlgorithm`` annotation giving the step. Everything else is rejected with an error
that names the file, the element (with its line) and the problem.

This module knows nothing of FMUs' contents; :mod:`rockiso.binding` checks a scenario against the
modelDescriptions of the FMUs it uses.
"""
from __future__ import annotations

import copy
import math
import os
import re
import tempfile
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

from lxml import etree

from .errors import RockisoError

__all__ = [
    "NS", "Parameter", "Connector", "Component", "Connection", "Scenario",
    "read_scenario", "write_scenario", "scenarios_dir", "find_scenario", "list_scenarios",
    "parse_set", "format_value",
]

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
OSP_ANNOTATION = "com.opensimulationplatform"
PARAMETER_SET_NAME = "rockiso"  # one ParameterSet name throughout (Ecos applies sets by name)
TYPES = ("Real", "Integer", "Boolean", "String")
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")


@dataclass(frozen=True)
class Parameter:
    """One value of a ``.ssv`` parameter set; ``value`` is float, int, bool or str by ``type``."""

    name: str
    type: str
    value: float | int | bool | str
    description: str = ""
    origin: str = field(default="", compare=False)  # where the value came from, for messages


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str
    type: str


@dataclass
class Component:
    name: str
    source: str                       # as written in the SSD, e.g. "resources/SeaWave.fmu"
    connectors: list[Connector] = field(default_factory=list)
    parameters: dict[str, Parameter] = field(default_factory=dict)
    parameter_file: str | None = None  # as written, e.g. "resources/wave.ssv"
    description: str = ""

    @property
    def model_identifier(self) -> str:
        """The FMU's name without directory and ``.fmu``: the key into the built FMUs."""
        return Path(self.source).stem

    def connector(self, name: str) -> Connector | None:
        return next((c for c in self.connectors if c.name == name), None)


@dataclass(frozen=True)
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str

    def __str__(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class Scenario:
    """A parsed scenario. ``root`` is the folder that holds SystemStructure.ssd (for an .ssp, the
    temporary folder it was unpacked into); ``origin`` is what the user named."""

    name: str
    components: list[Component]
    connections: list[Connection]
    start_time: float = 0.0
    stop_time: float = 10.0
    step_size: float = 0.01
    description: str = ""
    root: Path | None = None
    origin: Path | None = None
    _tmp: object = field(default=None, repr=False, compare=False)

    def component(self, name: str) -> Component | None:
        return next((c for c in self.components if c.name == name), None)

    @property
    def ssd_path(self) -> Path:
        return (self.root or Path(".")) / SSD_NAME

    def copy(self) -> "Scenario":
        new = copy.deepcopy(replace(self, _tmp=None))
        new._tmp = self._tmp  # keep an unpacked .ssp alive as long as any copy lives
        return new

    @property
    def n_steps(self) -> int:
        return steps_for(self.start_time, self.stop_time, self.step_size)

    def with_experiment(self, stop_time: float | None = None, step_size: float | None = None) -> "Scenario":
        new = self.copy()
        if step_size is not None:
            if not (math.isfinite(step_size) and step_size > 0):
                raise RockisoError(f"--step {step_size!r}: the step must be a positive number of seconds")
            new.step_size = float(step_size)
        if stop_time is not None:
            if not (math.isfinite(stop_time) and stop_time > new.start_time):
                raise RockisoError(f"--stop-time {stop_time!r}: must be a number of seconds after the "
                                   f"start time {new.start_time:g} s")
            new.stop_time = float(stop_time)
        try:
            steps_for(new.start_time, new.stop_time, new.step_size)  # checks the grid
        except RockisoError as exc:
            given = " ".join(f"{opt} {v!r}" for opt, v in (("--stop-time", stop_time), ("--step", step_size))
                             if v is not None)
            raise RockisoError(f"{given}: {exc}") from None
        return new


def steps_for(start: float, stop: float, step: float) -> int:
    """Number of macro steps; the stop time must sit on the grid start + n*step (to 1e-9 relative)."""
    n = round((stop - start) / step)
    if n < 1 or abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise RockisoError(f"stop time {stop:g} s is not start time {start:g} s plus a whole number of "
                           f"steps of {step:g} s")
    return int(n)


# ------------------------------------------------------------------------------------------- reading

def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _where(path: Path, el) -> str:
    tag = etree.QName(el).localname
    prefix = next((p for p, uri in NS.items() if uri == etree.QName(el).namespace), "?")
    attrs = " ".join(f'{k}="{v}"' for k, v in el.attrib.items() if k in ("name", "source", "startElement",
                                                                          "startConnector", "endElement",
                                                                          "endConnector", "kind"))
    return f"{path}: line {el.sourceline}: <{prefix}:{tag}{' ' + attrs if attrs else ''}>"


def _parse_xml(path: Path, what: str):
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
        value = float(text)
    except ValueError:
        raise RockisoError(f"{_where(path, el)}: {name}=\"{text}\" is not a number") from None
    if not math.isfinite(value):
        raise RockisoError(f"{_where(path, el)}: {name}=\"{text}\" is not finite")
    return value


def parse_value(type_: str, text: str) -> float | int | bool | str:
    """Parse an XML/CLI literal for an SSP/FMI type; raises ValueError with a reason."""
    if type_ == "Real":
        try:
            v = float(text)
        except ValueError:
            raise ValueError("not a finite number") from None
        if not math.isfinite(v):
            raise ValueError("not a finite number")
        return v
    if type_ == "Integer":
        t = text.strip()
        if not re.fullmatch(r"[+-]?\d+", t):
            raise ValueError("not an integer")
        return int(t)
    if type_ == "Boolean":
        t = text.strip().lower()
        if t in ("true", "1"):
            return True
        if t in ("false", "0"):
            return False
        raise ValueError("not a boolean (true, false, 1 or 0)")
    return text


def format_value(type_: str, value) -> str:
    if type_ == "Real":
        return repr(float(value))
    if type_ == "Integer":
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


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


def _read_ssd(root_dir: Path, name_hint: str) -> Scenario:
    path = root_dir / SSD_NAME
    root = _parse_xml(path, "system structure")
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise RockisoError(f"{path}: the root element is <{etree.QName(root).localname}>, expected "
                           f"<ssd:SystemStructureDescription> in namespace {NS['ssd']}")
    if root.get("version") not in ("1.0", "2.0"):
        raise RockisoError(f"{_where(path, root)}: version=\"{root.get('version')}\": expected \"1.0\"")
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
        components.append(_read_component(path, root_dir, el))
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

    start, stop, step = 0.0, None, None
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        start = _float_attr(path, exp, "startTime", 0.0)
        stop = _float_attr(path, exp, "stopTime")
        for algo in exp.iterfind("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS):
            step = _float_attr(path, algo, "baseStepSize")
            if step is not None and step <= 0:
                raise RockisoError(f"{_where(path, algo)}: baseStepSize must be > 0")
    if stop is None:
        raise RockisoError(f"{path}: <ssd:DefaultExperiment stopTime=...> is missing")
    if step is None:
        raise RockisoError(f"{path}: the step is missing: add <ssc:Annotation type=\"{OSP_ANNOTATION}\">"
                           f"<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize=\"0.01\"/> to the "
                           f"DefaultExperiment")
    scn = Scenario(name=root.get("name") or name_hint, components=components, connections=connections,
                   start_time=start, stop_time=stop, step_size=step,
                   description=system.get("description", "") or root.get("description", ""),
                   root=root_dir)
    try:
        steps_for(start, stop, step)
    except RockisoError as exc:
        raise RockisoError(f"{_where(path, exp)}: {exc}") from None
    return scn


def _read_component(path: Path, root_dir: Path, el) -> Component:
    name = el.get("name")
    if not name or "." in name:
        raise RockisoError(f"{_where(path, el)}: a component needs a name without dots")
    type_ = el.get("type", FMU_TYPE)
    if type_ != FMU_TYPE:
        raise RockisoError(f"{_where(path, el)}: type=\"{type_}\": only FMUs ({FMU_TYPE}) are supported")
    source = el.get("source")
    if not source or not source.endswith(".fmu"):
        raise RockisoError(f"{_where(path, el)}: source=\"{source}\": expected resources/<Model>.fmu")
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
        comp.connectors.append(Connector(cname, kind, etree.QName(typed[0]).localname))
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
        ssv_path = root_dir / src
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


def _read_connection(path: Path, el, comps: dict[str, Component]) -> Connection:
    a = {k: el.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector")}
    if not all(a.values()):
        raise RockisoError(f"{_where(path, el)}: a connection needs startElement, startConnector, "
                           f"endElement and endConnector (connections to the system boundary are not "
                           f"supported)")
    if any(isinstance(c.tag, str) and etree.QName(c).localname.endswith("Transformation") for c in el):
        raise RockisoError(f"{_where(path, el)}: connection transformations are not supported (libcosim "
                           f"only)")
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
    return Connection(a["startElement"], a["startConnector"], a["endElement"], a["endConnector"])


def in_archive(message: str, unpacked: str, archive: os.PathLike) -> str:
    """A message about a file of an unpacked .ssp names it inside the archive (``x.ssp/resources/a.ssv``)
    rather than in the temporary folder the archive was unpacked into."""
    return message.replace(unpacked.rstrip(os.sep) + os.sep, f"{archive}{os.sep}").replace(unpacked, str(archive))


def read_scenario(path: str | os.PathLike) -> Scenario:
    """Read a scenario folder (with SystemStructure.ssd), an .ssd file, or an .ssp archive."""
    path = Path(path)
    if path.is_file() and path.suffix == ".ssp":
        tmp = tempfile.TemporaryDirectory(prefix="rockiso-ssp-")
        try:
            with zipfile.ZipFile(path) as z:
                for member in z.namelist():
                    target = (Path(tmp.name) / member).resolve()
                    if not str(target).startswith(str(Path(tmp.name).resolve())):
                        raise RockisoError(f"{path}: member {member} points outside the archive")
                z.extractall(tmp.name)
        except zipfile.BadZipFile:
            tmp.cleanup()
            raise RockisoError(f"{path}: not a valid .ssp (zip) archive") from None
        if not (Path(tmp.name) / SSD_NAME).is_file():
            tmp.cleanup()
            raise RockisoError(f"{path}: the archive has no {SSD_NAME} at its root")
        try:
            scn = _read_ssd(Path(tmp.name), path.stem)
        except RockisoError as exc:
            tmp.cleanup()
            raise RockisoError(in_archive(str(exc), tmp.name, path)) from None
        scn._tmp = tmp
    elif path.is_file() and path.suffix == ".ssd":
        scn = _read_ssd(path.parent, path.parent.name)
    elif path.is_dir():
        if not (path / SSD_NAME).is_file():
            raise RockisoError(f"{path}: not a scenario folder: it has no {SSD_NAME}")
        scn = _read_ssd(path, path.name)
    else:
        raise RockisoError(f"{path}: no such scenario folder, .ssd or .ssp file")
    scn.origin = path
    return scn


# ------------------------------------------------------------------------------------------- writing

def _ssd_tree(scn: Scenario) -> etree._Element:
    E = etree.Element
    root = E(_q("ssd", "SystemStructureDescription"), nsmap={k: NS[k] for k in ("ssd", "ssc", "osp")},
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
                etree.SubElement(x, _q("ssc", con.type))
        if comp.parameters:
            pb = etree.SubElement(cel, _q("ssd", "ParameterBindings"))
            etree.SubElement(pb, _q("ssd", "ParameterBinding"),
                             source=comp.parameter_file or f"resources/{comp.name}.ssv")
    if scn.connections:
        conns = etree.SubElement(system, _q("ssd", "Connections"))
        for c in scn.connections:
            etree.SubElement(conns, _q("ssd", "Connection"), startElement=c.start_element,
                             startConnector=c.start_connector, endElement=c.end_element,
                             endConnector=c.end_connector)
    exp = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(float(scn.start_time)),
                           stopTime=repr(float(scn.stop_time)))
    ann = etree.SubElement(etree.SubElement(exp, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                           type=OSP_ANNOTATION)
    algo = etree.SubElement(ann, _q("osp", "Algorithm"))
    etree.SubElement(algo, _q("osp", "FixedStepAlgorithm"), baseStepSize=repr(float(scn.step_size)),
                     numWorkerThreads="0")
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


def scenario_files(scn: Scenario) -> dict[str, bytes]:
    """The scenario's files (relative path -> bytes): SystemStructure.ssd and resources/*.ssv."""
    files = {SSD_NAME: _xml_bytes(_ssd_tree(scn))}
    for comp in scn.components:
        if comp.parameters:
            files[comp.parameter_file or f"resources/{comp.name}.ssv"] = _xml_bytes(_ssv_tree(comp))
    return files


def write_scenario(scn: Scenario, folder: str | os.PathLike) -> Path:
    """Write the scenario as a folder (no FMUs): SystemStructure.ssd and resources/<component>.ssv."""
    from .results import atomic_write_bytes

    folder = Path(folder)
    for rel, data in scenario_files(scn).items():
        atomic_write_bytes(folder / rel, data)
    return folder


# ---------------------------------------------------------------------------------------- overrides

_SET_RE = re.compile(r"^([A-Za-z_][\w-]*)\.([A-Za-z_][\w.\[\]]*)=(.*)$")


def parse_set(text: str) -> tuple[str, str, str]:
    """Split ``component.parameter=value``; raise RockisoError for anything else."""
    m = _SET_RE.match(text.strip())
    if not m or not m.group(3).strip():
        raise RockisoError(f"--set {text!r}: expected component.parameter=value, e.g. --set isolator.k=150")
    return m.group(1), m.group(2), m.group(3).strip()


# ------------------------------------------------------------------------------------ scenarios dir

def scenarios_dir() -> Path:
    """The folder holding the project's scenarios.

    ``$ROCKISO_SCENARIOS`` if set; else ``scenarios/`` of the repository checkout this package was
    imported from; else the copy shipped inside the package (``rockiso/scenarios``) if any.
    """
    env = os.environ.get("ROCKISO_SCENARIOS")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent
    for cand in (here.parent / "scenarios", here / "scenarios"):
        if cand.is_dir() and any(cand.glob(f"*/{SSD_NAME}")):
            return cand
    raise RockisoError(f"cannot find the scenarios folder: looked for {here.parent / 'scenarios'} (a "
                       f"repository checkout) and {here / 'scenarios'}; set ROCKISO_SCENARIOS or pass a "
                       f"scenario folder or .ssp path")


def list_scenarios() -> list[Path]:
    return sorted(p.parent for p in scenarios_dir().glob(f"*/{SSD_NAME}"))


def find_scenario(spec: str) -> Path:
    """A scenario name under scenarios/, or a path to a folder, .ssd or .ssp."""
    p = Path(spec)
    if p.exists() or os.sep in spec or spec.endswith((".ssp", ".ssd")):
        return p
    base = scenarios_dir()
    cand = base / spec
    if (cand / SSD_NAME).is_file():
        return cand
    names = ", ".join(x.name for x in list_scenarios())
    raise RockisoError(f"unknown scenario '{spec}': not a folder or .ssp, and not one of {names} "
                       f"(in {base})")
