"""QzsIsolator: the QZS dual-parallelogram rocking isolator as an FMI 2.0 co-simulation slave.

The physics is rockiso.models (FullMechanism, ReducedModel), and so is the communication step
(rockiso.models.qzs_stepper: the base-motion polynomial, correct-then-predict, the integrators).
This file only maps the FMU variables onto them; see readme.md. Where the FMU's binary carries the
step compiled (qzs_step.c beside this file, rockiso.fmu_src.compiled_isolator), the same step runs
in C, to the same numbers; else the Python step runs (the log at fmi2ExitInitializationMode says
which).
"""
from __future__ import annotations

import math

# Only modules at the top level, no class but the slave's: pythonfmu 0.7 runs this file again at
# every fmi2Instantiate and leaks a list and two strings per class-valued name and base class it
# finds here (rockiso.fmu_src.pythonfmu_compat, 14).

from rockiso.fmu_src import base as _base
from rockiso.fmu_src import compiled_isolator as _compiled_isolator
from rockiso.fmu_src import fmi_layer as _fmi
from rockiso.fmu_src import fmu_state as _fmu_state
from rockiso.models import qzs_dynamics as _dynamics
from rockiso.models import qzs_params as _params
from rockiso.models import qzs_stepper as _stepper
from rockiso.models import validation as _validation

DERIVED = _params.DERIVED
REPORTED = _params.DERIVED + _params.PLACEMENT  # what initialization writes back: the values used

STEPPER_NAMES = _validation.parameter_names(_stepper.StepperSettings)
ISOLATOR_NAMES = _validation.parameter_names(_params.IsolatorParameters)
_STATE_FLOATS = _stepper.IsolatorStepper.STATE_LENGTH - 1  # the stepper's state: an int, then floats


