"""The isolator's communication step: base-motion polynomial, correct-then-predict, integrators.

A co-simulation slave sees the base motion only at its communication points t_n. Inside a step
t_n -> t_n + H it needs theta(t) and its rates, so it fits a polynomial in s = t - t_n to what it
has seen (:func:`hermite_quintic` with rate inputs, :func:`newton_quintic` without) and integrates
``phi'' = acc(phi, phi', theta, theta', theta'')`` of a model of :mod:`.qzs_dynamics` with it.

**Correct, then predict.** Each step first re-integrates the previous step, from its settled state
at t_{n-1}, with the new polynomial, which now *interpolates* there (correct), then continues past
t_n to t_n + H with the same polynomial *extrapolated* (predict). The extrapolation error reaches
the outputs of one step only and never accumulates in the neutrally stable mechanism; the state at
t_n becomes the next step's settled state. Until the polynomial has its full degree (the first 1 or
5 steps) the settled state stays at the start time.

**Integrators** (plain floats, no numpy: a numpy call costs microseconds, a whole step a few tens):

* :func:`dopri5`, the default: the embedded Dormand-Prince 5(4) pair with the error-per-step
  control and the 4th-order dense output of scipy's ``RK45`` (same tableau, norm, controller and
  initial step, so on the same problem it takes the same steps). The correct and predict phases are
  one integration from t_{n-1} to t_n + H: its steps cross t_n freely and the settled state there
  comes from the dense output, so a step longer than the window costs one Runge-Kutta step. The
  step size it ends with is carried to the next communication step (it is part of the state).
* :func:`rk4`: classical RK4 with ``ceil(length / max_substep)`` equal sub-steps per phase.

``max_substep`` bounds the step of either. :class:`IsolatorStepper` holds the history, the settled
state and the step size, and exposes them as plain numbers (:meth:`IsolatorStepper.get_state`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

from .validation import (MAX_ACCELERATION_ABS, MAX_ANGLE_ABS, MAX_RATE_ABS, ParameterError,
                         check_motion, spec, validate_dataclass)


def numpy_nextafter(x: float, toward: float) -> float:
    """The float after ``x`` towards ``toward``: numpy's IEEE 754 nextafter, for Python 3.8, whose
    ``math`` has none (``math.nextafter`` is 3.9+; the two agree bit for bit: tests/test_qzs_stepper.py)."""
    import numpy  # only where math.nextafter is missing (Python 3.8); the stepper computes in plain floats

    with numpy.errstate(over="ignore"):  # the float after the largest is inf, silently, as in math
        return float(numpy.nextafter(x, toward))


_nextafter = getattr(math, "nextafter", numpy_nextafter)

__all__ = ["N_SAMPLES", "DOPRI5", "RK4", "INTEGRATORS", "MIN_SUBSTEP", "MAX_STEPS",
           "MAX_INTERNAL_STEPS", "IntegrationError", "StepperSettings", "hermite_quintic", "newton_quintic", "polynomial", "rk4", "dopri5",
           "ContactTracker", "IsolatorStepper"]

N_SAMPLES = 6  # past theta samples kept: a quintic through them when the rates are estimated
DOPRI5, RK4 = 1, 2  # values of the FMU parameter ``integrator``
INTEGRATORS = {DOPRI5: "dopri5", RK4: "rk4"}
MIN_SUBSTEP = 1e-6  # s, smallest max_substep accepted (bounds the cost of an rk4 step)
# No communication step may run long (a host must not hang in fmi2DoStep): a step of H needs at
# least H / max_substep internal steps, at most MAX_STEPS (about 0.1 s of work); with the past it
# re-integrates (at most N_SAMPLES - 1 earlier steps) an integration stops after MAX_INTERNAL_STEPS.
MAX_STEPS = 10_000
MAX_INTERNAL_STEPS = (N_SAMPLES + 1) * MAX_STEPS


class IntegrationError(ArithmeticError):
    """An integration that cannot go on: too many steps, a step that underflows, no finite error."""


@dataclass(frozen=True)
class StepperSettings:
    """How the isolator FMU advances a communication step (its non-physical parameters).

    The default tolerances keep the integration error below the base-motion extrapolation error at
    every communication step from 1 ms to 1 s on the accuracy case of the FMU readme (measured:
    within 16 % of fixed-step RK4 with sub-steps of H/4 or less); a looser rtol is cheaper at long
    steps (see docs/performance.md).
    """

    use_rate_inputs: bool = spec(False, "", "false: estimate theta' and theta'' from the theta "
                                 "samples; true: use the inputs theta_dot and theta_ddot",
                                 kind="boolean")
    integrator: int = spec(DOPRI5, "", "1 = Dormand-Prince 5(4) with error control (rtol, atol), "
                           "2 = classical RK4 with fixed sub-steps of at most max_substep",
                           1, 2, kind="integer")
    rtol: float = spec(1e-8, "1", "relative error tolerance per internal step (integrator 1)",
                       1e-13, 1.0)
    atol: float = spec(1e-10, "rad", "absolute error tolerance per internal step on phi [rad] "
                       "and phi_dot [rad/s] (integrator 1)", 1e-16, 1.0)
    max_substep: float = spec(10.0, "s", "largest internal step (integrator 2: its sub-step)",
                              MIN_SUBSTEP, 10.0)

    def __post_init__(self) -> None:
        validate_dataclass(self)

Acceleration = Callable[[float, float, float, float, float], float]
Base = Callable[[float], "tuple[float, float, float]"]


# ---------------------------------------------------------------------------- base motion
def hermite_quintic(u: float, y0: float, v0: float, a0: float, y1: float, v1: float,
                    a1: float) -> list[float]:
    """Coefficients c[0..5] of the quintic p(s) = sum c_j s^j with (p, p', p'') = (y0, v0, a0) at
    s = 0 and (y1, v1, a1) at s = u (u != 0; u < 0 for a past sample)."""
    # With C_j = c_j u^j and the residuals R0, R1 u, R2 u^2 of the quadratic Taylor part at 0,
    # C3..C5 solve a fixed 3x3 system.
    R0 = y1 - (y0 + u * (v0 + 0.5 * a0 * u))
    R1 = (v1 - (v0 + a0 * u)) * u
    R2 = (a1 - a0) * u * u
    u3 = u * u * u
    return [y0, v0, 0.5 * a0, (10.0 * R0 - 4.0 * R1 + 0.5 * R2) / u3,
            (-15.0 * R0 + 7.0 * R1 - R2) / (u3 * u), (6.0 * R0 - 3.0 * R1 + 0.5 * R2) / (u3 * u * u)]


def newton_quintic(x: Sequence[float], y: Sequence[float], n: int) -> list[float]:
    """Monomial coefficients c[0..5] (in s = t - x[0]) of the polynomial of degree n - 1 through
    (x[j], y[j]), j < n, via Newton's divided differences (unused coefficients are 0)."""
    d = [y[j] for j in range(n)]
    for level in range(1, n):
        for j in range(n - 1, level - 1, -1):
            d[j] = (d[j] - d[j - 1]) / (x[j] - x[j - level])
    c = [0.0] * N_SAMPLES
    c[0] = d[n - 1]
    t0 = x[0]
    for k in range(n - 2, -1, -1):  # p <- p * (s - x_k) + d_k, degree grows by one
        xk = x[k] - t0
        for j in range(n - 1 - k, 0, -1):
            c[j] = c[j - 1] - xk * c[j]
        c[0] = d[k] - xk * c[0]
    return c


def polynomial(c: Sequence[float]) -> Base:
    """``base(s) -> (p(s), p'(s), p''(s))`` of the quintic with coefficients ``c`` (Horner)."""
    c0, c1, c2, c3, c4, c5 = c

    def base(s: float) -> tuple[float, float, float]:
        return (c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5)))),
                c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5))),
                2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5)))

    return base


