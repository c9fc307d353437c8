"""Bind a scenario to FMUs: find each component's FMU, check the scenario against its modelDescription,
apply ``--set`` overrides.

FMUs are known only through their modelDescription here (the architecture flows physics -> FMU ->
scenario -> engine, never back). A component's ``source="resources/<Model>.fmu"`` resolves to:

1. the file inside the scenario, for an ``.ssp`` archive (self-contained by definition);
2. else the built FMU with modelIdentifier ``<Model>`` that the caller hands in (``fmus``:
   rockiso.run.prepare builds the project's FMUs first, ``rockiso.build.built_fmus``); binding
   itself never builds;
3. else a file ``resources/<Model>.fmu`` inside the scenario folder (third-party FMUs).

Data files. A String parameter of a project FMU (one rockiso builds) whose value is a plain file
name of the scenario's ``resources/`` folder (e.g. SeaWave's ``rao_file = "roll_rao.csv"``, from the
.ssv or ``--set``) makes that component's FMU a build carrying the file in its own ``resources/``
under the same name (:func:`rockiso.build.build_fmu`, ``data=``; cached by content): the FMU reads it
there, as any FMI host would run it, and an export or a libcosim run carries it inside the FMU.
"""
from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from fmpy.model_description import ModelDescription, ScalarVariable, read_model_description

from .errors import RockisoError
from .memo import FileMemo
from .scenario import (BASE_UNITS, Component, Connector, Parameter, Scenario, parse_set,
                       parse_value)
from .scenario.archive import check_fmu_archive, resolve_source
from .scenario.values import int32_problem
from .fmu_src.units import parse_unit

__all__ = ["BoundComponent", "BoundScenario", "BASE_ANGLE_INPUT", "bind", "resolve_fmus", "fmi_version"]

_KIND_CAUSALITY = {"input": ("input",), "output": ("output",), "parameter": ("parameter",),
                   "calculatedParameter": ("calculatedParameter",), "inout": ("input", "output")}


@dataclass
class BoundComponent:
    component: Component
    fmu: Path
    md: ModelDescription
    variables: dict[str, ScalarVariable]

    @property
    def name(self) -> str:
        return self.component.name

    def outputs(self) -> list[ScalarVariable]:
        return [v for v in self.md.modelVariables if v.causality == "output"]


#: The isolator's input for the base (deck) angle: the output connected to it is the reference
#: against which the platform's reduction is measured.
BASE_ANGLE_INPUT = "theta"


@dataclass
class BoundScenario:
    """A scenario checked against its FMUs (:func:`bind`). :meth:`with_sets` and
    :meth:`with_experiment` give changed copies without binding again: the FMUs are not resolved
    and no modelDescription is read a second time (a sweep binds its scenario once per process)."""

    scenario: Scenario
    components: list[BoundComponent] = field(default_factory=list)
    #: the ``component.parameter=value`` texts applied over the scenario's own parameters, in order
    sets: tuple[str, ...] = ()
    #: where a component's build with its data files goes (rockiso.run.prepare; None: the default)
    fmu_dir: Path | None = None

    def component(self, name: str) -> BoundComponent:
        return next(c for c in self.components if c.name == name)

    def use_fmu(self, name: str, fmu: Path) -> None:
        """Bind the component ``name`` to another build of its FMU (one carrying its data files),
        checked as :func:`bind` checks it."""
        i = next(k for k, c in enumerate(self.components) if c.name == name)
        self.components[i] = _check_component(self.scenario, self.components[i].component, fmu)

    def _on(self, scn: Scenario) -> "BoundScenario":
        return BoundScenario(scn, [replace(c, component=scn.component(c.name)) for c in self.components],
                             self.sets, self.fmu_dir)

    def copy(self) -> "BoundScenario":
        """A copy whose parameters can be changed without changing this one."""
        return self._on(self.scenario.copy())

    def with_experiment(self, stop_time: float | None = None, step: float | None = None) -> "BoundScenario":
        """This scenario with another stop time or communication step (None: unchanged)."""
        return self._on(self.scenario.with_experiment(stop_time, step))

    def with_sets(self, sets: list[str] | tuple[str, ...]) -> "BoundScenario":
        """A copy with ``component.parameter=value`` texts applied, checked as :func:`bind` checks
        them (the same messages)."""
        sets = tuple(sets)
        for text in sets:  # syntax first, as bind
            parse_set(text)
        new = self.copy()
        try:
            for text in sets:
                _apply_set(new, text)
        except RockisoError as exc:
            if not new.scenario.is_archive:
                raise
            raise RockisoError(new.scenario.in_origin(str(exc))) from None
        new.sets = self.sets + sets
        return new

    def output_units(self) -> dict[str, str]:
        """``component.output`` -> unit, for every output that declares one."""
        units = {}
        for c in self.components:
            for v in c.outputs():
                unit = getattr(v, "unit", None) or (getattr(v.declaredType, "unit", None)
                                                    if v.declaredType else None)
                if unit:
                    units[f"{c.name}.{v.name}"] = unit
        return units

    def base_angle_output(self) -> str | None:
        """The ``component.output`` connected to an input named :data:`BASE_ANGLE_INPUT`, if any."""
        for c in self.scenario.connections:
            if c.end_connector == BASE_ANGLE_INPUT:
                return f"{c.start_element}.{c.start_connector}"
        return None


