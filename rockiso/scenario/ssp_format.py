"""The SSP 1.0 vocabulary rockiso reads and writes: namespaces, file names, the types and kinds of
the portable subset (see docs/scenarios.md for why this subset)."""
from __future__ import annotations

import re

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    # OMSimulator's own annotation namespace, as OMSimulator writes it
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
    # rockiso's annotation on an exported SSD: the scenario's and components' own names
    "rockiso": "urn:rockiso:ssp:names:1",
    # rockiso's annotation asking for an error-controlled step (--step auto)
    "rockisostep": "urn:rockiso:ssp:adaptive-step:1",
}
SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
OSP_ANNOTATION = "com.opensimulationplatform"
OMS_ANNOTATION = "org.openmodelica"  # OMSimulator: the system's kind and step (oms:SimulationInformation)
NAMES_ANNOTATION = "org.rockiso.names"  # an export's identifier names -> the scenario's own names
#: The DefaultExperiment annotation asking for an error-controlled step (``--step auto``):
#: ``<ssc:Annotation type="org.rockiso.adaptivestep"><rockisostep:AdaptiveStep tolerance="1e-5"/>``;
#: the FixedStepAlgorithm's baseStepSize is then the output grid.
STEP_ANNOTATION = "org.rockiso.adaptivestep"
PARAMETER_SET_NAME = "rockiso"  # one ParameterSet name throughout (Ecos applies sets by name)
TYPES = ("Real", "Integer", "Boolean", "String")
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


def is_identifier(name: str) -> bool:
    """A name every SSP tool takes for a model, system or component: an ASCII letter, then ASCII
    letters, digits and ``_`` (OMSimulator refuses others, e.g. ``sea-state-5``: "not a valid ident")."""
    return bool(_IDENTIFIER.match(name))


def identifier(name: str, taken: set[str] = frozenset()) -> str:
    """``name`` made an identifier (:func:`is_identifier`): every other character becomes ``_``, a
    leading non-letter gets an ``x`` before it; a number is appended while it is in ``taken``
    (compared ignoring case)."""
    base = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not base[:1].isascii() or not base[:1].isalpha():
        base = "x" + base
    out, n = base, 2
    while out.lower() in {t.lower() for t in taken}:
        out, n = f"{base}_{n}", n + 1
    return out