# ---------------------------------------------------------------------------- end stop
class ContactTracker:
    """What an integration carries across the end stop's contact events (a model with ``stop``).

    ``accs[mode]`` is the model's acceleration in contact mode 0 (free), +1 (at +limit) or -1 (at
    -limit); ``mode``, ``contacts`` (entries into contact) and ``time`` (time spent in contact [s])
    are the counters at the point the integration has reached; ``at_dense`` the counters at the
    integrator's dense point, when it has passed it."""

    __slots__ = ("accs", "limit", "mode", "contacts", "time", "at_dense", "_mode_of")

    def __init__(self, model, mode: int, contacts: int, time: float):
        self.accs = (model.acceleration_in(0), model.acceleration_in(1), model.acceleration_in(-1))
        self.limit = model.stop.limit
        self._mode_of = model.stop.mode
        self.mode, self.contacts, self.time = mode, contacts, time
        self.at_dense = None

    def counters(self) -> tuple:
        return self.mode, self.contacts, self.time

    def gap(self, mode: int, psi: float) -> float:
        """> 0 while psi is where ``mode`` holds (free inside the limits, in contact beyond)."""
        if not mode:
            return self.limit - abs(psi)
        return mode * psi - self.limit

    def switch(self, psi: float) -> None:
        """Change mode at a contact event at psi: free -> the contact on psi's side, or back."""
        if self.mode:
            self.mode = 0
        else:
            self.mode = 1 if psi > 0.0 else -1
            self.contacts += 1

    def substep(self, h: float, psi: float) -> None:
        """A fixed sub-step of h ending at psi (rk4: the contact decided by the state)."""
        new = self._mode_of(psi)
        self.time += 0.5 * h * ((self.mode != 0) + (new != 0))
        if new and not self.mode:
            self.contacts += 1
        self.mode = new


def _dense_state(phi: float, phi_dot: float, hs: float, x: float, V, A):
    """(phi, phi') at the fraction x of a Dormand-Prince step of hs from its stages (Shampine's
    4th-order dense output; V = (V1, V3..V7), A likewise)."""
    q = [P1 * V[0] + P3 * V[1] + P4 * V[2] + P5 * V[3] + P6 * V[4] + P7 * V[5]
         for P1, P3, P4, P5, P6, P7 in _PT]
    r = [P1 * A[0] + P3 * A[1] + P4 * A[2] + P5 * A[3] + P6 * A[4] + P7 * A[5]
         for P1, P3, P4, P5, P6, P7 in _PT]
    return (phi + hs * x * (q[0] + x * (q[1] + x * (q[2] + x * q[3]))),
            phi_dot + hs * x * (r[0] + x * (r[1] + x * (r[2] + x * r[3]))))