def resolve_fmus(scn: Scenario, fmus: Mapping[str, os.PathLike] | None = None) -> dict[str, Path]:
    """component name -> FMU path (see the module docstring for the order)."""
    archive = scn.is_archive
    built = {k: Path(v) for k, v in (fmus or {}).items()}
    result = {}
    for comp in scn.components:
        local = _local_source(scn, comp)
        if archive:
            if local is None or not local.is_file():
                raise RockisoError(f"{scn.origin}: component '{comp.name}': the archive has no "
                                   f"{comp.source} (missing FMU)")
            result[comp.name] = local
            continue
        if comp.model_identifier in built and Path(built[comp.model_identifier]).is_file():
            result[comp.name] = Path(built[comp.model_identifier])
        elif local is not None and local.is_file():
            result[comp.name] = local
        else:
            have = ", ".join(sorted(built)) or "none"
            raise RockisoError(f"{scn.ssd_path}: <ssd:Component name=\"{comp.name}\" source=\"{comp.source}\">: "
                               f"missing FMU: no built FMU with modelIdentifier '{comp.model_identifier}' "
                               f"(built: {have}) and no file {local}")
    return result


def _local_source(scn: Scenario, comp: Component) -> Path | None:
    """The file ``comp.source`` names in the scenario folder (inside it for an .ssp), as the reader
    checked it; again here for scenarios built in code."""
    if scn.root is None:
        return None
    try:
        return resolve_source(scn.root, comp.source, confined=scn.is_archive)
    except ValueError as exc:
        raise RockisoError(f"{scn.ssd_path}: <ssd:Component name=\"{comp.name}\" source=\"{comp.source}\">: "
                           f"source {exc}") from None


def _describe(v: ScalarVariable) -> str:
    return f"{v.causality} {v.type}"


def _names(md: ModelDescription, causality: str) -> str:
    names = [v.name for v in md.modelVariables if v.causality == causality]
    return ", ".join(names) if names else "none"


def _out_of_range(v: ScalarVariable, value) -> str | None:
    """Why ``value`` is outside the variable's declared min/max, or None (before any FMU runs, so
    that both engines, and an export, reject it in the same words)."""
    if v.type not in ("Real", "Integer") or isinstance(value, bool):
        return None
    if v.type == "Integer":
        why = int32_problem(int(value)) if float(value) == int(value) else "not an integer"
        if why:
            return f"{v.name} = {value!r} is out of range: {why}"
    lo = None if v.min is None else float(v.min)
    hi = None if v.max is None else float(v.max)
    if (lo is None or value >= lo) and (hi is None or value <= hi):
        return None
    unit = f" {v.unit}" if getattr(v, "unit", None) else ""
    if lo is not None and hi is not None:
        valid = f"{lo:g}{unit} <= {v.name} <= {hi:g}{unit}"
    elif lo is not None:
        valid = f"{v.name} >= {lo:g}{unit}"
    else:
        valid = f"{v.name} <= {hi:g}{unit}"
    return f"{v.name} = {value!r}{unit} is out of range: valid is {valid}"


