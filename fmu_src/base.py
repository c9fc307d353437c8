"""The base slave of every rockiso FMU: the FMI-generic behaviour, once for all FMUs.

A slave subclasses :class:`RockisoSlave`, declares its variables in ``__init__`` (from the parameter
specs of ``rockiso.models``: :meth:`RockisoSlave.declare_parameters`) and implements
:meth:`RockisoSlave.initialize` (after the parameters are validated) and :meth:`RockisoSlave.step`
(one communication step, inputs already checked). The parts it is made of:

- :mod:`.variables` -- variables from the specs, with their type and range checked in the setter and
  again at fmi2ExitInitializationMode;
- :mod:`.fmi_states` -- the FMI state machine: a call outside its states is refused with a message
  naming the call and the state (a fixed parameter set after initialization, an output set at all,
  fmi2DoStep before initialization or after fmi2Terminate);
- :mod:`.model_description` -- units, ranges, InitialUnknowns and a content GUID in the
  modelDescription;
- :mod:`.pythonfmu_compat` -- the workarounds of pythonfmu's behaviour (exception texts, its double
  release after an exception, plumbing attributes);
- here: FMU state get/set/serialize and the step's input checks (a non-finite input or step is
  discarded with fmi2Discard, so no NaN reaches an output).

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import math
import pickle
import sys
from abc import abstractmethod
from typing import Any, Iterable

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from ..models.validation import ParameterError, check_value
from . import model_description
from .fmi_states import FmiStateMachine, UsageError
from .pythonfmu_compat import PLUMBING, keep_alive_after_exception, report
from .units import DIMENSIONLESS
from .variables import CAST, VarInfo, fmi_variable, spec_variables

# Instance attributes that are FMI plumbing, not simulation state.
_NOT_STATE = PLUMBING | {"info", "_inputs", "_input_names"}


def _build_hash() -> str | None:
    """The content hash the builder wrote into the bundled package (None when run from source)."""
    top = sys.modules.get(__name__.partition(".")[0])
    return getattr(top, "BUILD_HASH", None)


class RockisoSlave(Fmi2Slave):
    """Base slave: subclasses declare variables, then implement ``initialize`` and ``step``."""

    author = "rockiso contributors"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.info: dict[str, VarInfo] = {}
        self._inputs: list[VarInfo] = []
        self._input_names: tuple[str, ...] = ()
        self._fmi = FmiStateMachine()
        self.start_time = 0.0  # fmi2SetupExperiment's startTime

    @property
    def initialized(self) -> bool:
        """Past fmi2ExitInitializationMode."""
        return self._fmi.initialized

    # ----------------------------------------------------------------- declaring variables
    def declare(self, info: VarInfo, value: Any) -> None:
        """Register one variable; ``value`` is its start value (parameters, inputs) or initial value."""
        name = info.name
        if name in self.info:
            raise ValueError(f"variable {name!r} declared twice")
        setattr(self, name, CAST[info.kind](value))
        self.info[name] = info
        if info.causality == "parameter":
            setter = lambda v, i=info: self._set_parameter(i, v)  # noqa: E731
        elif info.causality == "input":
            setter = lambda v, i=info: self._set_input(i, v)  # noqa: E731
            self._inputs.append(info)
            self._input_names = tuple(i.name for i in self._inputs if i.kind == "real")
        else:
            setter = lambda v, i=info: self._reject_set(i, v, "it is an output")  # noqa: E731
        self.register_variable(fmi_variable(info, setter), nested=False)

    def declare_parameters(self, params_type: type, exclude: Iterable[str] = (),
                           tunable: Iterable[str] = (), defaults: dict[str, Any] | None = None) -> None:
        """Declare one parameter per spec field of the dataclass ``params_type``."""
        for info, default in spec_variables(params_type, exclude, tunable, defaults):
            self.declare(info, default)

    def declare_parameter(self, name: str, default: Any, unit: str, description: str,
                          lo: float | None = None, hi: float | None = None, lo_open: bool = False,
                          hi_open: bool = False, kind: str = "real", tunable: bool = False) -> None:
        self.declare(VarInfo(name, kind, "parameter", unit, description, lo, hi, lo_open, hi_open,
                             tunable), default)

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
        """Log an exception so its text reaches the importer, once."""
        report(self, exc, status, quiet=(ParameterError, UsageError))

    def _fail(self, exc: BaseException) -> None:
        """Report an exception about to leave an FMI callback (pythonfmu turns it into fmi2Fatal)."""
        self.report(exc)
        keep_alive_after_exception(self)

    def _guarded(self, fn, *args):
        try:
            return fn(*args)
        except BaseException as exc:  # KeyboardInterrupt too: pythonfmu's release bug hits any exception
            self._fail(exc)
            raise

    def _require(self, call: str) -> None:
        """Refuse ``call`` (UsageError, reported) unless the state machine allows it now."""
        if not self._fmi.allows(call):
            exc = UsageError(self._fmi.why_not(call))
            self.report(exc)
            raise exc

    def _reject_set(self, info: VarInfo, value: Any, why: str) -> None:
        u = f" {info.unit}" if info.unit not in DIMENSIONLESS else ""
        exc = UsageError(f"{info.name} cannot be set to {value!r}{u}: {why}")
        self.report(exc)
        raise exc

    # ----------------------------------------------------------------- setters
    def _set_parameter(self, info: VarInfo, value: Any) -> None:
        call = "set tunable parameter" if info.tunable else "set fixed parameter"
        if not self._fmi.allows(call):
            self._reject_set(info, value, "it is a fixed parameter, settable only before "
                                          "fmi2ExitInitializationMode (or after fmi2Reset)"
                             if not info.tunable else self._fmi.why_not(call))
        try:
            info.check(value)
        except ParameterError as exc:
            self.report(exc)
            raise
        setattr(self, info.name, CAST[info.kind](value))
        if self.initialized:
            self.parameters_changed()

    def _set_input(self, info: VarInfo, value: Any) -> None:
        # Inputs are checked when they are used (do_step): a non-finite value there is a discarded
        # step, not a fatal call (see do_step).
        setattr(self, info.name, CAST[info.kind](value))

    # ----------------------------------------------------------------- FMI callbacks
    # Every callback pythonfmu makes goes through _guarded (see pythonfmu_compat, 1).
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        def run():
            self._require("fmi2SetupExperiment")
            check_value("startTime", start_time, unit="s")
            self.start_time = float(start_time)
        return self._guarded(run)

    def enter_initialization_mode(self):
        def run():
            self._require("fmi2EnterInitializationMode")
            self._fmi.done("fmi2EnterInitializationMode")
        return self._guarded(run)

    def exit_initialization_mode(self) -> None:
        def run():
            self._require("fmi2ExitInitializationMode")
            for info in self.info.values():
                if info.causality == "parameter":
                    info.check(getattr(self, info.name))
            self.initialize()
            self._fmi.done("fmi2ExitInitializationMode")
        self._guarded(run)

    def terminate(self):
        def run():
            self._require("fmi2Terminate")
            self._fmi.done("fmi2Terminate")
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
        if self._fmi.in_initialization:
            self._refresh_initial_outputs()
        return self._guarded(super().get_real, vrs)

    def get_integer(self, vrs):
        return self._guarded(super().get_integer, vrs)

    def get_boolean(self, vrs):
        return self._guarded(super().get_boolean, vrs)

    def get_string(self, vrs):
        return self._guarded(super().get_string, vrs)

    def _refresh_initial_outputs(self) -> None:
        # FMI 2 lets an importer read outputs in initialization mode after setting inputs (that is
        # how masters propagate initial values): recompute them. An incomplete or inconsistent set of
        # parameters (a cross-field check half-way through setting them) keeps the last outputs; the
        # error is reported at fmi2ExitInitializationMode, where it belongs.
        try:
            self.initialize()
        except Exception:
            pass

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._guarded(self._require, "fmi2DoStep")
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
        return bool(self._guarded(self.step, current_time, step_size))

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
        """pythonfmu's modelDescription completed by :mod:`.model_description` (build time only)."""
        root = super().to_xml(model_options)
        outputs = [i + 1 for i, name in enumerate(v.name for v in self.vars.values())
                   if self.info[name].causality == "output"]
        return model_description.complete(
            root, self.info, {n: getattr(self, n) for n in self.info}, outputs, self.modelName,
            _build_hash() or f"source:{type(self).__module__}")