def _contact_event(stop: ContactTracker, base: Base, s: float, hs: float, phi: float,
                   phi_dot: float, x_new: float, V, A):
    """Where in the accepted step [s, s + hs] the mode ``stop.mode`` stops holding.

    Returns None (it holds at the step's end and at its middle), ``math.inf`` (it does not hold at
    the start either: a graze shorter than the rounding, or the mode just switched there) or the
    time s* where the gap first changes sign, located by the Illinois method on the dense output to
    1e-13 of the step (returned just past the root, where the gap is < 0)."""
    mode = stop.mode

    def gap(x):
        if x == 1.0:
            return stop.gap(mode, x_new - base(s + hs)[0])
        return stop.gap(mode, _dense_state(phi, phi_dot, hs, x, V, A)[0] - base(s + x * hs)[0])

    g1 = gap(1.0)
    if g1 >= 0.0:
        gm = gap(0.5)
        if gm >= 0.0:
            return None
        b, gb = 0.5, gm
    else:
        b, gb = 1.0, g1
    a, ga = 0.0, stop.gap(mode, phi - base(s)[0])
    if ga <= 0.0:
        return math.inf
    side = 0
    for _ in range(200):
        if b - a <= 1e-13:
            break
        x = (a * gb - b * ga) / (gb - ga)
        if not a < x < b:
            x = 0.5 * (a + b)
        gx = gap(x)
        if gx < 0.0:
            b, gb = x, gx
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, ga = x, gx
            if side == 1:
                gb *= 0.5
            side = 1
    return s + b * hs


# ---------------------------------------------------------------------------- integrators
def rk4(acc: Acceleration, base: Base, s0: float, s1: float, phi: float, phi_dot: float,
        max_step: float, stop: "ContactTracker | None" = None) -> tuple[float, float, int]:
    """Classical RK4 from s0 to s1 in ``ceil((s1 - s0) / max_step)`` equal sub-steps.

    ``base(s) -> (theta, theta', theta'')``; returns (phi, phi', evaluations of acc). Sub-step
    times are s0 + i h from an integer counter, so no rounding drift accumulates. With an end stop
    (``stop``; ``acc`` decides the contact from the state) the contacts are counted at the sub-steps'
    ends and the time at the stop by the trapezoidal rule over them: RK4 resolves a contact to a
    sub-step, and is first-order accurate across it."""
    n_sub = max(1, math.ceil((s1 - s0) / max_step - 1e-9))
    if n_sub > MAX_INTERNAL_STEPS:
        raise IntegrationError(f"{n_sub} RK4 sub-steps of {max_step!r} s over {s1 - s0!r} s: at "
                               f"most {MAX_INTERNAL_STEPS}")
    h = (s1 - s0) / n_sub
    hh = 0.5 * h
    h6 = h / 6.0
    b = base(s0)
    for i in range(n_sub):
        m = base(s0 + (i + 0.5) * h)
        e = base(s0 + (i + 1) * h)
        k1 = acc(phi, phi_dot, *b)
        v2 = phi_dot + hh * k1
        k2 = acc(phi + hh * phi_dot, v2, *m)
        v3 = phi_dot + hh * k2
        k3 = acc(phi + hh * v2, v3, *m)
        v4 = phi_dot + h * k3
        k4 = acc(phi + h * v3, v4, *e)
        phi, phi_dot = (phi + h6 * (phi_dot + 2.0 * (v2 + v3) + v4),
                        phi_dot + h6 * (k1 + 2.0 * (k2 + k3) + k4))
        b = e
        if stop is not None:
            stop.substep(h, phi - e[0])
    return phi, phi_dot, 4 * n_sub


# Dormand & Prince (1980), RK5(4)7M, as tabulated in scipy.integrate.RK45 (the tests compare them).
_C2, _C3, _C4, _C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# error estimate: (5th-order - 4th-order) solution / h
_E1, _E3, _E4, _E5, _E6, _E7 = (-71 / 57600, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525,
                                1 / 40)
# dense output (Shampine 1986): y(s + x h) = y + h sum_j (sum_i P[i][j] k_i) x^(j+1)
_P = ((1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432),
      (0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799),
      (0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072),
      (0.0, 127303824393 / 49829197408, -318862633887 / 49829197408,
       701980252875 / 199316789632),
      (0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844),
      (0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423))  # k1, k3..k7
_PT = tuple(zip(*_P))  # by power of x: the coefficients of k1, k3..k7
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
#: A graze (psi touches the limit and neither mode holds past it) is stepped over in steps this
#: short [s]; the error it leaves is of the order of the stop's torque over it
GRAZE_STEP = 1e-9


def _rms2(a: float, b: float) -> float:
    return math.sqrt(0.5 * (a * a + b * b))


def _initial_step(acc: Acceleration, base: Base, s0: float, length: float, phi: float,
                  phi_dot: float, a0: float, rtol: float, atol: float,
                  max_step: float) -> float:
    """scipy's ``select_initial_step`` (Hairer, Norsett, Wanner, sec. II.4) for order 4 errors."""
    sx = atol + abs(phi) * rtol
    sv = atol + abs(phi_dot) * rtol
    d0 = _rms2(phi / sx, phi_dot / sv)
    d1 = _rms2(phi_dot / sx, a0 / sv)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, length)
    v1 = phi_dot + h0 * a0
    a1 = acc(phi + h0 * phi_dot, v1, *base(s0 + h0))
    d2 = _rms2((v1 - phi_dot) / sx, (a1 - a0) / sv) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, length, max_step)