#: FMI 3.0 type names -> the SSP 1.0 (and FMI 2.0) names scenarios and the engines use. SSP 1.0
#: connectors and .ssv parameters know Real, Integer, Boolean, String and Enumeration only; an FMI 3.0
#: variable of another type (Float32, Int8, UInt64, Binary, Clock, ...) keeps its name and is refused
#: where a scenario names it ("declared Real, X.fmu has Float32").
FMI3_SSP_TYPES = {"Float64": "Real", "Int32": "Integer"}


def ssp_view(md: ModelDescription) -> ModelDescription:
    """``md`` as the scenario sees it: for an FMI 3.0 FMU a copy whose variables carry the SSP type
    names (Float64 -> Real, Int32 -> Integer); ``fmiVersion`` says what the FMU is (the engines'
    instance layer calls fmi3SetFloat64 for a "Real" of an FMI 3.0 FMU). An FMI 2.0 one as it is."""
    if not str(md.fmiVersion).startswith("3"):
        return md
    view = copy.copy(md)
    same = {}
    for v in md.modelVariables:
        c = copy.copy(v)
        c.type = FMI3_SSP_TYPES.get(v.type, v.type)
        same[id(v)] = c
    view.modelVariables = [same[id(v)] for v in md.modelVariables]
    for attr in ("outputs", "initialUnknowns", "derivatives", "eventIndicators"):
        unknowns = getattr(md, attr, None)
        if unknowns:
            copies = []
            for u in unknowns:
                cu = copy.copy(u)
                cu.variable = same.get(id(u.variable), u.variable)
                copies.append(cu)
            setattr(view, attr, copies)
    return view


def fmi_version(md: ModelDescription) -> int:
    """2 or 3: the FMI major version of a (bound) FMU."""
    return 3 if str(md.fmiVersion).startswith("3") else 2


# Read once per process while the file stays the same (rockiso.memo): every run binds again. The
# ModelDescription is shared between runs and must not be modified.
_model_description = FileMemo(lambda path: ssp_view(read_model_description(str(path), validate=False)))


def _check_archive_once(fmu: Path) -> bool:
    check_fmu_archive(fmu)  # raises for a bad member: nothing is memoised then
    return True


# An FMU's members are checked once per process while the file stays the same (rockiso.memo):
# every run binds its FMUs, and reading the zip's directory costs 2-5 ms per FMU.
_archive_checked = FileMemo(_check_archive_once)


def _check_component(scn: Scenario, comp: Component, fmu: Path) -> BoundComponent:
    _archive_checked(fmu)  # the engines unpack it: no member may lead outside their folder
    try:
        md = _model_description(fmu)
    except Exception as exc:
        raise RockisoError(f"{fmu}: cannot read the modelDescription of component '{comp.name}': {exc}") from None
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        raise RockisoError(f"{fmu}: component '{comp.name}' must be an FMI 2.0 or 3.0 co-simulation FMU "
                           f"(fmiVersion {md.fmiVersion}{'' if md.coSimulation else ', no CoSimulation'})")
    variables = {v.name: v for v in md.modelVariables}
    where = f"{scn.ssd_path}: <ssd:Component name=\"{comp.name}\">"
    ssv = (scn.root / comp.parameter_file) if comp.parameter_file and scn.root else f"component '{comp.name}'"
    for p in comp.parameters.values():
        v = variables.get(p.name)
        if v is None or v.causality != "parameter":
            raise RockisoError(f"{ssv}: <ssv:Parameter name=\"{p.name}\">: {fmu.name} (component "
                               f"'{comp.name}') has no parameter '{p.name}'; its parameters are "
                               f"{_names(md, 'parameter')}")
        if v.type != p.type:
            raise RockisoError(f"{ssv}: <ssv:Parameter name=\"{p.name}\">: given as {p.type}, {fmu.name} "
                               f"has {v.type}")
        why = _out_of_range(v, p.value)
        if why:
            raise RockisoError(f"{ssv}: <ssv:Parameter name=\"{p.name}\">: {why} ({fmu.name})")
    for con in comp.connectors:
        v = variables.get(con.name)
        if v is None:
            raise RockisoError(f"{where}: <ssd:Connector name=\"{con.name}\">: {fmu.name} has no variable "
                               f"'{con.name}'; its {con.kind}s are {_names(md, _KIND_CAUSALITY[con.kind][0])}")
        if v.causality not in _KIND_CAUSALITY[con.kind]:
            raise RockisoError(f"{where}: <ssd:Connector name=\"{con.name}\" kind=\"{con.kind}\">: in "
                               f"{fmu.name} it is a {_describe(v)}")
        if v.type != con.type:
            raise RockisoError(f"{where}: <ssd:Connector name=\"{con.name}\">: declared {con.type}, "
                               f"{fmu.name} has {v.type}")
    return BoundComponent(comp, fmu, md, variables)


