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
- :mod:`.pythonfmu_compat` -- the workarounds of pythonfmu's behaviour (statuses, exception texts,
  its double release after an exception, plumbing attributes; the slaves' metaclass and log queue);
- :mod:`.slave_step` -- the step's checks (a non-finite input or step is discarded with
  fmi2Discard; a communication point that does not follow the previous step is refused; a step
  that fails numerically or leaves an output non-finite is discarded with the last finite outputs
  kept, so an FMU never returns a non-finite output with fmi2OK);
- :mod:`.slave_state` -- what an FMU state holds and how one given back is checked; :mod:`.fmu_state`
  its byte format (no pickle);
- :mod:`.thin_path` and :mod:`.compiled` -- the Real variables in memory the native loader reads,
  and the compiled step the FMU's binary carries;
- here: declaring the variables, the FMI callbacks and their statuses, the getters and setters.

Statuses. A rejected call (:data:`REFUSALS`: a value out of range or of the wrong type, an unknown
value reference, a call in the wrong state, state bytes that are not this FMU's) is logged with
fmi2Error. Under rockiso's native loader (Linux) the callback then returns normally and the loader
returns fmi2Error: the instance stays usable, as FMI 2.0 says. Without it (the win64 binary, or a
build without a C compiler) pythonfmu knows no fmi2Error, and the rejection is raised (fmi2Fatal).
Anything else raised is a bug: logged with its traceback, fmi2Fatal.

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import math
import sys
from abc import abstractmethod
from typing import Any, Callable, Iterable, Mapping

from . import fmi_layer
from .fmi_layer import Boolean, Integer, Real, String
from .fmi_layer import Slave as Fmi2Slave  # Fmi3Slave in an FMI 3.0 build (fmi_layer)
from .fmi_layer import Status as Fmi2Status  # Fmi3Status in an FMI 3.0 build

from ..models.validation import MAX_START_TIME_ABS, MOTION_LIMITS, check_value
from . import compiled, model_description
from .fmi_states import TIME_TOLERANCE, FmiState, FmiStateMachine, UsageError
from .fmu_state import StateValue
# finding_class: what each slave's module calls last, as base.finding_class (pythonfmu_compat, 15)
from .pythonfmu_compat import (DefinedOnce, LogQueueOwner, finding_class, found_class,  # noqa: F401
                               keep_alive_after_exception, native_loader_present, reference_module_globals,
                               release_path_entry, report)
from .slave_state import FmuStateSlave
from .slave_step import REFUSALS, SteppingSlave
from .thin_path import FAST_INPUT, FAST_READ, RealStore, ThinPath, install_slot
from .units import DIMENSIONLESS
from .variables import CAST, VarInfo, fmi_variable, spec_variables

# the value a refused getter reports, by FMI type
_MISSING = {Real: math.nan, Integer: 0, Boolean: False, String: "", fmi_layer.Int64: 0,
            fmi_layer.UInt64: fmi_layer.uint64_value(0)}


_CATEGORIES: dict = {}


def _category(slave, status: Fmi2Status) -> str:
    """pythonfmu's category of a message of ``status`` ("logStatusError", or "logAll" when the
    slave has no such category), one string object per value."""
    name = f"logStatus{status.name.capitalize()}"
    if name not in slave.log_categories:
        name = "logAll"
    return _CATEGORIES.setdefault(name, name)


def _magnitude(info: VarInfo) -> float:
    """The largest magnitude a Real input or output may have: its limit, else the largest float
    (so that ``-m <= v <= m`` is false exactly for NaN, infinities and values beyond the limit)."""
    return min(info.limit, sys.float_info.max) if info.limit is not None else sys.float_info.max




class RockisoSlave(SteppingSlave, FmuStateSlave, LogQueueOwner, Fmi2Slave, metaclass=DefinedOnce):
    """Base slave: subclasses declare variables, then implement ``initialize`` and ``step``."""

    author = "rockiso contributors"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        # the Real variables' values, by value reference, in memory the native loader reads (thin_path)
        self._reals = RealStore()
        super().__init__(**kwargs)
        if fmi_layer.FMI_VERSION == 3:
            # pythonfmu3's __init__ sets these instance attributes to None, hiding the slave's class
            # attributes (the modelDescription then lost its description and DefaultExperiment)
            for attr in ("author", "license", "description", "default_experiment", "version", "copyright"):
                value = getattr(type(self), attr, None)
                if value is not None:
                    setattr(self, attr, value)
        if fmi_layer.FMI_VERSION == 2:  # pythonfmu 0.7's findClass (pythonfmu3 imports the module once)
            reference_module_globals(self)  # pythonfmu_compat, 14
            found_class(type(self))  # pythonfmu_compat, 15
        # pythonfmu inserts the resources folder into sys.path at every fmi2Instantiate and never
        # takes it out (pythonfmu_compat, 12): keep one entry per folder
        release_path_entry(kwargs.get("resources"))
        self.info: dict[str, VarInfo] = {}
        self._inputs: list[VarInfo] = []
        self._input_names: tuple[str, ...] = ()
        # value reference -> name, for the per-step fast paths of get_real / set_real
        self._real_names: dict[int, str] = {}
        self._real_inputs: dict[int, str] = {}
        self._outputs: tuple[str, ...] = ()  # the Real outputs, checked finite after every step
        # (name, largest magnitude) of the Real inputs and outputs, checked at every step
        self._input_limits: tuple[tuple[str, float], ...] = ()
        self._output_limits: tuple[tuple[str, float], ...] = ()
        self._start: dict[str, Any] = {}  # the parameters' start values (to name those changed)
        self._value_references: dict[str, int] = {}
        self._fmi = FmiStateMachine()
        self.start_time = 0.0  # fmi2SetupExperiment's startTime
        self._own_states: dict[bytes, dict[str, StateValue]] = {}  # see _encode_state
        self.binary = compiled.own_binary(self)  # the FMU's native binary, loaded (None: none)
        self._loader = native_loader_present(self.binary)
        self._thin = ThinPath(self.binary if self._loader else None, self._reals, TIME_TOLERANCE)
        self.next_time = math.nan  # where the next fmi2DoStep must start (after initialization)
        if fmi_layer.FMI_VERSION == 3:
            # FMI 3.0 requires one independent variable (fmpy's validation refuses an FMU without
            # it); value reference 0, as in the FMI 3.0 reference FMUs
            self.register_variable(Real("time", causality=fmi_layer.Causality.independent,
                                        variability=fmi_layer.Variability.continuous,
                                        description="simulation time", unit="s",
                                        getter=self._time, setter=self._set_time), nested=False)

    def _time(self) -> float:
        """The independent variable of an FMI 3.0 build: the current communication point."""
        return self.next_time if math.isfinite(self.next_time) else self.start_time

    def _set_time(self, value: Any) -> None:
        # rockiso's native loader hands fmi3EnterInitializationMode's startTime over this way
        # (pythonfmu3 drops it; fmu_src/native_fmi3.c refuses a host's own write of time)
        if self._loader and self._fmi.state is FmiState.INSTANTIATED:
            check_value("startTime", value, -MAX_START_TIME_ABS, MAX_START_TIME_ABS, unit="s")
            self.start_time = float(value)
            return
        raise UsageError(f"time cannot be set to {value!r} s: it is the independent variable")

    @property
    def next_time(self) -> float:
        """Where the next fmi2DoStep must start (NaN before initialization); the native loader's
        thin path reads and advances the same number."""
        return self._thin.block.next_time

    @next_time.setter
    def next_time(self, value: float) -> None:
        self._thin.block.next_time = value

    def _sync_thin_path(self) -> None:
        """Tell the native loader what it may serve without Python now (thin_path): after every call
        that can change the FMI state or the slave's compiled step."""
        self._thin.sync(self._fmi.state is FmiState.STEP_COMPLETE, self.thin_step())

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
        if info.kind == "real":  # stored in self._reals by value reference (the next pythonfmu gives)
            vr = len(self.vars)
            install_slot(type(self), name, vr)
            self._reals.declare(vr, FAST_INPUT if info.causality == "input" else FAST_READ,
                                _magnitude(info) if info.causality != "parameter" else math.inf)
        setattr(self, name, CAST[info.kind](value))
        self.info[name] = info
        if info.causality == "parameter":
            self._start[name] = getattr(self, name)
            setter = lambda v, i=info: self._set_parameter(i, v)  # noqa: E731
        elif info.causality == "input":
            setter = lambda v, i=info: self._set_input(i, v)  # noqa: E731
            self._inputs.append(info)
            self._input_names = tuple(i.name for i in self._inputs if i.kind == "real")
            if info.kind == "real":
                self._input_limits += ((name, _magnitude(info)),)
        else:
            setter = lambda v, i=info: self._reject_set(i, v, "it is an output")  # noqa: E731
            if info.kind == "real":
                self._outputs += (name,)
                self._output_limits += ((name, _magnitude(info)),)
        var = fmi_variable(info, setter)
        self.register_variable(var, nested=False)
        self._value_references[name] = var.value_reference
        if info.kind == "real":
            self._real_names[var.value_reference] = name
            if info.causality == "input":
                self._real_inputs[var.value_reference] = name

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
                      kind: str = "real", limit: float | None = None) -> None:
        """An input; a Real one must be finite and, with ``limit`` or a unit of MOTION_LIMITS, within
        +-limit at every fmi2DoStep (else the step is discarded)."""
        self.declare(VarInfo(name, kind, "input", unit, description,
                             limit=limit if limit is not None else MOTION_LIMITS.get(unit)), start)

    def declare_output(self, name: str, unit: str, description: str, kind: str = "real",
                       value: Any = 0, limit: float | None = None) -> None:
        """An output; a Real one is checked like an input after every step (a step that leaves it
        non-finite or beyond its limit is discarded)."""
        self.declare(VarInfo(name, kind, "output", unit, description,
                             limit=limit if limit is not None else MOTION_LIMITS.get(unit)), value)

    def vrs(self, names: Iterable[str]) -> list[int]:
        """The value references of the declared variables ``names``."""
        return [self._value_references[n] for n in names]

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

    def thin_step(self):
        """The slave's compiled step for the native loader's thin path, as ``(address of an int
        step(void *kernel, double *values, const double *limits, double t, double h), address of
        its kernel, the object that keeps the kernel alive)``, or None (fmi2DoStep then enters
        Python). Its contract: native_loader.h, FastBlock."""
        return None

    def step_runs(self) -> str:
        """How the communication step runs, for the log at fmi2ExitInitializationMode: "compiled
        (...)" where the FMU's binary carries it, else "in Python (why)"."""
        return "in Python"

    def parameters_changed(self) -> None:
        """Called when a tunable parameter is set after initialization."""

    @abstractmethod
    def step(self, current_time: float, step_size: float) -> bool:
        """Advance from ``current_time`` by ``step_size``; inputs are finite, ``current_time`` is
        where the last step ended (to within round-off). Return False to discard (:meth:`discard`
        logs why)."""

    def dynamic_state(self) -> dict[str, StateValue]:
        """The slave's state beyond its declared variables, as plain numbers (floats, ints, bools,
        tuples of floats) by name: what an FMU state must hold to continue bit-identically."""
        return {}

    def restore_dynamic_state(self, values: Mapping[str, StateValue]) -> None:
        """Restore what :meth:`dynamic_state` returned. The declared variables (parameters
        included), ``initialized``, ``start_time`` and ``next_time`` are restored already (and
        checked): rebuild the objects derived from the parameters here, then set their dynamic
        numbers, after checking them against the model's invariants (raise StateFormatError or
        ParameterError naming the entry; the base slave then puts the instance back as it was)."""

    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None,
            debug: bool | None = None) -> None:
        """pythonfmu's log, with one category string per status and the text interned: pythonfmu
        keeps a reference to the text and the category of every message it passes on
        (pythonfmu_compat, 15), so a message repeated costs nothing more."""
        if category is None:
            category = _category(self, status)
        super().log(sys.intern(fmi_layer.call_names(msg)), status, category)

    def discard(self, text: str) -> bool:
        """Log why a step is discarded (fmi2Discard) and return False, for ``return self.discard(...)``."""
        self.log(f"{self.modelName} {self.instance_name!r}: {text}", Fmi2Status.discard)
        return False

    # ----------------------------------------------------------------- errors
    def report(self, exc: BaseException, status: Fmi2Status = Fmi2Status.error) -> None:
        """Log an exception so its text reaches the importer, once."""
        report(self, exc, status, quiet=REFUSALS)

    def _guarded(self, fn: Callable, *args, refused: Any = None):
        """Run ``fn(*args)`` for an FMI callback: a refusal is logged and, under the native loader,
        answered with ``refused`` (the call returns fmi2Error), else raised (fmi2Fatal); anything
        else is logged with its traceback and raised (see the module docstring)."""
        try:
            return fn(*args)
        except REFUSALS as exc:
            self.report(exc)
            if self._loader:
                return refused
            keep_alive_after_exception(self)
            raise
        except BaseException as exc:  # KeyboardInterrupt too: pythonfmu's release bug hits any exception
            self.report(exc)
            keep_alive_after_exception(self)
            raise

    def _require(self, call: str) -> None:
        """Refuse ``call`` (UsageError) unless the state machine allows it now."""
        self._fmi.require(call)

    def _reject_set(self, info: VarInfo, value: Any, why: str) -> None:
        u = f" {info.unit}" if info.unit not in DIMENSIONLESS else ""
        raise UsageError(f"{info.name} cannot be set to {value!r}{u}: {why}")

    # ----------------------------------------------------------------- setters
    def _set_parameter(self, info: VarInfo, value: Any) -> None:
        call = "set tunable parameter" if info.tunable else "set fixed parameter"
        if not self._fmi.allows(call):
            self._reject_set(info, value, "it is a fixed parameter, settable only before "
                                          "fmi2ExitInitializationMode (or after fmi2Reset)"
                             if not info.tunable else self._fmi.why_not(call))
        info.check(value)
        setattr(self, info.name, CAST[info.kind](value))
        if self.initialized:
            self.parameters_changed()
            self._sync_thin_path()

    def _set_input(self, info: VarInfo, value: Any) -> None:
        # Inputs are checked when they are used (do_step): a non-finite value there is a discarded
        # step, not a fatal call (see do_step).
        setattr(self, info.name, CAST[info.kind](value))

    # ----------------------------------------------------------------- FMI callbacks
    # Every callback pythonfmu makes goes through _guarded (see pythonfmu_compat, 1).
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        def run():
            self._require("fmi2SetupExperiment")
            check_value("startTime", start_time, -MAX_START_TIME_ABS, MAX_START_TIME_ABS, unit="s")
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
            self._checked_initialize()
            self.next_time = self.start_time
            self._fmi.done("fmi2ExitInitializationMode")
            self._sync_thin_path()
            self.log(f"{self.modelName} {self.instance_name!r}: the communication step runs {self.step_runs()}")
        self._guarded(run)

    def terminate(self):
        def run():
            self._require("fmi2Terminate")
            self._fmi.done("fmi2Terminate")
            self._sync_thin_path()
        return self._guarded(run)

    # pythonfmu's own set_xxx/get_xxx stop at the first bad value reference with an exception (a
    # KeyError for an unknown one): here each one is checked and refused on its own.
    def _variable(self, call: str, fmi_type: type, vr: int, value: Any = None):
        var = self.vars.get(vr)
        if var is None:
            raise UsageError(f"{call}: no variable has value reference {vr} (valid: 0 to "
                             f"{len(self.vars) - 1})")
        if not isinstance(var, fmi_type):
            what = f" = {value!r}" if value is not None else ""
            kind = type(var).__name__
            raise UsageError(f"{call} on {var.name}{what}: {var.name} is {'an' if kind[0] in 'AEIOU' else 'a'} "
                             f"{kind} variable (fmi2Set{kind} and fmi2Get{kind} are its calls)")
        return var

    def _set(self, call: str, fmi_type: type, vrs, values) -> None:
        for vr, value in zip(vrs, values):
            self._guarded(lambda: self._variable(call, fmi_type, vr, value).setter(value))

    def _get(self, call: str, fmi_type: type, cast: Callable, vrs) -> list:
        return [self._guarded(lambda: cast(self._variable(call, fmi_type, vr).getter()),
                              refused=_MISSING[fmi_type]) for vr in vrs]

    def set_real(self, vrs, values):
        # Fast path, every step: Real inputs are stored as given (_set_input; checked in do_step).
        # Anything else (a parameter, an output, a bad value reference) takes the checked path.
        inputs = self._real_inputs
        try:
            for vr, value in zip(vrs, values):
                setattr(self, inputs[vr], float(value))
            return
        except KeyError:
            pass
        self._set("fmi2SetReal", Real, vrs, values)

    def set_integer(self, vrs, values):
        self._set("fmi2SetInteger", Integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._set("fmi2SetBoolean", Boolean, vrs, values)

    def set_string(self, vrs, values):
        self._set("fmi2SetString", String, vrs, values)

    def get_real(self, vrs):
        if self._fmi.in_initialization:
            self._refresh_initial_outputs()
        # Fast path, every step: the attributes of Real variables by value reference (what their
        # getters read), without a closure and a check per value; any other value reference takes
        # the checked path, which refuses it.
        names = self._real_names
        try:
            return [float(getattr(self, names[vr])) for vr in vrs]
        except KeyError:
            pass
        return self._get("fmi2GetReal", Real, float, vrs)

    # the FMI 3.0 names of the same calls (pythonfmu3 calls these)
    def set_float64(self, vrs, values):
        return self.set_real(vrs, values)

    def get_float64(self, vrs):
        return self.get_real(vrs)

    def set_int32(self, vrs, values):
        return self.set_integer(vrs, values)

    def get_int32(self, vrs):
        return self.get_integer(vrs)

    def get_integer(self, vrs):
        return self._get("fmi2GetInteger", Integer, int, vrs)

    def get_boolean(self, vrs):
        return self._get("fmi2GetBoolean", Boolean, bool, vrs)

    def get_string(self, vrs):
        return self._get("fmi2GetString", String, str, vrs)

    # FMI 3.0's 64-bit integers, of which the slaves declare no variable: pythonfmu3's own methods
    # raise a TypeError outside _guarded, which was fmi3Fatal for any value reference (and, by
    # pythonfmu_compat 1, a host crash at fmi3FreeInstance after one more call). Each value reference
    # is refused here with its variable's own type and calls, as fmi3GetInt32 of a Float64 is.
    def get_int64(self, vrs):
        return self._get("fmi3GetInt64", fmi_layer.Int64, int, vrs)

    def get_uint64(self, vrs):
        return self._get("fmi3GetUInt64", fmi_layer.UInt64, fmi_layer.uint64_value, vrs)

    def set_int64(self, vrs, values):
        self._set("fmi3SetInt64", fmi_layer.Int64, vrs, values)

    def set_uint64(self, vrs, values):
        self._set("fmi3SetUInt64", fmi_layer.UInt64, vrs, values)

    def _refresh_initial_outputs(self) -> None:
        # FMI 2 lets an importer read outputs in initialization mode after setting inputs (that is
        # how masters propagate initial values): recompute them. An incomplete or inconsistent set of
        # parameters (a cross-field check half-way through setting them) keeps the last outputs; the
        # error is reported at fmi2ExitInitializationMode, where it belongs.
        try:
            self.initialize()
        except Exception:
            pass

    # ----------------------------------------------------------------- modelDescription
    def to_xml(self, model_options: dict[str, str] = dict()):  # noqa: B006 (pythonfmu's signature)
        """pythonfmu's modelDescription completed by :mod:`.model_description` (build time only)."""
        root = super().to_xml(model_options)
        if fmi_layer.FMI_VERSION == 3:
            return model_description.complete_fmi3(
                root, self.info, {n: getattr(self, n) for n in self.info}, self.modelName,
                model_description.build_hash() or f"source:{type(self).__module__}")
        outputs = [i + 1 for i, name in enumerate(v.name for v in self.vars.values())
                   if self.info[name].causality == "output"]
        return model_description.complete(
            root, self.info, {n: getattr(self, n) for n in self.info}, outputs, self.modelName,
            model_description.build_hash() or f"source:{type(self).__module__}")


#: The name pythonfmu3 looks for in the slave's class line (``class X(...Fmi3Slave...):``, a regular
#: expression over the slave's file): an FMI 3.0 build writes ``class X(_base.Fmi3Slave):``
#: (rockiso.build), this very class.
Fmi3Slave = RockisoSlave