def dopri5(acc: Acceleration, base: Base, s0: float, s1: float, phi: float, phi_dot: float,
           h: float, rtol: float, atol: float, max_step: float = math.inf,
           s_dense: float | None = None, a0: float | None = None,
           max_steps: int = MAX_INTERNAL_STEPS, stop: ContactTracker | None = None):
    """Dormand-Prince 5(4) with step-size control from s0 to s1 > s0.

    ``h`` is the step to try first (<= 0: chosen as scipy does); ``a0`` the acceleration at s0 if
    known. Errors are controlled per step in the RMS norm over (phi, phi') with the scale
    atol + rtol max(|y_old|, |y_new|). Steps are clipped to end on s1 and to at most ``max_step``.

    Returns ``(phi, phi', acc at s1, h_next, nfev, dense)``: ``h_next`` is the step the controller
    proposes next (carry it to the next call), ``dense`` the state (phi, phi') at ``s_dense``
    (s0 <= s_dense <= s1) from the dense output of the step that covers it, or None. Raises
    :class:`IntegrationError` after ``max_steps`` accepted steps, when a step underflows, or when
    the error estimate is not finite.

    With an end stop (``stop``, a :class:`ContactTracker`; ``acc`` is then unused) every step
    integrates the smooth equation of one contact mode, ``stop.accs[stop.mode]``. An accepted step
    whose end (or middle) is outside its mode is not taken: the contact event is located on its
    dense output (:func:`_contact_event`), the step is recomputed to end there (its error
    controlled as any other), and the mode switches at its end, with a fresh acceleration (no
    first-same-as-last across an event). So the error control meets its tolerance on both sides of
    every contact, and ``stop`` counts the contacts and the time in contact on the way.
    """
    nfev = 0
    if stop is not None:
        acc = stop.accs[stop.mode]
    if a0 is None:
        a0 = acc(phi, phi_dot, *base(s0))
        nfev += 1
    if not h > 0.0:
        h = _initial_step(acc, base, s0, s1 - s0, phi, phi_dot, a0, rtol, atol, max_step)
        nfev += 1
    dense = None
    if s_dense is not None and s_dense <= s0:
        dense = (phi, phi_dot)
        s_dense = None
        if stop is not None:
            stop.at_dense = stop.counters()
    s = s0
    steps = 0
    switched_at = math.nan  # where the mode last switched without a step
    while s < s1:
        steps += 1
        if steps > max_steps:
            raise IntegrationError(f"the error control needed more than {max_steps} steps "
                                   f"(the last {h:.3g} s long at t = {s:.6g} s)")
        h_try = h if h < max_step else max_step
        min_step = 10.0 * abs(_nextafter(s, math.inf) - s)
        rejected = False
        landing = switch = False  # the step ends on a contact event; the mode switches there
        while True:
            if h_try < min_step or not h_try > 0.0:
                raise IntegrationError(f"the error control's step fell to {h_try:.3g} s at "
                                       f"t = {s:.6g} s")
            s_new = s + h_try
            clipped = s_new >= s1
            if clipped:
                s_new = s1
            elif s_dense is not None and s < s_dense < s_new:
                # A step the error control shortened lands on s_dense: there the 4th-order dense
                # output would carry an error of the order of the tolerance into every
                # communication step (measured: 10-60x the tolerance over 120 s). A step that
                # reaches s1 is shorter than the control allows, and its dense output is good.
                s_new = s_dense
                clipped = True
                landing = switch = False  # a contact event past s_dense: found from there
            hs = s_new - s
            # stages: k_i = (V_i, A_i), V the stage rate (phi' ), A the stage acceleration
            V1, A1 = phi_dot, a0
            V2 = phi_dot + hs * (_A21 * A1)
            A2 = acc(phi + hs * (_A21 * V1), V2, *base(s + _C2 * hs))
            V3 = phi_dot + hs * (_A31 * A1 + _A32 * A2)
            A3 = acc(phi + hs * (_A31 * V1 + _A32 * V2), V3, *base(s + _C3 * hs))
            V4 = phi_dot + hs * (_A41 * A1 + _A42 * A2 + _A43 * A3)
            A4 = acc(phi + hs * (_A41 * V1 + _A42 * V2 + _A43 * V3), V4, *base(s + _C4 * hs))
            V5 = phi_dot + hs * (_A51 * A1 + _A52 * A2 + _A53 * A3 + _A54 * A4)
            A5 = acc(phi + hs * (_A51 * V1 + _A52 * V2 + _A53 * V3 + _A54 * V4), V5,
                     *base(s + _C5 * hs))
            V6 = phi_dot + hs * (_A61 * A1 + _A62 * A2 + _A63 * A3 + _A64 * A4 + _A65 * A5)
            A6 = acc(phi + hs * (_A61 * V1 + _A62 * V2 + _A63 * V3 + _A64 * V4 + _A65 * V5), V6,
                     *base(s_new))
            x_new = phi + hs * (_B1 * V1 + _B3 * V3 + _B4 * V4 + _B5 * V5 + _B6 * V6)
            V7 = v_new = phi_dot + hs * (_B1 * A1 + _B3 * A3 + _B4 * A4 + _B5 * A5 + _B6 * A6)
            A7 = acc(x_new, v_new, *base(s_new))
            nfev += 6
            ex = hs * (_E1 * V1 + _E3 * V3 + _E4 * V4 + _E5 * V5 + _E6 * V6 + _E7 * V7)
            ev = hs * (_E1 * A1 + _E3 * A3 + _E4 * A4 + _E5 * A5 + _E6 * A6 + _E7 * A7)
            ax, av, anx, anv = abs(phi), abs(phi_dot), abs(x_new), abs(v_new)
            err = _rms2(ex / (atol + (ax if ax > anx else anx) * rtol),
                        ev / (atol + (av if av > anv else anv) * rtol))
            if err < 1.0:
                if stop is not None and not landing:
                    event = _contact_event(stop, base, s, hs, phi, phi_dot, x_new,
                                           (V1, V3, V4, V5, V6, V7), (A1, A3, A4, A5, A6, A7))
                    if event is not None:
                        if event == math.inf or event - s <= min_step:
                            if switched_at != s:  # the event is here: switch, then step
                                switched_at = s
                                stop.switch(phi - base(s)[0])
                                acc = stop.accs[stop.mode]
                                a0 = acc(phi, phi_dot, *base(s))
                                nfev += 1
                                continue
                            # neither mode holds past s: a graze at the limit itself
                            if hs > GRAZE_STEP:
                                h_try = 0.5 * hs
                                continue
                            switch = True  # leave the mode at the end of this short step
                        else:
                            h_try = event - s
                            landing = switch = True
                            continue
                factor = _MAX_FACTOR if err == 0.0 else min(_MAX_FACTOR,
                                                            _SAFETY * err ** -0.2)
                if rejected:
                    factor = min(1.0, factor)
                break
            if not math.isfinite(err):
                raise IntegrationError(f"the solution became non-finite at t = {s:.6g} s")
            h_try = hs * max(_MIN_FACTOR, _SAFETY * err ** -0.2)
            rejected = True
            landing = switch = False
        if stop is not None:
            before = stop.counters()
            if stop.mode:
                stop.time += hs
            if switch:
                stop.switch(x_new - base(s_new)[0])
            if s_dense is not None and s_dense <= s_new:
                stop.at_dense = stop.counters() if s_dense == s_new else (
                    before[0], before[1], before[2] + (s_dense - s if before[0] else 0.0))
        if s_dense is not None and s_dense <= s_new:
            if s_dense == s_new:
                dense = (x_new, v_new)
            else:
                x = (s_dense - s) / hs
                q = [P1 * V1 + P3 * V3 + P4 * V4 + P5 * V5 + P6 * V6 + P7 * V7
                     for P1, P3, P4, P5, P6, P7 in _PT]
                r = [P1 * A1 + P3 * A3 + P4 * A4 + P5 * A5 + P6 * A6 + P7 * A7
                     for P1, P3, P4, P5, P6, P7 in _PT]
                dense = (phi + hs * x * (q[0] + x * (q[1] + x * (q[2] + x * q[3]))),
                         phi_dot + hs * x * (r[0] + x * (r[1] + x * (r[2] + x * r[3]))))
            s_dense = None
        h_new = hs * factor
        # a step shortened to end on s1 (or on a contact event) says little about the step the
        # solution allows
        h = h_new if not (clipped or landing) or h_new > h else h
        phi, phi_dot, a0 = x_new, v_new, A7
        s = s_new
        if switch:
            acc = stop.accs[stop.mode]
            a0 = acc(phi, phi_dot, *base(s))
            nfev += 1
    return phi, phi_dot, a0, (h if h < max_step else max_step), nfev, dense


