"""SeaWave's signal compiled (``SeaWave/sea_step.c``): the harmonic and the chirp to the bit, the
irregular sea as a phasor recurrence on the communication grid within :func:`bound`.

:class:`CompiledSea` evaluates the excitation the slave built (``rockiso.models``: Harmonic,
Chirp, IrregularSea, whose components it takes as they are, whatever the synthesis) at the end of
each step. The irregular sea's recurrence is seeded exactly every :data:`RESEED_EVERY` steps and
whenever the step size changes or the time does not follow on; where it is (:meth:`place`) is part
of the FMU's state, so that a restored state rebuilds it with the same operations.

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from ..models import excitation as excitation_models
from ..models import validation
from . import compiled

#: Steps between two exact seeds of the irregular sea's recurrence
RESEED_EVERY = 1024
#: The place of a recurrence that holds nothing (before the first step, the harmonic, the chirp,
#: the signal computed in Python): (seed time, steps, step size)
EMPTY = (0.0, -1, 0.0)
STEP, FAST_STEP, REBUILD, CLOSED_FORM, LAYOUT = ("rockiso_sea_step", "rockiso_sea_fast_step", "rockiso_sea_rebuild",
                                                 "rockiso_sea_closed_form", "rockiso_sea_layout")
HARMONIC, CHIRP, IRREGULAR = 1, 2, 3
_P = ctypes.c_void_p
_D = ctypes.c_double
#: SeaKernel's arrays, in its order
ARRAYS = ("w", "e", "a", "aw", "aww", "awww", "zr", "zi", "zr_next", "zi_next", "rr", "ri")


class SeaKernel(ctypes.Structure):
    _fields_ = [("mode", ctypes.c_int32), ("seeded", ctypes.c_int32), ("n", ctypes.c_int64),
                ("reseed_every", ctypes.c_int64),
                *((name, _D) for name in ("amplitude", "period", "phase", "f_start", "f_end", "sweep_time",
                                          "offset", "ramp_time")),
                *((name, _P) for name in ARRAYS),
                ("seed_time", _D), ("step", _D), ("last_time", _D), ("steps", ctypes.c_int64),
                ("max_angle", _D), ("max_rate", _D), ("max_acceleration", _D),
                ("vr_out", ctypes.c_uint32 * 3), ("reserved", ctypes.c_uint32)]


def available(handle: int | None) -> str | None:
    """None when the library ``handle`` carries the compiled step, else why the Python step runs."""
    return compiled.why_python(handle, STEP, LAYOUT, SeaKernel, ("w", "seed_time", "vr_out"))


def bound(excitation, t: float) -> tuple[float, float, float]:
    """How far the compiled irregular sea's (theta, theta_dot, theta_ddot) at time ``t`` may be
    from the model's (a closed-form sum of the same components, in floating point too) [rad,
    rad/s, rad/s2]; 0 for the harmonic and the chirp, which are the model's to the bit.

    With A_d = sum_i |a_i| w_i^d and eps = 2^-53: each step of the recurrence rounds a phasor by
    at most 3 eps (two products and a sum a part) and its rotation's phase by at most 2 eps, so K
    steps from an exact seed (K <= RESEED_EVERY) leave at most 5 K eps of a unit phasor; the model
    rounds its phase w_i t + e_i by up to 2 eps (w_i |t| + |e_i|) (a product and a sum), which the
    seed shares and the steps after it do not; the sums (four partial sums here, BLAS's order in
    the model) round by at most n eps A_d each. The host's times are a regular grid to a few ulp:
    the recurrence carries its value to the host's time by the first-order Taylor term, whose
    time difference (at most 16 K ulp(t): 8 ulp of step size and 8 of time a step) is known to
    2 ulp(t) and whose remainder is below A_(d+2) (16 K ulp(t))^2 / 2. So the sums' error is at most E_d = A_d eps (5 K + 2 n + 8 +
    4 w_max |t| + 4 max|e_i|) + A_(d+1) 2 ulp(t) + A_(d+2) (16 K ulp(t))^2 / 2, and during the C2
    ramp (weight w <= 1, |w'| <= 1.875/T, |w''| <= 5.78/T^2) the product rule gives E_0,
    E_1 + |w'| E_0, E_2 + 2 |w'| E_1 + |w''| E_0."""
    if not hasattr(excitation, "omega"):
        return 0.0, 0.0, 0.0
    eps = 2.0 ** -53
    w, a, e = (np.asarray(x, dtype=float) for x in (excitation.omega, excitation.amplitude, excitation.phase))
    A = [float(np.sum(np.abs(a) * w ** d)) for d in range(5)]
    ulp = float(np.spacing(abs(t)))
    relative = eps * (5.0 * RESEED_EVERY + 2.0 * len(w) + 8.0 + 4.0 * float(np.max(w)) * abs(t)
                      + 4.0 * float(np.max(np.abs(e))))
    drift = 16.0 * RESEED_EVERY * ulp
    E = [A[d] * relative + A[d + 1] * 2.0 * ulp + A[d + 2] * drift * drift / 2.0 for d in (0, 1, 2)]
    T = excitation.ramp_time
    if T > 0.0 and t < T:
        dw, ddw = 1.875 / T, 5.78 / (T * T)
        return E[0], E[1] + dw * E[0], E[2] + 2.0 * dw * E[1] + ddw * E[0]
    return E[0], E[1], E[2]


class CompiledSea:
    """The signal of ``excitation`` (a model of rockiso.models) in C, from the library ``handle``."""

    def __init__(self, handle: int, excitation):
        self.excitation = excitation
        self.kernel = k = SeaKernel()
        k.max_angle, k.max_rate = validation.MAX_ANGLE_ABS, validation.MAX_RATE_ABS
        k.max_acceleration = validation.MAX_ACCELERATION_ABS
        k.reseed_every = RESEED_EVERY
        k.seed_time = k.step = k.last_time = math.nan
        self._arrays = ()
        if isinstance(excitation, excitation_models.Harmonic):
            k.mode = HARMONIC
            k.amplitude, k.period, k.phase = excitation.amplitude, excitation.period, excitation.phase
        elif isinstance(excitation, excitation_models.Chirp):
            k.mode = CHIRP
            k.amplitude, k.f_start, k.f_end, k.sweep_time = (excitation.amplitude, excitation.f_start,
                                                             excitation.f_end, excitation.sweep_time)
        else:  # the irregular sea: its components as the model made them
            k.mode = IRREGULAR
            w, e, a = (np.ascontiguousarray(x, dtype=float) for x in
                       (excitation.omega, excitation.phase, excitation.amplitude))
            n = len(w)
            self._arrays = (w, e, a, a * w, a * w * w, a * w * w * w, *(np.zeros(n) for _ in range(6)))
            k.n = n
            for name, array in zip(ARRAYS, self._arrays):
                setattr(k, name, array.ctypes.data)
        k.offset, k.ramp_time = excitation.offset, excitation.ramp_time
        self._address = ctypes.addressof(k)
        self._out = (_D * 3)()
        self._step = compiled.function(handle, STEP, ctypes.c_int, _P, _D, _D, _P)
        self._rebuild = compiled.function(handle, REBUILD, None, _P, _D, ctypes.c_int64, _D, _D, _P)
        self.fast_step = compiled.function(handle, FAST_STEP, ctypes.c_int, _P, _P, _P, _D, _D)

    def step(self, t: float, h: float) -> tuple[float, float, float]:
        """(theta, theta_dot, theta_ddot) at the end ``t + h`` of a step from ``t``."""
        self._step(self._address, t, h, ctypes.addressof(self._out))
        return tuple(self._out)

    @property
    def exact(self) -> bool:
        """Whether the signal is the model's to the bit (the harmonic and the chirp)."""
        return self.kernel.mode != IRREGULAR

    def place(self) -> tuple[float, int, float]:
        """Where the recurrence is: (seed time, steps since it, step size); (0.0, -1, 0.0) when it
        holds nothing (the first step seeds it)."""
        k = self.kernel
        if k.mode != IRREGULAR or not k.seeded:
            return EMPTY
        return k.seed_time, int(k.steps), k.step

    def rebuild(self, seed_time: float, steps: int, step: float, last_time: float) -> tuple[float, float, float]:
        """The recurrence as (seed time, steps, step) left it at ``last_time``, and its signal there;
        for :data:`EMPTY`, an empty recurrence and the model's signal at ``last_time``."""
        k = self.kernel
        if k.mode != IRREGULAR or steps < 0:
            k.seeded = 0
            k.seed_time = k.step = k.last_time = math.nan
            k.steps = 0
            return tuple(self.excitation(last_time))
        self._rebuild(self._address, seed_time, int(steps), step, last_time, ctypes.addressof(self._out))
        return tuple(self._out)

    def thin_step(self, outputs) -> tuple:
        """The step for the native loader's thin path (the outputs theta, theta_dot, theta_ddot at
        these value references)."""
        self.kernel.vr_out[:] = outputs
        return ctypes.cast(self.fast_step, _P).value, self._address, self


def check_place(seed_time: float, steps: int, step: float, next_time: float) -> None:
    """Raise ParameterError naming the entry unless (seed time, steps, step) is a place the
    recurrence can be in when the last step ended at ``next_time`` (or :data:`EMPTY`)."""
    if isinstance(steps, bool) or not isinstance(steps, int) or not -1 <= steps <= RESEED_EVERY:
        raise validation.ParameterError("sea recurrence steps", steps, f"a whole number -1 <= n <= {RESEED_EVERY}")
    if steps < 0:
        if (seed_time, step) != EMPTY[::2]:
            raise validation.ParameterError("sea recurrence", (seed_time, step), f"{EMPTY[::2]} without a seed")
        return
    validation.check_motion("sea seed time", seed_time, "s", validation.MAX_START_TIME_ABS * 2)
    if not (math.isfinite(step) and step > 0.0):
        raise validation.ParameterError("sea recurrence step", step, "a step size > 0 s", "s")
    reached = seed_time + steps * step
    if not abs(reached - next_time) <= 16.0 * (steps + 1) * float(np.spacing(abs(next_time))):
        raise validation.ParameterError("sea seed time", seed_time, f"{steps} steps of {step!r} s before the "
                                        f"state's time {next_time!r} s", "s")
