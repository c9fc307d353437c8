"""The FMI-version layer: the one module of the slaves that knows whether it runs as FMI 2.0 or 3.0.

The same slaves (``fmu_src/<Model>/rockiso_*.py``) and the same base slave build both FMI 2.0 FMUs
(pythonfmu 0.7.0) and FMI 3.0 FMUs (pythonfmu3 0.3.4). The builder writes ``FMI_VERSION = 3`` into
the bundled package's ``__init__.py`` (``rockiso_<hash>/__init__.py``) of an FMI 3.0 build; anything
else (an FMI 2.0 build, the sources imported as ``rockiso.fmu_src``) is FMI 2.0. This module then
imports the matching framework under neutral names, so that nothing else imports pythonfmu or
pythonfmu3 (an FMI 3.0 FMU runs where pythonfmu 0.7 is not installed, and the reverse):

=====================  ==========================  ==============================
name here              FMI 2.0 (pythonfmu)         FMI 3.0 (pythonfmu3)
=====================  ==========================  ==============================
Slave                  Fmi2Slave                   Fmi3Slave
Real, Integer          Real, Integer               Float64, Int32
Boolean, String        Boolean, String             Boolean, String
Int64, UInt64          (none: no variable is one)  Int64, UInt64
Status, Causality ...  Fmi2Status, Fmi2Causality   Fmi3Status, Fmi3Causality
=====================  ==========================  ==============================

The base slave's messages name FMI 2.0 calls (``fmi2SetReal``); :func:`call_names` rewrites them
into the FMI 3.0 calls of the same meaning in an FMI 3.0 build (``fmi3SetFloat64``), once, where a
message is logged.
"""
from __future__ import annotations

import re
import sys

#: 2 or 3: the FMI version of the FMU this module is bundled in (2 when run from the sources).
FMI_VERSION = int(getattr(sys.modules.get(__name__.partition(".")[0]), "FMI_VERSION", 2))

if FMI_VERSION == 3:
    from pythonfmu3 import Boolean, Float64 as Real, Int32 as Integer, String  # noqa: F401
    from pythonfmu3 import Fmi3Slave as Slave  # noqa: F401
    from pythonfmu3.default_experiment import DefaultExperiment  # noqa: F401
    from pythonfmu3.enums import (Fmi3Causality as Causality, Fmi3Initial as Initial,  # noqa: F401
                                  Fmi3Status as Status, Fmi3Variability as Variability)
    from pythonfmu3.fmi3slave import Fmi3StepResult as StepResult  # noqa: F401
    from pythonfmu3.variables import Int64, UInt64  # noqa: F401  (types the slaves declare none of)
    from ctypes import c_uint64 as uint64_value  # noqa: F401  (pythonfmu3 reads a UInt64 as its .value)
else:
    from pythonfmu import Boolean, Integer, Real, String  # noqa: F401
    from pythonfmu import Fmi2Slave as Slave  # noqa: F401
    from pythonfmu.default_experiment import DefaultExperiment  # noqa: F401
    from pythonfmu.enums import (Fmi2Causality as Causality, Fmi2Initial as Initial,  # noqa: F401
                                 Fmi2Status as Status, Fmi2Variability as Variability)
    StepResult = None

    class Int64:
        """FMI 2.0 has no 64-bit integers: no variable is one."""

    class UInt64:
        """FMI 2.0 has no 64-bit integers: no variable is one."""

    uint64_value = int

#: FMI 2.0 call -> the FMI 3.0 call of the same meaning (the rest: fmi2X -> fmi3X).
FMI3_CALLS = {
    "fmi2SetReal": "fmi3SetFloat64", "fmi2GetReal": "fmi3GetFloat64",
    "fmi2SetInteger": "fmi3SetInt32", "fmi2GetInteger": "fmi3GetInt32",
    "fmi2SetFloat64": "fmi3SetFloat64", "fmi2GetFloat64": "fmi3GetFloat64",
    "fmi2SetInt32": "fmi3SetInt32", "fmi2GetInt32": "fmi3GetInt32",
    "fmi2SetupExperiment": "fmi3EnterInitializationMode",
    "fmi2GetFMUstate": "fmi3GetFMUState", "fmi2SetFMUstate": "fmi3SetFMUState",
}
_FMI2_CALL = re.compile(r"\bfmi2(\w*)")


def call_names(text: str) -> str:
    """``text`` with its FMI 2.0 call names as this build's FMI version names them."""
    if FMI_VERSION == 2 or "fmi2" not in text:
        return text
    return _FMI2_CALL.sub(lambda m: FMI3_CALLS.get(m.group(0), "fmi3" + m.group(1)), text)
