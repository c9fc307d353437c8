"""What the modelDescription.xml of a rockiso FMU holds beyond what pythonfmu 0.7.0 writes.

pythonfmu's ``Fmi2Slave.to_xml`` (called only at build time) writes the variables with name,
causality, variability, description and start. :func:`complete` adds, in the order of the FMI 2.0
schema:

- a GUID derived from the build's content hash (equal sources, equal modelDescription);
- ``unit``, ``min`` and ``max`` on every variable that has them, and ``<UnitDefinitions>``;
- ``start`` values written with ``repr`` (pythonfmu's ``%.16g`` does not round-trip a double) and
  no ``start`` on calculated outputs;
- ``<InitialUnknowns>`` (fmpy's validator requires them), and ``dependencies=""`` on the outputs:
  a communication step's outputs never depend on the inputs set at the same communication point.
"""
from __future__ import annotations

import sys
import uuid
from typing import Any, Mapping
from xml.etree.ElementTree import Element, SubElement

from .units import DIMENSIONLESS, base_unit_attributes
from .variables import VarInfo


def build_hash() -> str | None:
    """The content hash the builder wrote into the bundled package (None when run from source)."""
    top = sys.modules.get(__name__.partition(".")[0])
    return getattr(top, "BUILD_HASH", None)


def guid(model_name: str, build: str) -> str:
    """The FMU's GUID: a UUID5 of the model name and the build's content hash."""
    return "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"rockiso:{model_name}:{build}")


def complete(root: Element, info: Mapping[str, VarInfo], values: Mapping[str, Any],
             output_indices: list[int], model_name: str, build: str) -> Element:
    """Complete pythonfmu's ``root`` in place (see the module docstring) and return it.

    ``info`` and ``values`` map variable names to their records and current (start) values;
    ``output_indices`` are the 1-based indices of the outputs in ``<ModelVariables>``.
    """
    root.set("guid", guid(model_name, build))
    units: set[str] = set()
    for sv in root.find("ModelVariables"):
        var = info.get(sv.get("name"))
        if var is None:
            continue
        typed = sv[0]
        if var.kind == "real" and var.unit not in DIMENSIONLESS:
            units.add(var.unit)
            typed.set("unit", var.unit)
        if var.kind != "boolean":
            fmt = repr if var.kind == "real" else (lambda v: str(int(v)))
            for attr, bound in (("min", var.lo), ("max", var.hi)):
                if bound is not None:
                    typed.set(attr, fmt(float(bound) if var.kind == "real" else bound))
        if var.causality == "output":
            typed.attrib.pop("start", None)
        elif var.kind == "real":
            typed.set("start", repr(float(values[var.name])))

    if units:
        node = Element("UnitDefinitions")
        for name in sorted(units):
            unit = SubElement(node, "Unit", name=name)
            base = base_unit_attributes(name)
            if base is not None:
                SubElement(unit, "BaseUnit", base)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, node)

    if output_indices:
        structure = root.find("ModelStructure")
        # A communication step's outputs come from the state and the inputs of earlier communication
        # points, never from the inputs set at the same point: no direct feedthrough, so an importer
        # must not see an algebraic loop through a rockiso FMU (dependencies="" says so; absent, it
        # means "depends on every input").
        for unknown in structure.find("Outputs").iter("Unknown"):
            unknown.set("dependencies", "")
        # In initialization mode the outputs do follow the inputs (the slave recomputes them when
        # they are read): InitialUnknowns keep the default, "depends on everything".
        initial = SubElement(structure, "InitialUnknowns")
        for index in output_indices:
            SubElement(initial, "Unknown", index=str(index))
    return root


def complete_fmi3(root: Element, info: Mapping[str, VarInfo], values: Mapping[str, Any],
                  model_name: str, build: str) -> Element:
    """Complete pythonfmu3's FMI 3.0 ``root`` in place, as :func:`complete` does for FMI 2.0, and
    return it: the instantiation token from the build's content hash; ``unit``, ``min`` and ``max``
    (pythonfmu3's Float64 writes a unit but no range) and ``<UnitDefinitions>`` with base units;
    ``start`` written with ``repr`` and none on calculated outputs; ``dependencies=""`` on the
    outputs (no direct feedthrough; pythonfmu3 writes the InitialUnknowns itself). Variables not in
    ``info`` (the independent ``time``) keep what pythonfmu3 wrote, their unit declared too."""
    root.set("instantiationToken", guid(model_name, build))
    units: set[str] = set()
    for typed in root.find("ModelVariables"):
        var = info.get(typed.get("name"))
        if var is None:
            if typed.get("unit"):
                units.add(typed.get("unit"))
            continue
        if var.kind == "real" and var.unit not in DIMENSIONLESS:
            units.add(var.unit)
            typed.set("unit", var.unit)
        if var.kind != "boolean" and var.kind != "string":
            fmt = repr if var.kind == "real" else (lambda v: str(int(v)))
            for attr, bound in (("min", var.lo), ("max", var.hi)):
                if bound is not None:
                    typed.set(attr, fmt(float(bound) if var.kind == "real" else bound))
        if var.causality == "output":
            typed.attrib.pop("start", None)
        elif var.kind == "real":
            typed.set("start", repr(float(values[var.name])))

    old = root.find("UnitDefinitions")
    if old is not None:
        root.remove(old)
    if units:
        node = Element("UnitDefinitions")
        for name in sorted(units):
            unit = SubElement(node, "Unit", name=name)
            base = base_unit_attributes(name)
            if base is not None:
                SubElement(unit, "BaseUnit", base)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, node)

    # no direct feedthrough (see complete)
    for output in root.find("ModelStructure").iter("Output"):
        output.set("dependencies", "")
    return root
