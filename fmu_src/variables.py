"""FMU variables declared from the parameter specs of ``rockiso.models``.

A model's parameters are a frozen dataclass whose fields carry their unit, description, range and
kind in ``spec`` metadata (:func:`rockiso.models.validation.spec`). :func:`spec_variables` turns such a
dataclass into :class:`VarInfo` records, and :func:`fmi_variable` turns one record into the pythonfmu
variable that ``Fmi2Slave.register_variable`` takes. The modelDescription, the range checks in the
setters and the readme's variable table all come from the same records.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable, Iterator

from .fmi_layer import Boolean, Integer, Real, String
from .fmi_layer import Causality as Fmi2Causality, Initial as Fmi2Initial, Variability as Fmi2Variability

from ..models.validation import ParameterError, check_value, parameter_fields

KINDS = ("real", "integer", "boolean", "string")
CAUSALITIES = ("parameter", "input", "output")
_TYPES = {"real": Real, "integer": Integer, "boolean": Boolean, "string": String}
#: The Python type a variable's value is stored as.
CAST: dict[str, Callable[[Any], Any]] = {"real": float, "integer": int, "boolean": bool, "string": str}
#: The FMI type name of a kind (as in the modelDescription and SSP connectors).
FMI_TYPE = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}


@dataclasses.dataclass
class VarInfo:
    """What the FMI machinery needs to know about one declared variable."""

    name: str
    kind: str  # "real", "integer", "boolean", "string"
    causality: str  # "parameter", "input", "output"
    unit: str = ""
    description: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    tunable: bool = False  # parameters only: settable after initialization
    #: inputs and outputs: the largest magnitude that is a value of this variable (None: finite);
    #: from the unit by default (models.validation.MOTION_LIMITS: angles, rates, accelerations)
    limit: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"variable {self.name!r}: kind {self.kind!r} is not one of {KINDS}")
        if self.causality not in CAUSALITIES:
            raise ValueError(f"variable {self.name!r}: causality {self.causality!r} is not one of "
                             f"{CAUSALITIES}")

    def check(self, value: Any) -> None:
        """Raise ParameterError unless ``value`` is valid for this variable (type and range)."""
        if self.kind == "boolean":
            if value not in (0, 1, True, False):
                raise ParameterError(self.name, value, "true or false")
            return
        if self.kind == "string":
            if not isinstance(value, str):
                raise ParameterError(self.name, value, "a text (String)")
            return
        check_value(self.name, value, self.lo, self.hi, self.lo_open, self.hi_open, self.unit,
                    integer=self.kind == "integer")


def spec_variables(params_type: type, exclude: Iterable[str] = (), tunable: Iterable[str] = (),
                   defaults: dict[str, Any] | None = None) -> Iterator[tuple[VarInfo, Any]]:
    """(VarInfo, start value) of every parameter field of the dataclass ``params_type``."""
    exclude, tunable, defaults = set(exclude), set(tunable), defaults or {}
    for f in parameter_fields(params_type):
        if f.name in exclude:
            continue
        m = f.metadata
        default = defaults.get(f.name, f.default)
        if default is dataclasses.MISSING:
            default = f.default_factory()  # type: ignore[misc]
        yield (VarInfo(f.name, m["kind"], "parameter", m["unit"], m["description"], m["lo"], m["hi"],
                       m["lo_open"], m["hi_open"], tunable=f.name in tunable), default)


def fmi_variable(info: VarInfo, setter: Callable[[Any], None]):
    """The pythonfmu ScalarVariable of ``info``, writing through ``setter``.

    Every variable gets a setter, outputs too: without one pythonfmu lets fmi2SetReal overwrite an
    output (see :mod:`.pythonfmu_compat`); the base slave's setter rejects it instead.
    """
    description = info.description or None
    if info.causality == "parameter":
        return _TYPES[info.kind](
            info.name, causality=Fmi2Causality.parameter, description=description,
            variability=Fmi2Variability.tunable if info.tunable else Fmi2Variability.fixed,
            setter=setter)
    variability = Fmi2Variability.continuous if info.kind == "real" else Fmi2Variability.discrete
    if info.causality == "input":
        return _TYPES[info.kind](info.name, causality=Fmi2Causality.input, description=description,
                                 variability=variability, setter=setter)
    return _TYPES[info.kind](info.name, causality=Fmi2Causality.output, description=description,
                             variability=variability, initial=Fmi2Initial.calculated, setter=setter)