# ---------------------------------------------------------------------------- the stepper
class IsolatorStepper:
    """The isolator's state across communication steps, in plain floats.

    ``model`` is a :class:`~.qzs_dynamics.FullMechanism` or :class:`~.qzs_dynamics.ReducedModel`
    (anything with ``acceleration(phi, phi', theta, theta', theta'')``), ``settings`` a
    :class:`StepperSettings` (or its fields as keywords). ``use_rate_inputs``: fit the quintic
    Hermite polynomial to (theta, theta', theta'') at t_n and t_{n-1}, else the quintic through
    theta at t_n and the 5 previous points. ``integrator``: :data:`DOPRI5` (tolerances ``rtol``,
    ``atol`` on phi [rad] and phi' [rad/s]) or :data:`RK4`; ``max_substep`` [s] bounds the internal
    step of either.

    Use: :meth:`start` at the start time, then :meth:`step` once per communication step with the
    inputs at its start; the outputs are the attributes ``phi``, ``phi_dot``, ``phi_ddot`` and
    ``theta`` (the extrapolated base angle at the step's end, consistent with phi).
    """

    def __init__(self, model, settings: StepperSettings | None = None, **fields):
        if settings is None:
            settings = StepperSettings(**fields)
        elif fields:
            raise TypeError("IsolatorStepper: give settings or keyword fields, not both")
        self.model = model
        self.settings = settings
        self.use_rate_inputs = bool(settings.use_rate_inputs)
        self.integrator = int(settings.integrator)
        self.rtol, self.atol = float(settings.rtol), float(settings.atol)
        self.max_substep = float(settings.max_substep)
        self._acc = model.acceleration
        self._stop = getattr(model, "stop", None)  # an end stop (qzs_dynamics.EndStop) or None
        self.nfev = 0  # evaluations of the model's acceleration so far (a diagnostic, not state)
        self.failure = ""  # why the last step returned False
        self.start(0.0, 0.0, 0.0)

    # pickling: model, settings and the plain-number state (the bound method is rebuilt)
    def __getstate__(self) -> dict:
        return {"model": self.model, "settings": self.settings, "state": self.get_state()}

    def __setstate__(self, d: dict) -> None:
        self.__init__(d["model"], d["settings"])
        self.set_state(d["state"])

    # ------------------------------------------------------------------ state
    STATE_LENGTH = 1 + 4 * N_SAMPLES + 8 + 6

    def get_state(self) -> tuple:
        """The whole dynamic state as a flat tuple of ``STATE_LENGTH`` plain numbers::

            (n_samples: int,
             t[6], theta[6], theta_dot[6], theta_ddot[6]   sample history, newest first [s, rad...]
             t_settled, phi_settled, phi_dot_settled,      settled state [s, rad, rad/s]
             step_size,                                    dopri5's next step, 0 = not chosen [s]
             phi, phi_dot, phi_ddot, theta,                outputs at the last point reached
             stop mode, contacts, time [s] settled,        the end stop's counters (whole numbers
             stop mode, contacts, time [s] at the outputs)  as floats; all 0 without a stop)
        """
        return (self._n, *self._ht, *self._hth, *self._hthd, *self._hthdd,
                self._ts, self._phis, self._phids, self._h, self.phi, self.phi_dot,
                self.phi_ddot, self.theta,
                *(float(x) for x in self._stop_settled),
                float(self.stop_mode), float(self.stop_contacts), float(self.stop_time))

    def set_state(self, state: Sequence, t_start: float | None = None,
                  t_next: float | None = None) -> None:
        """Restore a state from :meth:`get_state` (a restored run continues bit-identically).

        With ``t_start`` (when the run started) and ``t_next`` (where its last step ended), the
        state is first checked against what a run can reach (:meth:`check_state`)."""
        if len(state) != self.STATE_LENGTH:
            raise ParameterError("state", f"{len(state)} numbers", f"{self.STATE_LENGTH} numbers")
        if t_start is not None:
            self.check_state(state, t_start, t_next)
        n = int(state[0])
        if not 0 <= n <= N_SAMPLES:
            raise ParameterError("state[0] (samples held)", n, f"0 <= n <= {N_SAMPLES}")
        self._n = n
        f = [float(x) for x in state[1:]]
        k = N_SAMPLES
        counters = f[4 * k + 8:]
        for i, (what, x) in enumerate(zip(("mode", "contacts", "time") * 2, counters)):
            where = f"state[{4 * k + 9 + i}] (stop {what}{' settled' if i < 3 else ''})"
            if what == "mode" and x not in (-1.0, 0.0, 1.0):
                raise ParameterError(where, x, "-1, 0 or 1")
            if what == "contacts" and not (0.0 <= x <= 2.0 ** 53 and x == int(x)):
                raise ParameterError(where, x, f"a whole number 0 <= n <= {2 ** 53}")
            if what == "time" and not (0.0 <= x < math.inf):
                raise ParameterError(where, x, "a finite time >= 0 s", "s")
        self._ht, self._hth, self._hthd, self._hthdd = f[:k], f[k:2 * k], f[2 * k:3 * k], f[3 * k:4 * k]
        (self._ts, self._phis, self._phids, self._h, self.phi, self.phi_dot, self.phi_ddot,
         self.theta) = f[4 * k:4 * k + 8]
        self._stop_settled = (int(counters[0]), int(counters[1]), counters[2])
        self.stop_mode, self.stop_contacts, self.stop_time = (int(counters[3]), int(counters[4]),
                                                              counters[5])

    def check_state(self, state: Sequence, t_start: float, t_next: float) -> None:
        """Raise :class:`ParameterError` naming the entry unless ``state`` (as :meth:`get_state`)
        is one a run started at ``t_start`` can be in when its last step ended at ``t_next``:
        every number finite, angles, rates and accelerations within MOTION_LIMITS, the samples'
        times strictly decreasing from before ``t_next`` to ``t_start`` at the earliest, unused
        sample slots zero, the settled time where :meth:`step` leaves it, the step size within
        [0, max_substep], and the outputs those of the motion the samples give at ``t_next``
        (theta the base polynomial there, phi'' the model's acceleration)."""
        k = N_SAMPLES
        n = state[0]
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= k:
            raise ParameterError("stepper samples held", n, f"an integer 0 <= n <= {k}")
        f = tuple(state[1:])
        ht, hth, hthd, hthdd = f[:k], f[k:2 * k], f[2 * k:3 * k], f[3 * k:4 * k]
        ts, phis, phids, h, phi, phi_dot, phi_ddot, theta = f[4 * k:4 * k + 8]
        counters = f[4 * k + 8:]
        elapsed = t_next - t_start
        for i in (2, 5):  # the time spent at the end stop: at most the time since the start
            if not counters[i] <= elapsed + 1e-9 * max(1.0, abs(t_next)):
                raise ParameterError(f"stepper stop time{' settled' if i == 2 else ''}", counters[i],
                                     f"at most the {elapsed!r} s since the start", "s")
        rated = self.use_rate_inputs
        for j in range(k):
            for name, x, unit in ((f"sample time t[{j}]", ht[j], "s"), (f"sample theta[{j}]", hth[j], "rad"),
                                  (f"sample theta_dot[{j}]", hthd[j], "rad/s"),
                                  (f"sample theta_ddot[{j}]", hthdd[j], "rad/s2")):
                check_motion("stepper " + name, x, unit)
                if j >= n and x != 0.0:
                    raise ParameterError("stepper " + name, x, f"0 (the stepper holds {n} samples)", unit)
            if not rated and (hthd[j] != 0.0 or hthdd[j] != 0.0):
                raise ParameterError(f"stepper sample rates [{j}]", (hthd[j], hthdd[j]),
                                     "0 without use_rate_inputs")
        for name, x, unit in (("settled time", ts, "s"), ("settled phi", phis, "rad"),
                              ("settled phi_dot", phids, "rad/s"), ("phi", phi, "rad"),
                              ("phi_dot", phi_dot, "rad/s"), ("phi_ddot", phi_ddot, "rad/s2"),
                              ("theta", theta, "rad")):
            check_motion("stepper " + name, x, unit)
        if not 0.0 <= h <= self.max_substep:
            raise ParameterError("stepper step size", h, f"0 <= h <= max_substep = {self.max_substep!r}", "s")
        tol = 1e-9 * max(1.0, abs(t_start), abs(t_next))
        if n == 0:
            if ts != t_start or phis != phi or phids != phi_dot:
                raise ParameterError("stepper settled state", (ts, phis, phids),
                                     f"the start ({t_start!r} s, phi, phi_dot) before the first step")
            return
        for j in range(n - 1):
            if not ht[j] > ht[j + 1]:
                raise ParameterError(f"stepper sample time t[{j + 1}]", ht[j + 1],
                                     f"before t[{j}] = {ht[j]!r} s", "s")
        if ht[n - 1] < t_start - tol:
            raise ParameterError(f"stepper sample time t[{n - 1}]", ht[n - 1],
                                 f"not before the start time {t_start!r} s", "s")
        H = t_next - ht[0]
        if not 0.0 < H <= MAX_STEPS * self.max_substep * (1 + 1e-9):
            raise ParameterError("stepper sample time t[0]", ht[0], f"the start of the last step, "
                                 f"before its end {t_next!r} s by at most {MAX_STEPS * self.max_substep:g} s", "s")
        settled = ht[0] if n >= (2 if rated else N_SAMPLES) else ht[n - 1]
        if ts != settled:
            raise ParameterError("stepper settled time", ts, f"{settled!r} (with {n} samples)", "s")
        base = polynomial(self._coefficients(ht, hth, hthd, hthdd, n))
        b = base(H)
        if not abs(theta - b[0]) <= 1e-9 * (1.0 + abs(theta)) + abs(b[1]) * tol:
            raise ParameterError("stepper theta", theta, f"the base polynomial's {b[0]!r} at the step's end", "rad")
        if counters[3] != 0.0 or counters[0] != 0.0:
            return  # at the end stop: phi'' holds the stop's torque too (not recomputed here)
        acc = self._acc(phi, phi_dot, *b)
        if not abs(phi_ddot - acc) <= 1e-6 * (1.0 + abs(acc)):
            raise ParameterError("stepper phi_ddot", phi_ddot, f"the model's acceleration {acc!r} "
                                 f"there", "rad/s2")

    def _coefficients(self, ht, hth, hthd, hthdd, n: int) -> list[float]:
        """The base polynomial's coefficients from the samples (as :meth:`step` fits them)."""
        if self.use_rate_inputs:
            if n < 2:
                return [hth[0], hthd[0], 0.5 * hthdd[0], 0.0, 0.0, 0.0]
            return hermite_quintic(ht[1] - ht[0], hth[0], hthd[0], hthdd[0], hth[1], hthd[1], hthdd[1])
        return newton_quintic(ht, hth, n)

    # ------------------------------------------------------------------ stepping
    def start(self, t0: float, phi0: float, phi_dot0: float, theta: float = 0.0,
              theta_dot: float = 0.0, theta_ddot: float = 0.0) -> None:
        """Initial state at ``t0``; the outputs are set from it and the inputs given (the rates are
        used only with ``use_rate_inputs``). No sample is recorded yet."""
        self._n = 0  # samples held; index 0 is the newest
        zeros = [0.0] * N_SAMPLES
        self._ht, self._hth, self._hthd, self._hthdd = list(zeros), list(zeros), list(zeros), list(zeros)
        self._ts, self._phis, self._phids = float(t0), float(phi0), float(phi_dot0)
        self._h = 0.0
        self.phi, self.phi_dot = float(phi0), float(phi_dot0)
        self.set_inputs_at_start(theta, theta_dot, theta_ddot)

    def set_inputs_at_start(self, theta: float, theta_dot: float = 0.0,
                            theta_ddot: float = 0.0) -> None:
        """Recompute the outputs at the start time for new inputs (before the first step)."""
        if not self.use_rate_inputs:
            theta_dot = theta_ddot = 0.0
        self.theta = float(theta)
        self.phi_ddot = self._acc(self.phi, self.phi_dot, theta, theta_dot, theta_ddot)
        # the end stop's counters: starting beyond the limit is a contact
        mode = self._stop.mode(self.phi - self.theta) if self._stop is not None else 0
        self.stop_mode, self.stop_contacts, self.stop_time = mode, int(mode != 0), 0.0
        self._stop_settled = (self.stop_mode, self.stop_contacts, self.stop_time)

    def _history_with(self, t: float, theta: float, theta_dot: float, theta_ddot: float):
        """The sample history with (t, theta...) added as the newest, as new lists and count."""
        ht, n = self._ht, self._n
        lists = (ht, self._hth, self._hthd, self._hthdd)
        tol = 1e-12 * max(1.0, abs(t))
        if n and t <= ht[0] + tol:
            if t < ht[0] - tol:
                n = 0  # the host went back in time without restoring a state: forget the samples
                lists = tuple([0.0] * N_SAMPLES for _ in lists)
            else:  # the same communication point again: replace its sample
                n -= 1
                lists = tuple(x[1:] + x[:1] for x in lists)
        new = tuple([v] + x[:-1] for v, x in zip((t, theta, theta_dot, theta_ddot), lists))
        return new, min(n + 1, N_SAMPLES)

    def step(self, t: float, H: float, theta: float, theta_dot: float = 0.0,
             theta_ddot: float = 0.0) -> bool:
        """Advance from the communication point ``t`` to ``t + H`` with the inputs at ``t``.

        Returns False, with the state unchanged and the reason in ``failure``, when the step would
        need more than :data:`MAX_STEPS` internal steps of ``max_substep``, when the integration
        cannot go on (:class:`IntegrationError`) or when the solution is not finite."""
        self.failure = ""
        n_min = math.ceil(H / self.max_substep - 1e-9)
        if n_min > MAX_STEPS:
            what = "RK4 sub-steps" if self.integrator == RK4 else "internal steps"
            self.failure = (f"a step of {H!r} s needs {float(n_min):.6g} {what} of max_substep = "
                            f"{self.max_substep!r} s; at most {MAX_STEPS} per fmi2DoStep: use "
                            f"communication steps <= {MAX_STEPS * self.max_substep:g} s")
            return False
        if not self.use_rate_inputs:
            theta_dot = theta_ddot = 0.0
        (ht, hth, hthd, hthdd), n = self._history_with(t, theta, theta_dot, theta_ddot)
        if n == 1:  # first sample, or the host went back in time: restart from here
            ts, phis, phids = t, self.phi, self.phi_dot
        else:
            ts, phis, phids = self._ts, self._phis, self._phids
        base = polynomial(self._coefficients(ht, hth, hthd, hthdd, n))
        acc = self._acc
        s_settled = ts - t  # <= 0
        h = self._h
        stop = None
        if self._stop is not None:  # the counters at the settled state (n == 1: at the outputs)
            stop = ContactTracker(self.model, *(self._stop_settled if n > 1 else
                                                (self.stop_mode, self.stop_contacts,
                                                 self.stop_time)))
        try:
            if self.integrator == DOPRI5:
                phi, phi_dot, phi_ddot, h, nfev, dense = dopri5(
                    acc, base, s_settled, H, phis, phids, h, self.rtol, self.atol,
                    self.max_substep, s_dense=0.0, stop=stop)
                phi_t, phi_dot_t = dense if dense is not None else (math.nan, math.nan)
            else:
                phi, phi_dot, nfev = phis, phids, 0
                if s_settled < 0.0:  # correct: re-integrate to t with the interpolating polynomial
                    phi, phi_dot, k = rk4(acc, base, s_settled, 0.0, phi, phi_dot,
                                          self.max_substep, stop)
                    nfev += k
                phi_t, phi_dot_t = phi, phi_dot
                if stop is not None:
                    stop.at_dense = stop.counters()
                phi, phi_dot, k = rk4(acc, base, 0.0, H, phi, phi_dot, self.max_substep,
                                      stop)  # predict
                phi_ddot = acc(phi, phi_dot, *base(H))
                nfev += k + 1
        except IntegrationError as exc:
            self.failure = f"in the step from t = {t!r} s: {exc}; the step is discarded"
            return False
        self.nfev += nfev
        if not (math.isfinite(phi) and math.isfinite(phi_dot) and math.isfinite(phi_ddot)
                and math.isfinite(phi_t) and math.isfinite(phi_dot_t)):
            self.failure = (f"the solution became non-finite in the step from t = {t!r} s; the "
                            f"step is discarded")
            return False
        theta_end = base(H)[0]
        if not (abs(phi) <= MAX_ANGLE_ABS and abs(phi_t) <= MAX_ANGLE_ABS and abs(theta_end) <= MAX_ANGLE_ABS
                and abs(phi_dot) <= MAX_RATE_ABS and abs(phi_dot_t) <= MAX_RATE_ABS
                and abs(phi_ddot) <= MAX_ACCELERATION_ABS):
            self.failure = (f"the step from t = {t!r} s leaves the motion's limits (phi = {phi!r} rad, "
                            f"phi_dot = {phi_dot!r} rad/s, phi_ddot = {phi_ddot!r} rad/s2, theta = "
                            f"{theta_end!r} rad; limits +-{MAX_ANGLE_ABS:g} rad, +-{MAX_RATE_ABS:g} rad/s, "
                            f"+-{MAX_ACCELERATION_ABS:g} rad/s2); the step is discarded")
            return False
        self._ht, self._hth, self._hthd, self._hthdd, self._n = ht, hth, hthd, hthdd, n
        if n >= (2 if self.use_rate_inputs else N_SAMPLES):
            # the polynomial had its full degree: the state at t is final
            self._ts, self._phis, self._phids = t, phi_t, phi_dot_t
            if stop is not None:  # set wherever the dense state at t is (phi_t finite)
                self._stop_settled = stop.at_dense
        else:
            self._ts, self._phis, self._phids = ts, phis, phids
            if stop is not None and n == 1:
                self._stop_settled = (self.stop_mode, self.stop_contacts, self.stop_time)
        if stop is not None:
            self.stop_mode, self.stop_contacts, self.stop_time = stop.counters()
        self._h = h
        self.phi, self.phi_dot, self.phi_ddot = phi, phi_dot, phi_ddot
        self.theta = theta_end
        return True
