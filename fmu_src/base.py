"""The FMI-generic part of every rockiso FMU: one base slave, bundled into each FMU.

A slave subclasses :class:`RockisoSlave`, declares its variables in ``__init__`` and implements
:meth:`RockisoSlave.initialize` (after the parameters are validated) and :meth:`RockisoSlave.step`
(one communication step, inputs already checked). This class adds, once for all FMUs:

- variables declared from a dataclass's ``spec`` metadata (unit, description, range, kind), with the
  range checked in the setter and again in ``exit_initialization_mode``;
- a ``to_xml`` that writes ``<UnitDefinitions>``, ``unit``/``min``/``max``, ``<InitialUnknowns>``,
  round-trip ``start`` values and a GUID derived from the build's content hash;
- FMU state get/set/serialize of the whole instance ``__dict__`` with pickle (bit-identical restart);
- error reporting that keeps the exception text: pythonfmu loses it if anything was logged earlier
  in the same call, so every callback logs the message itself, then re-raises (-> fmi2Fatal);
- ``do_step`` returning fmi2Discard (False) on a non-finite input or step, so no NaN reaches an output.
- FMI usage checks: a fixed parameter set after initialization, an output set at all, or fmi2DoStep
  before initialization or after fmi2Terminate is rejected (fmi2Fatal) with a message naming the variable and the value.

Imports are relative: the builder bundles this file as ``rockiso_<hash>/fmu_src/base.py``.
"""
from __future__ import annotations

import dataclasses
import math
import pickle
import sys
import traceback
import uuid
from abc import abstractmethod
from typing import Any, Iterable

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status, Fmi2Variability

from ..models.validation import ParameterError, check_value, describe_range