# ------------------------------------------------------------------------------------ units
# rockiso's engines pass values unconverted (libcosim does too), so a connection must join equal
# units, or declare its conversion (scenarios/README.md, "Units and conversions").

def _variable_unit(v: ScalarVariable) -> str | None:
    unit = getattr(v, "unit", None) or (getattr(v.declaredType, "unit", None) if v.declaredType else None)
    return unit or None


def _unit_definition(name: str, scn: Scenario, md: ModelDescription) -> tuple[tuple[int, ...], float, float] | None:
    """(exponents over BASE_UNITS, factor, offset) of the unit ``name``: from the SSD's <ssd:Units>,
    else the FMU's <UnitDefinitions>, else rockiso's unit algebra (SI symbols such as deg, rad/s2);
    None when nothing defines it."""
    if name in scn.units:
        u = scn.units[name]
        return u.exponents, u.factor, u.offset
    for u in md.unitDefinitions or ():
        if u.name == name and u.baseUnit is not None:
            b = u.baseUnit
            return (tuple(int(getattr(b, k) or 0) for k in BASE_UNITS), float(b.factor or 1.0),
                    float(b.offset or 0.0))

    try:
        exps, factor = parse_unit(name)
    except ValueError:
        return None
    return exps, factor, 0.0


def _conversion(a: str, da, b: str, db) -> str:
    """'1 deg = 0.0174533 rad' for two units of the same dimension."""
    fa, oa = da[1], da[2]
    fb, ob = db[1], db[2]
    factor = fa / fb
    offset = (oa - ob) / fb
    text = f"1 {a} = {factor:.6g} {b}"
    if offset:
        text += f" (x {b} = {factor:.6g} x {a} {'+' if offset > 0 else '-'} {abs(offset):.6g})"
    return text


def _connector_units(bound: BoundScenario) -> dict[tuple[str, str], str | None]:
    """(component, connector) -> the unit a connector's values are in, after checking that a unit
    the connector declares is the FMU variable's own (rockiso converts nothing between them)."""
    scn = bound.scenario
    units: dict[tuple[str, str], str | None] = {}
    for bc in bound.components:
        for con in bc.component.connectors:
            v = bc.variables[con.name]
            fmu_unit = _variable_unit(v)
            unit = fmu_unit
            if con.unit is not None and con.unit != fmu_unit:
                where = (f"{scn.ssd_path}: <ssd:Connector name=\"{con.name}\"> of component "
                         f"'{bc.name}'")
                dc = _unit_definition(con.unit, scn, bc.md)
                dv = _unit_definition(fmu_unit, scn, bc.md) if fmu_unit else None
                if fmu_unit is None:
                    raise RockisoError(f"{where}: unit=\"{con.unit}\", but {bc.fmu.name}'s {con.name} has no "
                                       f"unit: leave the connector's unit out")
                if dc is None or dv is None or dc != dv:
                    same_dim = dc is not None and dv is not None and dc[0] == dv[0]
                    how = f" ({_conversion(con.unit, dc, fmu_unit, dv)})" if same_dim else \
                        (" (a different quantity)" if dc is not None and dv is not None else "")
                    raise RockisoError(f"{where}: unit=\"{con.unit}\", but {bc.fmu.name}'s {con.name} is in "
                                       f"{fmu_unit}{how}; rockiso does not convert between a connector and "
                                       f"its variable: declare unit=\"{fmu_unit}\" (and any conversion on "
                                       f"the connection)")
            units[(bc.name, con.name)] = unit
    return units