class QzsIsolator(_base.RockisoSlave):
    """Platform angle phi(t) of the QZS isolator driven by the base (deck) rocking angle theta(t)."""

    description = ("QZS dual-parallelogram passive rocking vibration isolator (Wang et al. 2017): "
                   "platform angle from the base rocking angle; full mechanism or reduced Eq. (17)")
    default_experiment = _fmi.DefaultExperiment(start_time=0.0, stop_time=120.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = _params.default_parameters()  # derives h, I_phi, lambda1..3 (once per process)
        self.declare_input("theta", 0.0, "rad", "base (deck) rocking angle, absolute")
        self.declare_input("theta_dot", 0.0, "rad/s", "base angular rate (used when use_rate_inputs)")
        self.declare_input("theta_ddot", 0.0, "rad/s2",
                           "base angular acceleration (used when use_rate_inputs)")
        self.declare_output("phi", "rad", "platform absolute angle")
        self.declare_output("phi_dot", "rad/s", "platform angular rate")
        self.declare_output("phi_ddot", "rad/s2", "platform angular acceleration")
        self.declare_output("psi", "rad", "relative angle phi - theta", limit=2 * math.pi)
        self.declare_output("stop_time", "s", "time spent at the end stop since the start (0 "
                            "with stop_law = 0)", limit=2 * _validation.MAX_START_TIME_ABS)
        # a whole number as a Real: the masters and results of rockiso (and SSP connections to
        # most tools) carry Reals only, and a count nobody can record is no output
        self.declare_output("stop_contacts", "1", "contacts with the end stop since the start, a "
                            "whole number (0 with stop_law = 0)", limit=2.0 ** 53)
        self.declare_parameter("model", 1, "", "1 = full mechanism, 2 = reduced model Eq. (17)",
                               1, 2, kind="integer")
        self.declare_parameters(_stepper.StepperSettings)
        self.declare_parameters(_params.IsolatorParameters, defaults={n: getattr(defaults, n) for n in REPORTED})
        # the initial state within the motion limits every angle and rate of the FMU keeps (a state
        # restored, an input): half a turn, 1e4 rad/s
        self.declare_parameter("phi0", 0.0, "rad", "initial platform angle", -_validation.MAX_ANGLE_ABS,
                               _validation.MAX_ANGLE_ABS)
        self.declare_parameter("phi_dot0", 0.0, "rad/s", "initial platform rate", -_validation.MAX_RATE_ABS,
                               _validation.MAX_RATE_ABS)
        # The derived parameters this instance was given (any value, its start value too):
        # qzs_params.resolve honours each, derives the others, and refuses one set to exactly its
        # start value that the parameters given would derive otherwise (an importer that writes
        # every start value back, or a user who meant it: never replaced silently).
        self.given: set[str] = set()
        self.stepper: _stepper.IsolatorStepper | _compiled_isolator.CompiledStepper | None = None
        # None when the binary carries the compiled step, else why the Python step runs
        self.why_python_step = _compiled_isolator.available(self.binary)

    def _set_parameter(self, info, value):
        super()._set_parameter(info, value)
        if info.name in DERIVED:
            self.given.add(info.name)

    # ------------------------------------------------------------------ initialization
    def _build_stepper(self) -> _stepper.IsolatorStepper:
        params = _params.resolve(self.parameter_values(ISOLATOR_NAMES), self.given,
                                 {n: self._start[n] for n in ISOLATOR_NAMES})
        model = _dynamics.model_for("full" if self.model == 1 else "reduced",
                                    tuple((n, getattr(params, n)) for n in ISOLATOR_NAMES))
        for name in REPORTED:  # report the values used (derived ones, and dh = h - h_c given h)
            setattr(self, name, getattr(params, name))
        settings = _stepper.StepperSettings(**self.parameter_values(STEPPER_NAMES))
        if self.why_python_step is None:
            return _compiled_isolator.CompiledStepper(self.binary, model, settings)
        return _stepper.IsolatorStepper(model, settings)

    def thin_step(self):
        s = self.stepper
        if not isinstance(s, _compiled_isolator.CompiledStepper):
            return None
        return s.thin_step(self.vrs(("theta", "theta_dot", "theta_ddot")),
                           self.vrs(("phi", "phi_dot", "phi_ddot", "psi", "stop_time", "stop_contacts")))

    def step_runs(self) -> str:
        if self.why_python_step is None:
            return "compiled (qzs_step.c in the FMU's binary)"
        return f"in Python ({self.why_python_step})"

    def initialize(self) -> None:
        self.stepper = self._build_stepper()
        self.stepper.start(self.start_time, self.phi0, self.phi_dot0, self.theta, self.theta_dot,
                           self.theta_ddot)
        self._set_outputs()

    def _set_outputs(self) -> None:
        s = self.stepper
        self.phi, self.phi_dot, self.phi_ddot = s.phi, s.phi_dot, s.phi_ddot
        self.psi = s.phi - s.theta  # theta: the extrapolated base angle at the step's end
        self.stop_time, self.stop_contacts = s.stop_time, float(s.stop_contacts)

    # ------------------------------------------------------------------ FMU state
    def dynamic_state(self):
        if self.stepper is not None:
            n, *values = self.stepper.get_state()
        else:
            n, values = 0, [0.0] * _STATE_FLOATS
        # the stepper's floats (IsolatorStepper.get_state), the end stop's contact mode and
        # counters last: one entry of the generic format (fmu_state.py), its length checked there
        state = {"stepper.n": n, "stepper.values": tuple(values)}
        state.update({f"given.{name}": name in self.given for name in DERIVED})
        return state

    def restore_dynamic_state(self, values) -> None:
        self.given = {name for name in DERIVED if values[f"given.{name}"]}
        if not self.initialized:
            if values["stepper.n"] != 0 or any(v != 0.0 for v in values["stepper.values"]):
                raise _fmu_state.StateFormatError("the state is of an instance before initialization, which has "
                                       "no stepper state, but its stepper entries are not all 0")
            self.stepper = None
            return
        stepper = self._build_stepper()  # from the restored parameters, derived ones as initialize did
        try:
            stepper.set_state((values["stepper.n"], *values["stepper.values"]), self.start_time,
                              self.next_time)
        except _validation.ParameterError as exc:
            raise _fmu_state.StateFormatError(f"the state's {exc}") from None
        outputs = (self.phi, self.phi_dot, self.phi_ddot, self.psi, self.stop_time, self.stop_contacts)
        if outputs != (stepper.phi, stepper.phi_dot, stepper.phi_ddot, stepper.phi - stepper.theta,
                       stepper.stop_time, float(stepper.stop_contacts)):
            raise _fmu_state.StateFormatError(f"the state's outputs (phi, phi_dot, phi_ddot, psi, stop_time, "
                                              f"stop_contacts) = {outputs!r} are not those of its stepper state")
        self.stepper = stepper

    # ------------------------------------------------------------------ stepping
    def step(self, current_time: float, step_size: float) -> bool:
        if not self.stepper.step(current_time, step_size, self.theta, self.theta_dot,
                                 self.theta_ddot):
            return self.discard(self.stepper.failure)
        self._set_outputs()
        return True


_base.finding_class(QzsIsolator)  # last: pythonfmu reads the class next (pythonfmu_compat, 15)
