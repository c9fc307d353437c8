"""The communication step of the base slave, made safe: what is checked before a step (the state
machine, every Real input finite and within its limit, the communication point and the step
size) and after it (a numerical exception, or an output non-finite or beyond its limit, discards
the step with the last finite outputs kept and the parameters set away from their defaults named),
so that an FMU never returns a non-finite output with fmi2OK. The native loader's thin path
(``native_fast.c``) takes a step only where all of this holds, and leaves the rest to it.

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import math
import sys

from ..models.validation import DerivedValueError, ParameterError, check_motion, numerical_reason
from . import fmi_layer
from .fmi_layer import Status as Fmi2Status  # Fmi3Status in an FMI 3.0 build
from .fmi_states import TIME_TOLERANCE, UsageError
from .fmu_state import StateFormatError
from .pythonfmu_compat import keep_alive_after_exception
from .units import DIMENSIONLESS

#: Exceptions that reject one call (fmi2Error; see the base slave's docstring), reported without traceback.
REFUSALS = (ParameterError, UsageError, StateFormatError)
# pythonfmu3 0.3.4's fmi3EnterInitializationMode drops its startTime argument (it never reaches Python)
FMI3_START_TIME = ("; an FMI 3.0 build of rockiso starts at 0 s: pythonfmu3's fmi3EnterInitializationMode "
                   "does not pass its startTime on to the FMU")


class SteppingSlave:
    """The base slave's fmi2DoStep and the checks around its slave's ``step`` and ``initialize``,
    a base class of :class:`.base.RockisoSlave` (whose ``_guarded``, ``_require``, ``report`` and
    ``discard`` they use)."""

    def do_step(self, current_time: float, step_size: float):
        if fmi_layer.FMI_VERSION == 3 and not self._loader:
            # pythonfmu3 takes a do_step result with a status: a refused step is fmi3Error and the
            # instance stays usable, without the native loader (FMI 3.0, 2.2.3)
            try:
                return bool(self._do_step(current_time, step_size))
            except REFUSALS as exc:
                self.report(exc)
                return fmi_layer.StepResult(status=Fmi2Status.error)
            except BaseException as exc:
                self.report(exc)
                keep_alive_after_exception(self)
                raise
        return bool(self._guarded(self._do_step, current_time, step_size, refused=False))

    def _do_step(self, current_time: float, step_size: float) -> bool:
        if not self._fmi.stepping:  # (the common case without a table lookup)
            self._require("fmi2DoStep")
        for name, limit in self._input_limits:
            value = getattr(self, name)
            if not -limit <= value <= limit:  # NaN and inf too
                self.report(self._value_error(name, value), Fmi2Status.discard)
                return False
        if not math.isfinite(current_time):
            self.report(ParameterError("currentCommunicationPoint", current_time, "a finite value",
                                       "s"), Fmi2Status.discard)
            return False
        if not (math.isfinite(step_size) and step_size > 0.0 and
                math.isfinite(current_time + step_size)):
            self.report(ParameterError("step_size", step_size, "0 < step_size < inf", "s"),
                        Fmi2Status.discard)
            return False
        expected = self.next_time
        if abs(current_time - expected) > TIME_TOLERANCE * max(1.0, abs(expected)):
            # A master may only go on from where the last step ended; going back (or repeating a
            # step) needs fmi2SetFMUstate or fmi2Reset. Skipping time would leave the state behind.
            raise UsageError(
                f"fmi2DoStep from currentCommunicationPoint = {current_time!r} s: the last step "
                f"ended at {expected!r} s, and a step must start there (to go back, restore a state "
                f"with fmi2SetFMUstate or call fmi2Reset)" + FMI3_START_TIME * (
                    fmi_layer.FMI_VERSION == 3 and not self._loader and expected == self.start_time))
        if not self._checked_step(current_time, step_size):
            return False
        self.next_time = current_time + step_size
        return True

    # -------------------------------------------------- no non-finite output with OK
    def _checked_initialize(self) -> None:
        """initialize(), with a numerical exception (a singular matrix, an overflow, a math domain
        error) or a non-finite output refused in words naming the parameters set, not in a library's
        internal text."""
        try:
            self.initialize()
        except (ArithmeticError, ValueError) as exc:
            if isinstance(exc, ParameterError):
                raise
            raise DerivedValueError("the start values", "the parameters", numerical_reason(exc),
                                    self._changed_parameters()) from None
        bad = self._non_finite_output()
        if bad:
            raise DerivedValueError(bad, "the parameters", f"it is {getattr(self, bad)!r} at the start "
                                    f"time, {self._value_error(bad, getattr(self, bad)).why}",
                                    self._changed_parameters())

    def _checked_step(self, current_time: float, step_size: float) -> bool:
        """step(), made safe: a numerical exception inside it, or a non-finite output after it,
        discards the step (fmi2Discard; the outputs keep their last finite values) with a message
        naming the variable, the time and the parameters set away from their defaults."""
        before = [getattr(self, n) for n in self._outputs]
        try:
            if not self.step(current_time, step_size):
                self._name_parameters_in_last_discard()
                return False
        except (ArithmeticError, ValueError) as exc:
            if isinstance(exc, ParameterError):
                raise
            why = f"failed: {numerical_reason(exc)}"
        else:
            bad = self._non_finite_output()
            if bad is None:
                return True
            why = (f"gave {bad} = {getattr(self, bad)!r}{self._unit(bad)}, "
                   f"{self._value_error(bad, getattr(self, bad)).why}")
        for n, v in zip(self._outputs, before):
            setattr(self, n, v)
        changed = self._changed_parameters()
        return self.discard(f"the step from t = {current_time!r} s (h = {step_size!r} s) {why}; the step "
                            f"is discarded{'; parameters set away from their defaults: ' + changed if changed else ''}")

    def _name_parameters_in_last_discard(self) -> None:
        """Add the parameters set away from their defaults to the message a slave logged when it
        discarded a step (still queued: pythonfmu passes it on when the call returns)."""
        changed = self._changed_parameters()
        for m in reversed(self.log_queue):
            if int(m.status) == int(Fmi2Status.discard):
                if changed and "parameters set away from" not in m.msg:
                    m.msg = sys.intern(f"{m.msg}; parameters set away from their defaults: {changed}")
                return

    def _non_finite_output(self) -> str | None:
        """The first Real output that is not finite or beyond its limit, None when all are valid."""
        for n, limit in self._output_limits:
            if not -limit <= getattr(self, n) <= limit:
                return n
        return None

    def _value_error(self, name: str, value: float) -> ParameterError:
        """The ParameterError of a Real input or output value that is not finite or beyond its
        limit; its ``why`` says which ("not a finite value", "beyond its limit +-3.14159 rad")."""
        info = self.info[name]
        try:
            check_motion(name, value, info.unit, info.limit)
        except ParameterError as exc:
            exc.why = ("not a finite value" if not math.isfinite(value) else  # type: ignore[attr-defined]
                       f"beyond its limit +-{info.limit:g}{self._unit(name)}")
            return exc
        raise AssertionError(f"{name} = {value!r} is valid")

    def _unit(self, name: str) -> str:
        u = self.info[name].unit
        return f" {u}" if u not in DIMENSIONLESS else ""

    def _changed_parameters(self) -> str:
        """"c = 1e+30 N.s/m, ..." for the parameters whose values differ from their start values (what
        a numerical failure most likely came from), "" when none does."""
        return ", ".join(f"{n} = {getattr(self, n)!r}{self._unit(n)}" for n, v in self._start.items()
                         if getattr(self, n) != v)