def _check_connection_units(bound: BoundScenario) -> None:
    scn = bound.scenario
    units = _connector_units(bound)
    for conn in scn.connections:
        a = units.get((conn.start_element, conn.start_connector))
        b = units.get((conn.end_element, conn.end_connector))
        if a is None or b is None:
            continue  # an end without a unit: nothing to check against
        sa = bound.component(conn.start_element)
        sb = bound.component(conn.end_element)
        da = _unit_definition(a, scn, sa.md)
        db = _unit_definition(b, scn, sb.md)
        where = (f"{scn.ssd_path}: <ssd:Connection startElement=\"{conn.start_element}\" startConnector="
                 f"\"{conn.start_connector}\" endElement=\"{conn.end_element}\" endConnector="
                 f"\"{conn.end_connector}\">: {conn.start_element}.{conn.start_connector} [{a}] -> "
                 f"{conn.end_element}.{conn.end_connector} [{b}]")
        if a == b or (da is not None and da == db):
            continue  # equal units (a LinearTransformation, if any, is a gain and an offset)
        if da is None or db is None:
            unknown = a if da is None else b
            raise RockisoError(f"{where}: unit '{unknown}' is not defined (neither in <ssd:Units> nor in the "
                               f"FMU), so the units cannot be compared: define it in <ssd:Units>")
        if da[0] != db[0]:
            raise RockisoError(f"{where}: the units measure different quantities ({a} is not convertible "
                               f"to {b}): connect an output of the input's quantity")
        factor = da[1] / db[1]
        offset = (da[2] - db[2]) / db[1]
        declared = (f'suppressUnitConversion="true" with <ssc:LinearTransformation factor="{factor!r}" '
                    f'offset="{offset!r}"/>')
        if not (conn.suppress_unit_conversion and conn.transformed):
            raise RockisoError(f"{where}: different units, {_conversion(a, da, b, db)}; rockiso's engines do "
                               f"not convert units by themselves: declare the conversion on the connection "
                               f"({declared})")
        if not (math.isclose(conn.factor, factor, rel_tol=1e-9) and
                math.isclose(conn.offset, offset, rel_tol=1e-9, abs_tol=1e-12 * max(1.0, abs(offset)))):
            raise RockisoError(f"{where}: the declared conversion factor=\"{conn.factor!r}\" offset="
                               f"\"{conn.offset!r}\" is not {_conversion(a, da, b, db)}: declare {declared}")


def _apply_set(bound: BoundScenario, text: str) -> None:
    cname, pname, vtext = parse_set(text)
    names = [c.name for c in bound.components]
    if cname not in names:
        raise RockisoError(f"--set {text!r}: unknown component '{cname}'; the components are "
                           f"{', '.join(names)}")
    bc = bound.component(cname)
    v = bc.variables.get(pname)
    if v is None or v.causality != "parameter":
        what = f"has no parameter '{pname}'" if v is None else f"has '{pname}' as an {v.causality}, not a parameter"
        raise RockisoError(f"--set {text!r}: {bc.fmu.name} (component '{cname}') {what}; its parameters are "
                           f"{_names(bc.md, 'parameter')}")
    try:
        value = parse_value(v.type, vtext)
    except ValueError as exc:
        raise RockisoError(f"--set {text!r}: {vtext!r} is {exc} ({cname}.{pname} is {v.type})") from None
    why = _out_of_range(v, value)
    if why:
        raise RockisoError(f"--set {text!r}: {why} ({bc.fmu.name}, component '{cname}')")
    comp = bc.component
    comp.parameters[pname] = Parameter(pname, v.type, value, origin=f"--set {text}")
    if comp.connector(pname) is None:
        comp.connectors.append(Connector(pname, "parameter", v.type))
    if comp.parameter_file is None:
        comp.parameter_file = comp.ssv_path


def bind(scn: Scenario, sets: list[str] | tuple[str, ...] = (),
         fmus: Mapping[str, os.PathLike] | None = None) -> BoundScenario:
    """Resolve the FMUs (``fmus``: modelIdentifier -> built FMU, as rockiso.run.prepare builds them),
    check the scenario against them and apply ``component.parameter=value`` sets. Nothing is built
    here: the data files a component names are packed into its FMU by rockiso.run.prepare.

    The scenario is copied: the caller's object is not modified.
    """
    for text in sets:  # syntax first: no FMU needs to be built to reject a malformed --set
        parse_set(text)
    scn = scn.copy()
    try:
        paths = resolve_fmus(scn, fmus)
        bound = BoundScenario(scn, [_check_component(scn, c, paths[c.name]) for c in scn.components])
        _check_connection_units(bound)
        for text in sets:
            _apply_set(bound, text)
    except RockisoError as exc:
        if not scn.is_archive:
            raise
        raise RockisoError(scn.in_origin(str(exc))) from None
    bound.sets = tuple(sets)
    return bound