# Base SI units of FMI 2 <BaseUnit> and the derived ones our specs use, as exponent vectors
# (kg, m, s, A, K, mol, cd, rad) and a factor.
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS: dict[str, tuple[tuple[int, ...], float]] = {
    "kg": ((1, 0, 0, 0, 0, 0, 0, 0), 1.0),
    "g": ((1, 0, 0, 0, 0, 0, 0, 0), 1e-3),
    "m": ((0, 1, 0, 0, 0, 0, 0, 0), 1.0),
    "mm": ((0, 1, 0, 0, 0, 0, 0, 0), 1e-3),
    "s": ((0, 0, 1, 0, 0, 0, 0, 0), 1.0),
    "A": ((0, 0, 0, 1, 0, 0, 0, 0), 1.0),
    "K": ((0, 0, 0, 0, 1, 0, 0, 0), 1.0),
    "rad": ((0, 0, 0, 0, 0, 0, 0, 1), 1.0),
    "deg": ((0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180.0),
    "N": ((1, 1, -2, 0, 0, 0, 0, 0), 1.0),
    "Pa": ((1, -1, -2, 0, 0, 0, 0, 0), 1.0),
    "J": ((1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    "W": ((1, 2, -3, 0, 0, 0, 0, 0), 1.0),
    "Hz": ((0, 0, -1, 0, 0, 0, 0, 0), 1.0),
    "V": ((1, 2, -3, -1, 0, 0, 0, 0), 1.0),
}
DIMENSIONLESS = ("", "1", "-")
# Units with half-integer exponents (noise densities), which FMI 2's integer <BaseUnit> exponents
# cannot state: declared as a <Unit> without <BaseUnit>.
NO_BASE_UNIT = ("rad/sqrt(Hz)", "rad/sqrt(s)")


def parse_unit(unit: str) -> tuple[tuple[int, ...], float]:
    """Exponents over ``_BASE`` and factor of a unit like ``N.s/m``, ``kg.m2``, ``rad/s2``, ``m2/s^3``.

    Products are written with ``.`` or ``*``, one ``/`` at most, exponents as trailing digits or ``^n``.
    """
    exps = [0] * len(_BASE)
    factor = 1.0
    num, _, den = unit.partition("/")
    for part, sign in ((num, 1), (den, -1)):
        for token in part.replace("*", ".").split("."):
            if token in ("", "1"):
                continue
            sym = token.rstrip("0123456789^-")
            power = token[len(sym):].lstrip("^") or "1"
            if sym not in _SYMBOLS or not power.lstrip("-").isdigit():
                raise ValueError(f"unit {unit!r}: unknown symbol {token!r} (known: {', '.join(_SYMBOLS)})")
            base, f = _SYMBOLS[sym]
            p = sign * int(power)
            exps = [e + p * b for e, b in zip(exps, base)]
            factor *= f ** p
    return tuple(exps), factor


def _build_hash() -> str | None:
    """The content hash the builder wrote into the bundled package (None when run from source)."""
    top = sys.modules.get(__name__.partition(".")[0])
    return getattr(top, "BUILD_HASH", None)


@dataclasses.dataclass
class VarInfo:
    """What the FMI machinery needs to know about one declared variable."""

    name: str
    kind: str  # "real", "integer", "boolean"
    causality: str  # "parameter", "input", "output"
    unit: str = ""
    description: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def check(self, value: Any) -> None:
        if self.kind == "boolean":
            if value not in (0, 1, True, False):
                raise ParameterError(self.name, value, "true or false")
            return
        check_value(self.name, value, self.lo, self.hi, self.lo_open, self.hi_open, self.unit,
                    integer=self.kind == "integer")


class UsageError(RuntimeError):
    """An FMI call the FMU does not allow in its current state (reported without a traceback)."""


_TYPES = {"real": Real, "integer": Integer, "boolean": Boolean}
_CAST = {"real": float, "integer": int, "boolean": bool}
# See RockisoSlave._fatal.
_FATAL_KEEPALIVE: list = []
# Instance attributes that are FMI plumbing, not simulation state.
_NOT_STATE = frozenset({"vars", "log_queue", "instance_name", "resources", "visible", "info",
                        "_inputs", "_input_names", "_tunable"})


class RockisoSlave(Fmi2Slave):
    """Base slave: subclasses declare variables, then implement ``initialize`` and ``step``."""

    author = "rockiso contributors"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.info: dict[str, VarInfo] = {}
        self._inputs: list[VarInfo] = []
        self._tunable: set[str] = set()
        self.initialized = False
        self.in_initialization = False  # between fmi2EnterInitializationMode and ...Exit...
        self.terminated = False
        self.start_time = 0.0  # fmi2SetupExperiment's startTime

    # ----------------------------------------------------------------- declaring variables
    def declare(self, info: VarInfo, value: Any, tunable: bool = False) -> None:
        """Register one variable; ``value`` is its start value (parameters, inputs) or initial value."""
        name = info.name
        if name in self.info:
            raise ValueError(f"variable {name!r} declared twice")
        cast = _CAST[info.kind]
        setattr(self, name, cast(value))
        self.info[name] = info
        if info.causality == "parameter":
            if tunable:
                self._tunable.add(name)
            var = _TYPES[info.kind](
                name, causality=Fmi2Causality.parameter, description=info.description or None,
                variability=Fmi2Variability.tunable if tunable else Fmi2Variability.fixed,
                setter=lambda v, i=info: self._set_parameter(i, v))
        elif info.causality == "input":
            var = _TYPES[info.kind](
                name, causality=Fmi2Causality.input, description=info.description or None,
                variability=(Fmi2Variability.continuous if info.kind == "real"
                             else Fmi2Variability.discrete),
                setter=lambda v, n=name, c=cast: setattr(self, n, c(v)))
            self._inputs.append(info)
        elif info.causality == "output":
            var = _TYPES[info.kind](
                name, causality=Fmi2Causality.output, description=info.description or None,
                variability=(Fmi2Variability.continuous if info.kind == "real"
                             else Fmi2Variability.discrete),
                initial=Fmi2Initial.calculated,
                # without a setter pythonfmu would let fmi2SetReal overwrite the output
                setter=lambda v, i=info: self._reject_set(i, v, "it is an output"))
        else:
            raise ValueError(f"variable {name!r}: unsupported causality {info.causality!r}")
        self.register_variable(var, nested=False)
        self._input_names = tuple(i.name for i in self._inputs if i.kind == "real")

    def declare_parameters(self, params_type: type, exclude: Iterable[str] = (),
                           tunable: Iterable[str] = (), defaults: dict[str, Any] | None = None) -> None:
        """Declare one parameter per ``spec`` field of the dataclass ``params_type``."""
        exclude, tunable, defaults = set(exclude), set(tunable), defaults or {}
        for f in dataclasses.fields(params_type):
            m = f.metadata
            if not m or f.name in exclude:
                continue
            default = defaults.get(f.name, f.default)
            if default is dataclasses.MISSING:
                default = f.default_factory()  # type: ignore[misc]
            self.declare(VarInfo(f.name, m["kind"], "parameter", m["unit"], m["description"],
                                 m["lo"], m["hi"], m["lo_open"], m["hi_open"]),
                         default, tunable=f.name in tunable)

    def declare_parameter(self, name: str, default: Any, unit: str, description: str,
                          lo: float | None = None, hi: float | None = None, lo_open: bool = False,
                          hi_open: bool = False, kind: str = "real", tunable: bool = False) -> None:
        self.declare(VarInfo(name, kind, "parameter", unit, description, lo, hi, lo_open, hi_open),
                     default, tunable)

    def declare_input(self, name: str, start: Any, unit: str, description: str,
                      kind: str = "real") -> None:
        self.declare(VarInfo(name, kind, "input", unit, description), start)

    def declare_output(self, name: str, unit: str, description: str, kind: str = "real",
                       value: Any = 0) -> None:
        self.declare(VarInfo(name, kind, "output", unit, description), value)

    def parameter_values(self, names: Iterable[str] | None = None) -> dict[str, Any]:
        """Current values of the declared parameters (all, or the given names)."""
        if names is None:
            names = [n for n, i in self.info.items() if i.causality == "parameter"]
        return {n: getattr(self, n) for n in names}

    # ----------------------------------------------------------------- hooks for subclasses
    def initialize(self) -> None:
        """Set the outputs at the start time from the parameters and the current inputs.

        Called at the end of initialization mode, after every parameter passed its range check, and
        also whenever an importer reads an output during initialization mode (so that its
        initialization propagation sees outputs consistent with the inputs it has just set): it must
        be idempotent."""

    def parameters_changed(self) -> None:
        """Called when a tunable parameter is set after initialization."""

    @abstractmethod
    def step(self, current_time: float, step_size: float) -> bool:
        """Advance from ``current_time`` by ``step_size``; inputs are finite. Return False to discard."""

    # ----------------------------------------------------------------- errors
    def report(self, exc: BaseException, status: Fmi2Status = Fmi2Status.error) -> None:
        """Log an exception so its text reaches the importer (see the module docstring), once."""
        if getattr(exc, "_rockiso_reported", False):
            return
        try:
            exc._rockiso_reported = True  # type: ignore[attr-defined]
        except AttributeError:
            pass
        text = f"{self.modelName} {self.instance_name!r}: {exc}"
        if not isinstance(exc, (ParameterError, UsageError)):
            text += "\n" + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        self.log(text, status)

    def _reject_set(self, info: VarInfo, value: Any, why: str) -> None:
        u = f" {info.unit}" if info.unit not in DIMENSIONLESS else ""
        exc = UsageError(f"{info.name} cannot be set to {value!r}{u}: {why}")
        self.report(exc)
        raise exc

    def _set_parameter(self, info: VarInfo, value: Any) -> None:
        if self.initialized and info.name not in self._tunable:
            self._reject_set(info, value, "it is a fixed parameter, settable only before "
                                          "fmi2ExitInitializationMode (or after fmi2Reset)")
        try:
            info.check(value)
        except ParameterError as exc:
            self.report(exc)
            raise
        setattr(self, info.name, _CAST[info.kind](value))
        if self.initialized:
            self.parameters_changed()

    def _fatal(self, exc: BaseException) -> None:
        """Report an exception about to leave an FMI callback (pythonfmu turns it into fmi2Fatal).

        pythonfmu 0.7.0's wrapper then releases its references to the instance, its class and its
        log queue (``handle_py_exception`` -> ``cleanPyObject``) and releases them once more in
        fmi2FreeInstance; the second release frees live objects and the process crashes later, in
        the garbage collector (fmi2Reset releases the instance and queue once more). Two extra
        references each, held for the life of the process, cover both: a small leak per rejected
        call instead of a crash.
        """
        self.report(exc)
        for _ in range(2):  # two distinct tuples: two references to each object
            _FATAL_KEEPALIVE.append((self, type(self), self.log_queue))

    def _guarded(self, fn, *args):
        try:
            return fn(*args)
        except BaseException as exc:  # KeyboardInterrupt too: pythonfmu's release bug hits any exception
            self._fatal(exc)
            raise

    # Every callback pythonfmu makes goes through _guarded (see _fatal).
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        def run():
            check_value("startTime", start_time, unit="s")
            self.start_time = float(start_time)
        return self._guarded(run)

    def enter_initialization_mode(self):
        def run():
            self.in_initialization = True
        return self._guarded(run)

    def terminate(self):
        def run():
            self.terminated = True
        return self._guarded(run)

    def set_real(self, vrs, values):
        return self._guarded(super().set_real, vrs, values)

    def set_integer(self, vrs, values):
        return self._guarded(super().set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        return self._guarded(super().set_boolean, vrs, values)

    def set_string(self, vrs, values):
        return self._guarded(super().set_string, vrs, values)

    def get_real(self, vrs):
        if self.in_initialization:
            self._refresh_initial_outputs()
        return self._guarded(super().get_real, vrs)

    def _refresh_initial_outputs(self) -> None:
        # FMI 2 lets an importer read outputs in initialization mode after setting inputs (that is
        # how masters propagate initial values): recompute them. An incomplete or inconsistent set of
        # parameters (a cross-field check half-way through setting them) keeps the last outputs; the
        # error is reported at fmi2ExitInitializationMode, where it belongs.
        try:
            self.initialize()
        except Exception:
            pass

    def get_integer(self, vrs):
        return self._guarded(super().get_integer, vrs)

    def get_boolean(self, vrs):
        return self._guarded(super().get_boolean, vrs)

    def get_string(self, vrs):
        return self._guarded(super().get_string, vrs)

    def exit_initialization_mode(self) -> None:
        def run():
            for info in self.info.values():
                if info.causality == "parameter":
                    info.check(getattr(self, info.name))
            self.initialize()
            self.initialized = True
            self.in_initialization = False
        self._guarded(run)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self.initialized or self.terminated:
            exc = UsageError("fmi2DoStep called before fmi2ExitInitializationMode" if not self.initialized
                             else "fmi2DoStep called after fmi2Terminate (fmi2Reset first)")
            self._fatal(exc)
            raise exc
        for name in self._input_names:
            if not math.isfinite(getattr(self, name)):
                self.report(ParameterError(name, getattr(self, name), "a finite value",
                                           self.info[name].unit), Fmi2Status.discard)
                return False
        if not math.isfinite(current_time):
            self.report(ParameterError("currentCommunicationPoint", current_time, "a finite value",
                                       "s"), Fmi2Status.discard)
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self.report(ParameterError("step_size", step_size, "0 < step_size < inf", "s"),
                        Fmi2Status.discard)
            return False
        try:
            return bool(self.step(current_time, step_size))
        except BaseException as exc:  # see _guarded
            self._fatal(exc)
            raise

    # ----------------------------------------------------------------- FMU state
    def _get_fmu_state(self) -> bytes:
        # A pickle is a deep copy that stays valid however often it is restored.
        state = {k: v for k, v in self.__dict__.items() if k not in _NOT_STATE}
        return self._guarded(pickle.dumps, state, pickle.HIGHEST_PROTOCOL)

    def _set_fmu_state(self, state: bytes) -> None:
        self.__dict__.update(self._guarded(pickle.loads, state))

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return state

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> bytes:
        return bytes(state)

    # ----------------------------------------------------------------- modelDescription
    def to_xml(self, model_options: dict[str, str] = dict()):  # noqa: B006 (pythonfmu's signature)
        """pythonfmu's modelDescription plus what it lacks (called only at build time)."""
        from xml.etree.ElementTree import Element, SubElement

        root = super().to_xml(model_options)
        build = _build_hash() or f"source:{type(self).__module__}"
        root.set("guid", "{%s}" % uuid.uuid5(uuid.NAMESPACE_URL, f"rockiso:{self.modelName}:{build}"))

        units: dict[str, tuple[tuple[int, ...], float]] = {}
        for sv in root.find("ModelVariables"):
            info = self.info.get(sv.get("name"))
            if info is None:
                continue
            typed = sv[0]
            if info.kind == "real" and info.unit not in DIMENSIONLESS:
                units[info.unit] = None if info.unit in NO_BASE_UNIT else parse_unit(info.unit)
                typed.set("unit", info.unit)
            if info.kind != "boolean":
                fmt = repr if info.kind == "real" else (lambda v: str(int(v)))
                if info.lo is not None:
                    typed.set("min", fmt(float(info.lo) if info.kind == "real" else info.lo))
                if info.hi is not None:
                    typed.set("max", fmt(float(info.hi) if info.kind == "real" else info.hi))
            if info.causality == "output":
                typed.attrib.pop("start", None)
            elif info.kind == "real":  # pythonfmu writes %.16g, which does not round-trip a double
                typed.set("start", repr(float(getattr(self, info.name))))

        if units:
            node = Element("UnitDefinitions")
            for name in sorted(units):
                if units[name] is None:
                    SubElement(node, "Unit", name=name)
                    continue
                exps, factor = units[name]
                base = {b: str(e) for b, e in zip(_BASE, exps) if e}
                if factor != 1.0:
                    base["factor"] = repr(factor)
                SubElement(SubElement(node, "Unit", name=name), "BaseUnit", base)
            root.insert(list(root).index(root.find("CoSimulation")) + 1, node)

        structure = root.find("ModelStructure")
        outputs = [str(i + 1) for i, v in enumerate(self.vars.values())
                   if v.causality == Fmi2Causality.output]
        if outputs:
            # A communication step's outputs come from the state and the inputs of earlier
            # communication points, never from the inputs set at the same point: no direct
            # feedthrough, so an importer must not see an algebraic loop through a rockiso FMU
            # (dependencies="" says so; absent, it means "depends on every input").
            for unknown in structure.find("Outputs").iter("Unknown"):
                unknown.set("dependencies", "")
            # In initialization mode the outputs do follow the inputs (initialize() recomputes them):
            # InitialUnknowns keep the default, "depends on everything".
            initial = SubElement(structure, "InitialUnknowns")
            for index in outputs:
                SubElement(initial, "Unknown", index=index)
        return root
