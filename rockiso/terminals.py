"""FMI 3.0 terminals of the FMI 3.0 builds: ``terminalsAndIcons/terminalsAndIcons.xml``.

FMI 3.0 (section 2.4.9) lets an FMU group variables that belong together into terminals, which an
importer connects as one (a "plug" terminal: member by member, by member name). Our FMUs exchange
rocking motion as three variables, an angle ``x`` [rad], its rate ``x_dot`` [rad/s] and its
acceleration ``x_ddot`` [rad/s2]; wiring them one by one is where a user swaps a rate and an angle.
Each such triple of inputs or of outputs becomes one terminal ``x_motion`` of kind
:data:`TERMINAL_KIND` with members ``angle``, ``angular_velocity`` and ``angular_acceleration``, so an
FMI 3.0 tool that knows terminals joins SeaWave's deck motion to QzsIsolator's base, and its
platform motion to TiltSensor, in one connection each (the connections every scenario of ours
makes). The terminals are derived from the FMU's modelDescription only (names, causalities, units),
the same facts OSP-IS's variable groups come from (:mod:`rockiso.osp`).
"""
from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement, tostring

__all__ = ["TERMINAL_KIND", "MEMBERS", "motion_terminals", "terminals_bytes", "PATH"]

#: where FMI 3.0 puts the file inside the FMU
PATH = "terminalsAndIcons/terminalsAndIcons.xml"
TERMINAL_KIND = "org.rockiso.RockingMotion"
#: (member name, variable-name suffix, unit), in member order
MEMBERS = (("angle", "", "rad"), ("angular_velocity", "_dot", "rad/s"),
           ("angular_acceleration", "_ddot", "rad/s2"))


def _unit(v) -> str | None:
    return getattr(v, "unit", None) or (getattr(v.declaredType, "unit", None) if v.declaredType else None)


def motion_terminals(md) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """``[(terminal name, causality, [(member name, variable name), ...]), ...]``: every angle
    ``x`` whose rate ``x_dot`` and acceleration ``x_ddot`` are variables of the same causality
    (input or output) and type, each in its member's unit."""
    variables = {v.name: v for v in md.modelVariables}
    out = []
    for v in md.modelVariables:
        if v.causality not in ("input", "output") or _unit(v) != "rad":
            continue
        members = []
        for member, suffix, unit in MEMBERS:
            w = variables.get(v.name + suffix)
            if w is None or w.causality != v.causality or w.type != v.type or _unit(w) != unit:
                break
            members.append((member, w.name))
        if len(members) == len(MEMBERS):
            out.append((f"{v.name}_motion", v.causality, members))
    return out


def terminals_bytes(md) -> bytes:
    """The FMU's terminalsAndIcons.xml (FMI 3.0's fmi3TerminalsAndIcons.xsd)."""
    root = Element("fmiTerminalsAndIcons", fmiVersion="3.0")
    found = motion_terminals(md)
    terminals = SubElement(root, "Terminals") if found else None  # (never empty: the schema)
    for name, causality, members in found:
        what = "in" if causality == "input" else "out"
        t = SubElement(terminals, "Terminal", name=name, matchingRule="plug", terminalKind=TERMINAL_KIND,
                       description=f"rocking motion {what}: angle [rad], angular velocity [rad/s], "
                                   f"angular acceleration [rad/s2]")
        for member, variable in members:
            SubElement(t, "TerminalMemberVariable", variableName=variable, memberName=member,
                       variableKind="signal")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root) + b"\n"
