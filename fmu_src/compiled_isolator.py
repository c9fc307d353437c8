"""The isolator's communication step compiled (``QzsIsolator/qzs_step.c``) behind the interface of
``rockiso.models.qzs_stepper.IsolatorStepper``.

:class:`CompiledStepper` keeps the stepper's state in the C struct ``QzsKernel`` (mirrored here
field for field, checked against the compiled layout) and runs :meth:`CompiledStepper.step` in C:
the same operations in the same order as the Python step, so the same numbers to the bit
(tests/test_compiled_step.py). The derived numbers of the model come from the model
(``acceleration_numbers``), so ``rockiso.models`` stays their one definition. Everything but the
step itself (start, restoring a state and its checks) is the Python stepper's: a reference
:class:`IsolatorStepper` does it and its state is copied in. Where the compiled step fails (too
many internal steps, a non-finite solution, a math error the Python step would raise), the
reference reruns the step from the same state and fails the same way, in its own words
(``failure``, or the exception).

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import ctypes

from ..models import qzs_stepper, validation
from . import compiled

N = qzs_stepper.N_SAMPLES
_D6 = ctypes.c_double * N


class QzsState(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int64), ("ht", _D6), ("hth", _D6), ("hthd", _D6), ("hthdd", _D6),
                ("ts", ctypes.c_double), ("phis", ctypes.c_double), ("phids", ctypes.c_double),
                ("h", ctypes.c_double), ("phi", ctypes.c_double), ("phi_dot", ctypes.c_double),
                ("phi_ddot", ctypes.c_double), ("theta", ctypes.c_double),
                ("settled_mode", ctypes.c_int64), ("settled_contacts", ctypes.c_int64),
                ("settled_time", ctypes.c_double), ("mode", ctypes.c_int64), ("contacts", ctypes.c_int64),
                ("time", ctypes.c_double)]


#: The model's numbers the acceleration reads, in QzsKernel's order (the model's acceleration_numbers)
MODEL_NUMBERS = ("inv_I", "Ca", "Cb", "gS", "gSx", "len2_const", "len2_cos", "arm", "k_arm", "l5", "c", "c_t",
                 "c_p", "c_p_l4sq", "T_f", "inv_rate", "lambda1", "lambda2", "lambda3", "limit", "k_s", "c_s",
                 "lam")


class QzsKernel(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int32), ("exact_torque", ctypes.c_int32), ("stop_law", ctypes.c_int32),
                ("use_rate_inputs", ctypes.c_int32), ("integrator", ctypes.c_int32), ("n_full", ctypes.c_int32),
                *((name, ctypes.c_double) for name in MODEL_NUMBERS),
                ("rtol", ctypes.c_double), ("atol", ctypes.c_double), ("max_substep", ctypes.c_double),
                ("max_angle", ctypes.c_double), ("max_rate", ctypes.c_double),
                ("max_acceleration", ctypes.c_double), ("max_steps", ctypes.c_double),
                ("max_internal_steps", ctypes.c_double), ("graze_step", ctypes.c_double),
                ("state", QzsState), ("vr_in", ctypes.c_uint32 * 3), ("vr_out", ctypes.c_uint32 * 6),
                ("nfev", ctypes.c_int64)]


#: The functions of qzs_step.c
STEP = "rockiso_qzs_step"
FAST_STEP = "rockiso_qzs_fast_step"
LAYOUT = "rockiso_qzs_layout"
def available(handle: int | None) -> str | None:
    """None when the library ``handle`` carries the compiled step, else why the Python step runs."""
    return compiled.why_python(handle, STEP, LAYOUT, QzsKernel, ("state", "vr_in", "nfev"))


class CompiledStepper:
    """:class:`IsolatorStepper`'s interface (what the QzsIsolator slave uses) over the compiled step
    of the library ``handle``."""

    def __init__(self, handle: int, model, settings: qzs_stepper.StepperSettings):
        self.reference = qzs_stepper.IsolatorStepper(model, settings)
        self.model, self.settings = model, settings
        self.use_rate_inputs = self.reference.use_rate_inputs
        self.max_substep = self.reference.max_substep
        self.failure = ""
        self.kernel = k = QzsKernel()
        numbers = model.acceleration_numbers()
        k.kind = 1 if numbers["kind"] == "full" else 2
        k.exact_torque = int(numbers.get("exact_torque", False))
        k.stop_law = int(numbers.get("stop_law", 0))
        for name in MODEL_NUMBERS:
            setattr(k, name, float(numbers.get(name, 0.0)))
        k.use_rate_inputs = int(self.use_rate_inputs)
        k.integrator = self.reference.integrator
        k.n_full = 2 if self.use_rate_inputs else N
        k.rtol, k.atol, k.max_substep = self.reference.rtol, self.reference.atol, self.max_substep
        k.max_angle, k.max_rate = validation.MAX_ANGLE_ABS, validation.MAX_RATE_ABS
        k.max_acceleration = validation.MAX_ACCELERATION_ABS
        k.max_steps, k.max_internal_steps = qzs_stepper.MAX_STEPS, qzs_stepper.MAX_INTERNAL_STEPS
        k.graze_step = qzs_stepper.GRAZE_STEP
        self._step = compiled.function(handle, STEP, ctypes.c_int, ctypes.c_void_p, *(ctypes.c_double,) * 5)
        self._address = ctypes.addressof(k)
        self.fast_step = compiled.function(handle, FAST_STEP, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                           ctypes.c_void_p, ctypes.c_double, ctypes.c_double)
        self._load(self.reference.get_state())

    # ------------------------------------------------------------------ state
    STATE_LENGTH = qzs_stepper.IsolatorStepper.STATE_LENGTH

    def _load(self, state) -> None:
        """The kernel's state from a state of :meth:`IsolatorStepper.get_state` (already checked)."""
        s = self.kernel.state
        f = state[1:]
        s.n = int(state[0])
        s.ht[:], s.hth[:], s.hthd[:], s.hthdd[:] = f[:N], f[N:2 * N], f[2 * N:3 * N], f[3 * N:4 * N]
        (s.ts, s.phis, s.phids, s.h, s.phi, s.phi_dot, s.phi_ddot, s.theta) = f[4 * N:4 * N + 8]
        c = f[4 * N + 8:]
        s.settled_mode, s.settled_contacts, s.settled_time = int(c[0]), int(c[1]), c[2]
        s.mode, s.contacts, s.time = int(c[3]), int(c[4]), c[5]

    def get_state(self) -> tuple:
        """As :meth:`IsolatorStepper.get_state`."""
        s = self.kernel.state
        return (int(s.n), *s.ht, *s.hth, *s.hthd, *s.hthdd, s.ts, s.phis, s.phids, s.h, s.phi, s.phi_dot,
                s.phi_ddot, s.theta, float(s.settled_mode), float(s.settled_contacts), s.settled_time,
                float(s.mode), float(s.contacts), s.time)

    def set_state(self, state, t_start: float | None = None, t_next: float | None = None) -> None:
        """As :meth:`IsolatorStepper.set_state` (its checks, then the state copied in)."""
        self.reference.set_state(state, t_start, t_next)
        self._load(self.reference.get_state())

    def check_state(self, state, t_start: float, t_next: float) -> None:
        self.reference.check_state(state, t_start, t_next)

    # ------------------------------------------------------------------ stepping
    def start(self, t0: float, phi0: float, phi_dot0: float, theta: float = 0.0, theta_dot: float = 0.0,
              theta_ddot: float = 0.0) -> None:
        self.reference.start(t0, phi0, phi_dot0, theta, theta_dot, theta_ddot)
        self._load(self.reference.get_state())

    def set_inputs_at_start(self, theta: float, theta_dot: float = 0.0, theta_ddot: float = 0.0) -> None:
        self.reference.set_state(self.get_state())
        self.reference.set_inputs_at_start(theta, theta_dot, theta_ddot)
        self._load(self.reference.get_state())

    def step(self, t: float, H: float, theta: float, theta_dot: float = 0.0, theta_ddot: float = 0.0) -> bool:
        """As :meth:`IsolatorStepper.step`; where the compiled step fails, the Python step reruns
        it from the same state and says why."""
        self.failure = ""
        if self._step(self._address, t, H, theta, theta_dot, theta_ddot):
            return True
        reference = self.reference
        reference.set_state(self.get_state())
        ok = reference.step(t, H, theta, theta_dot, theta_ddot)  # raises where the C step stopped
        self.failure = reference.failure
        if ok:  # (the compiled step fails nowhere the Python step goes on: tests/test_compiled_step.py)
            self._load(reference.get_state())
        return ok

    def thin_step(self, inputs, outputs) -> tuple:
        """The step for the native loader's thin path (base.RockisoSlave.thin_step): the inputs
        theta, theta_dot, theta_ddot and the outputs phi, phi_dot, phi_ddot, psi, stop_time,
        stop_contacts at these value references."""
        self.kernel.vr_in[:] = inputs
        self.kernel.vr_out[:] = outputs
        return ctypes.cast(self.fast_step, ctypes.c_void_p).value, self._address, self

    # ------------------------------------------------------------------ outputs
    @property
    def phi(self) -> float:
        return self.kernel.state.phi

    @property
    def phi_dot(self) -> float:
        return self.kernel.state.phi_dot

    @property
    def phi_ddot(self) -> float:
        return self.kernel.state.phi_ddot

    @property
    def theta(self) -> float:
        return self.kernel.state.theta

    @property
    def stop_time(self) -> float:
        return self.kernel.state.time

    @property
    def stop_contacts(self) -> int:
        return int(self.kernel.state.contacts)

    @property
    def stop_mode(self) -> int:
        return int(self.kernel.state.mode)

    @property
    def nfev(self) -> int:
        return int(self.kernel.nfev)
