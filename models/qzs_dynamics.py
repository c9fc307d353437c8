"""Equations of motion of the isolator with the base motion theta(t) prescribed (docs/derivation.md
section 4).

Full 1-DOF mechanism (exact Lagrangian of the 8 bodies)::

    I_eff phi'' + C(psi) theta'' - C'(psi) theta'^2 + g S(h) sin(phi) + M_k(psi)
        + Q_damping + Q_friction = 0,        psi = phi - theta

(plus g Sx cos(phi) when the masses are not mirror-symmetric; Sx = 0 for Table 1)

    Q_damping = c (dl_s/dpsi)^2 psi'                      (a) damper along the spring [N s/m]
              + c_t psi'                                  (b) torsional damping [N m s/rad]
              + c_paper (l4^2 phi' + sqrt2 l4 d3 cos(psi) theta')  (c) Eq. (14)'s |d(M-N)/dt|^2
    Q_friction = T_f tanh(psi'/friction_rate),  T_f = mu r_b joint_load

Coulomb friction is regularised with tanh so that the right-hand side stays smooth for explicit
integrators: below ``friction_rate`` the friction torque falls off linearly (a viscous band of
slope T_f/friction_rate); far above it, it is the Coulomb value T_f sgn(psi'). All 10 joints turn by
+-psi, so the friction torque acts on psi'.

Reduced model, the paper's Eq. (17) with its sign corrected (erratum 14), in the relative angle::

    I_phi psi'' + (c_t + c (dl_s/dpsi)^2) psi' + M(psi) + Q_friction = -I_phi theta''
    M(psi) = lambda1 psi^3 + lambda2 psi^5 + lambda3 psi^7   (or the exact spring torque M_k)

It assumes h = h_c (no gravity term) and drops the inertial coupling C.

**End stop** (``stop_law`` 1 or 2; off by default): a travel limit |psi| <= psi_limit enforced by a
penalty torque T_s on psi, added to Q of either model (:class:`EndStop`)::

    delta = psi - psi_limit (psi > psi_limit),  psi + psi_limit (psi < -psi_limit),  0 otherwise
    T_s = k_s delta + c_s psi'                                   (1) linear spring-dashpot
    T_s = k_s delta (1 + 3/2 alpha sgn(delta) psi'), T_s delta >= 0   (2) Hunt-Crossley

A model with a stop is :class:`FullMechanismWithStop` / :class:`ReducedModelWithStop` (what
``FullMechanism(params)`` and ``ReducedModel(params)`` return when ``params.stop_law`` is not 0), so
the models without one run exactly the code they ran before. Its ``acceleration`` decides contact
from the state; ``acceleration_in(mode)`` is the smooth acceleration of one contact mode (0 free,
+1 at +psi_limit, -1 at -psi_limit), which the integrators use between the contact events they
locate (``simulate`` with solve_ivp's events, ``qzs_stepper.dopri5`` with its dense output).

Both models give the
absolute platform acceleration phi'' from (phi, phi', theta, theta', theta''), in plain floats: the
FMU calls them at every sub-step, where a numpy call would cost microseconds.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import qzs_mechanism as mech
from .qzs_params import STOP_HUNT_CROSSLEY, STOP_NONE, IsolatorParameters
from .validation import LimitError, ParameterError, numerical_reason

Excitation = Callable[[float], "tuple[float, float, float]"]


def spring_constants(p: IsolatorParameters) -> tuple[float, float, float, float]:
    """The spring in plain floats, for the per-step acceleration:
    l_s(psi)^2 = len2_const + len2_cos cos(psi) (len2_const = l4^2 + 2 d3^2, len2_cos = 2 sqrt2 l4 d3),
    dl_s/dpsi = -arm sin(psi) / l_s (arm = sqrt2 l4 d3), and the spring torque on psi is
    k_arm sin(psi) (l5 - l_s) / l_s (k_arm = k arm)."""
    arm = math.sqrt(2.0) * p.l4 * p.d3
    return p.l4 ** 2 + 2.0 * p.d3 ** 2, 2.0 * arm, arm, p.k * arm


class FullMechanism:
    """The exact 1-DOF equation of the reconstructed mechanism."""

    name = "full"

    def __new__(cls, params: IsolatorParameters | None = None):
        if cls is FullMechanism and params is not None and params.stop_law != STOP_NONE:
            cls = FullMechanismWithStop
        return object.__new__(cls)

    def __init__(self, params: IsolatorParameters | None = None):
        p = params if params is not None else IsolatorParameters()
        self.params = p
        self.I_eff = mech.effective_inertia(p)
        self.Ca, self.Cb = mech.coupling_coefficients(p)
        self.gS = p.g * mech.first_moment(p)
        self.gSx = p.g * mech.lateral_moment(p)  # 0 unless the masses are asymmetric
        self._len2_const, self._len2_cos, self._arm, self._k_arm = spring_constants(p)
        self._l5 = p.l5
        self._c, self._c_t, self._c_p = p.c, p.c_t, p.c_paper
        self._c_p_l4sq = p.c_paper * p.l4 ** 2
        self.T_f = p.mu * p.r_b * p.joint_load
        self._inv_rate = 1.0 / p.friction_rate
        self._inv_I = 1.0 / self.I_eff

    def acceleration(self, phi: float, phi_dot: float, theta: float, theta_dot: float,
                     theta_ddot: float) -> float:
        """phi'' [rad/s^2] (absolute), all arguments plain floats."""
        psi = phi - theta
        psi_dot = phi_dot - theta_dot
        s = math.sin(psi)
        co = math.cos(psi)
        ls = math.sqrt(self._len2_const + self._len2_cos * co)
        dl = -self._arm * s / ls
        Q = self._k_arm * s * (self._l5 - ls) / ls + self.gS * math.sin(phi)
        if self.gSx:
            Q += self.gSx * math.cos(phi)
        Q += (self._c * dl * dl + self._c_t) * psi_dot
        if self._c_p:
            Q += self._c_p_l4sq * phi_dot + self._c_p * self._arm * co * theta_dot
        if self.T_f:
            Q += self.T_f * math.tanh(psi_dot * self._inv_rate)
        C = self.Ca * co + self.Cb * s
        dC = -self.Ca * s + self.Cb * co
        return (dC * theta_dot * theta_dot - C * theta_ddot - Q) * self._inv_I

    def acceleration_numbers(self) -> dict:
        """The numbers :meth:`acceleration` reads, by name (``kind`` "full"): what a compiled copy
        of the equation takes from the model (rockiso.fmu_src.compiled_isolator), so that the
        parameters keep their one definition here."""
        return {"kind": "full", "inv_I": self._inv_I, "Ca": self.Ca, "Cb": self.Cb, "gS": self.gS,
                "gSx": self.gSx, "len2_const": self._len2_const, "len2_cos": self._len2_cos, "arm": self._arm,
                "k_arm": self._k_arm, "l5": self._l5, "c": self._c, "c_t": self._c_t, "c_p": self._c_p,
                "c_p_l4sq": self._c_p_l4sq, "T_f": self.T_f, "inv_rate": self._inv_rate}

    def energy(self, phi: float, phi_dot: float, theta: float = 0.0, theta_dot: float = 0.0) -> float:
        """Kinetic plus potential energy [J] (closed form; exact conservation only for a fixed base)."""
        p = self.params
        psi = phi - theta
        C = self.Ca * math.cos(psi) + self.Cb * math.sin(psi)
        T = 0.5 * self.I_eff * phi_dot ** 2 + C * theta_dot * phi_dot
        ls = math.sqrt(self._len2_const + self._len2_cos * math.cos(psi))
        V = -self.gS * math.cos(phi) + self.gSx * math.sin(phi)
        return T + V + 0.5 * p.k * (ls - self._l5) ** 2


class ReducedModel:
    """The paper's reduced model, Eq. (17) (sign corrected), in the relative angle psi."""

    name = "reduced"

    def __new__(cls, params: IsolatorParameters | None = None, torque: str = "polynomial"):
        if cls is ReducedModel and params is not None and params.stop_law != STOP_NONE:
            cls = ReducedModelWithStop
        return object.__new__(cls)

    def __init__(self, params: IsolatorParameters | None = None, torque: str = "polynomial"):
        p = params if params is not None else IsolatorParameters()
        if torque not in ("polynomial", "exact"):
            raise ParameterError("torque", torque, "'polynomial' or 'exact'")
        self.params = p
        self.torque_model = torque
        self.I_phi = p.I_phi
        self._inv_I = 1.0 / p.I_phi
        self._l1, self._l2, self._l3 = p.lambda1, p.lambda2, p.lambda3
        self._len2_const, self._len2_cos, self._arm, self._k_arm = spring_constants(p)
        self._l5 = p.l5
        self._c, self._c_t = p.c, p.c_t
        self.T_f = p.mu * p.r_b * p.joint_load
        self._inv_rate = 1.0 / p.friction_rate
        self._exact = torque == "exact"

    def relative_torque(self, psi: float) -> float:
        """M(psi) [N m]: the odd polynomial, or the exact spring torque."""
        if self._exact:
            ls = math.sqrt(self._len2_const + self._len2_cos * math.cos(psi))
            return self._k_arm * math.sin(psi) * (self._l5 - ls) / ls
        p2 = psi * psi
        return psi * p2 * (self._l1 + p2 * (self._l2 + p2 * self._l3))

    def acceleration(self, phi: float, phi_dot: float, theta: float, theta_dot: float,
                     theta_ddot: float) -> float:
        """phi'' = theta'' + psi'' [rad/s^2]; theta'' cancels: phi'' = -(damping + M)/I_phi."""
        psi = phi - theta
        psi_dot = phi_dot - theta_dot
        Q = self.relative_torque(psi) + self._c_t * psi_dot
        if self._c:
            s = math.sin(psi)
            ls = math.sqrt(self._len2_const + self._len2_cos * math.cos(psi))
            dl = self._arm * s / ls
            Q += self._c * dl * dl * psi_dot
        if self.T_f:
            Q += self.T_f * math.tanh(psi_dot * self._inv_rate)
        return -Q * self._inv_I

    def acceleration_numbers(self) -> dict:
        """The numbers :meth:`acceleration` reads, by name (``kind`` "reduced"; see
        :meth:`FullMechanism.acceleration_numbers`)."""
        return {"kind": "reduced", "exact_torque": self._exact, "inv_I": self._inv_I, "lambda1": self._l1,
                "lambda2": self._l2, "lambda3": self._l3, "len2_const": self._len2_const,
                "len2_cos": self._len2_cos, "arm": self._arm, "k_arm": self._k_arm, "l5": self._l5, "c": self._c,
                "c_t": self._c_t, "T_f": self.T_f, "inv_rate": self._inv_rate}

    def energy(self, phi: float, phi_dot: float, theta: float = 0.0, theta_dot: float = 0.0) -> float:
        """Relative kinetic plus potential energy [J] of Eq. (17) (conserved for a fixed base)."""
        psi = phi - theta
        if self._exact:
            ls = math.sqrt(self._len2_const + self._len2_cos * math.cos(psi))
            V = 0.5 * self.params.k * (ls - self._l5) ** 2
        else:
            p2 = psi * psi
            V = p2 * p2 * (self._l1 / 4 + p2 * (self._l2 / 6 + p2 * self._l3 / 8))
        return 0.5 * self.I_phi * (phi_dot - theta_dot) ** 2 + V


class EndStop:
    """The travel limit on psi of ``params`` (``stop_law`` 1 or 2): contact modes and torque.

    ``mode(psi)`` is +1 beyond +psi_limit, -1 beyond -psi_limit, 0 between (the limit itself is
    free); ``torque(mode, psi, psi')`` the stop's torque on psi in that mode, a smooth function of
    (psi, psi') within it (Hunt-Crossley's clamp T_s delta >= 0 aside), so that an integrator that
    holds the mode over a step integrates a smooth equation; ``potential(psi)`` k_s delta^2 / 2.
    """

    def __init__(self, p: IsolatorParameters):
        self.law = int(p.stop_law)
        self.limit = float(p.psi_limit)
        self.k = float(p.stop_stiffness)
        self.c = float(p.stop_damping)
        self.alpha = float(p.stop_alpha)
        self.hunt_crossley_lambda = 1.5 * self.alpha * self.k  # lambda = 3/2 alpha k_s

    def mode(self, psi: float) -> int:
        L = self.limit
        return 1 if psi > L else (-1 if psi < -L else 0)

    def torque(self, mode: int, psi: float, psi_dot: float) -> float:
        if not mode:
            return 0.0
        d = psi - mode * self.limit
        if self.law == STOP_HUNT_CROSSLEY:
            T = self.k * d + self.hunt_crossley_lambda * d * (mode * psi_dot)
            return T if T * mode > 0.0 else 0.0  # the stop pushes, it never pulls
        return self.k * d + self.c * psi_dot

    def potential(self, psi: float) -> float:
        m = self.mode(psi)
        d = psi - m * self.limit
        return 0.5 * self.k * d * d if m else 0.0


class _StopMixin:
    """The end stop added to a model's acceleration (a mixin before the model's class)."""

    def _init_stop(self) -> None:
        self.stop = EndStop(self.params)
        free = super().acceleration  # the model's own, bound
        torque, inv_I = self.stop.torque, self._inv_I

        def in_mode(mode):
            if not mode:
                return free

            def acc(phi, phi_dot, theta, theta_dot, theta_ddot):
                return (free(phi, phi_dot, theta, theta_dot, theta_ddot)
                        - torque(mode, phi - theta, phi_dot - theta_dot) * inv_I)
            return acc

        self._in_mode = {m: in_mode(m) for m in (0, 1, -1)}

    def acceleration_numbers(self) -> dict:
        """The model's numbers and the stop's (``stop_law``; ``limit``, ``k_s``, ``c_s``, ``lam``
        as :meth:`EndStop.torque` reads them)."""
        numbers = super().acceleration_numbers()
        stop = self.stop
        numbers.update(stop_law=stop.law, limit=stop.limit, k_s=stop.k, c_s=stop.c, lam=stop.hunt_crossley_lambda)
        return numbers

    def acceleration_in(self, mode: int):
        """phi''(phi, phi', theta, theta', theta'') of contact mode ``mode`` (0, +1, -1)."""
        return self._in_mode[mode]

    def acceleration(self, phi: float, phi_dot: float, theta: float, theta_dot: float,
                     theta_ddot: float) -> float:
        """phi'' with the contact mode decided by the state."""
        return self._in_mode[self.stop.mode(phi - theta)](phi, phi_dot, theta, theta_dot,
                                                          theta_ddot)

    def energy(self, phi: float, phi_dot: float, theta: float = 0.0, theta_dot: float = 0.0) -> float:
        """The model's energy plus the stop's potential k_s delta^2 / 2 [J]."""
        return super().energy(phi, phi_dot, theta, theta_dot) + self.stop.potential(phi - theta)

    # pickling: the closures are rebuilt from the parameters
    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in ("_in_mode", "stop")}

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)
        self._init_stop()


class FullMechanismWithStop(_StopMixin, FullMechanism):
    """:class:`FullMechanism` with the end stop of its parameters (``stop_law`` 1 or 2)."""

    def __init__(self, params: IsolatorParameters | None = None):
        FullMechanism.__init__(self, params)
        self._init_stop()


class ReducedModelWithStop(_StopMixin, ReducedModel):
    """:class:`ReducedModel` with the end stop of its parameters (``stop_law`` 1 or 2)."""

    def __init__(self, params: IsolatorParameters | None = None, torque: str = "polynomial"):
        ReducedModel.__init__(self, params, torque)
        self._init_stop()


@dataclass(frozen=True)
class Nondimensional:
    """Eq. (18): v'' + 2 zeta v' + lb1 v^3 + lb2 v^5 + lb3 v^7 = -theta'' (' = d/dtau, tau = w0 t).

    With theta = Theta cos(Omega tau) the right-hand side is Theta Omega^2 cos(Omega tau), as printed.
    The paper's values: zeta free, lambda_bar = (2.2, -0.18, 0.08).
    """

    zeta: float
    lambda_bar1: float = 2.2
    lambda_bar2: float = -0.18
    lambda_bar3: float = 0.08

    @classmethod
    def from_dimensional(cls, I_phi: float, c_t: float, lambdas: tuple, K_t: float) -> "Nondimensional":
        """omega0 = sqrt(K_t/I_phi), zeta = c_t/(2 sqrt(K_t I_phi)), lambda_bar = lambda/K_t.

        K_t is a reference stiffness the paper leaves undefined (K_t(0) = 0 at QZS)."""
        if not K_t > 0:
            raise ParameterError("K_t", K_t, "K_t > 0 N.m/rad (a reference stiffness)")
        return cls(c_t / (2.0 * math.sqrt(K_t * I_phi)), *(lam / K_t for lam in lambdas))

    def acceleration(self, v: float, v_dot: float, theta_ddot: float) -> float:
        v2 = v * v
        return (-2.0 * self.zeta * v_dot - v * v2 * (self.lambda_bar1 + v2 * (self.lambda_bar2
                + v2 * self.lambda_bar3)) - theta_ddot)


@functools.lru_cache(maxsize=32)
def model_for(kind: str, values: tuple[tuple[str, object], ...]):
    """``make_model(kind, IsolatorParameters(**dict(values)))``, kept for the last 32 parameter sets.

    Building the parameters derives h, the joint load and the Taylor coefficients (about 1 ms); an
    FMU builds its model whenever it initializes, several times per run (rockiso.fmu_src.base), and
    runs of a sweep or a benchmark repeat the same sets. The models are immutable, so sharing one is
    safe. ``values`` are (field, value) pairs, None for a field to derive.
    """
    return make_model(kind, IsolatorParameters(**dict(values)))


def make_model(kind: str, params: IsolatorParameters | None = None):
    """'full' -> FullMechanism, 'reduced' -> ReducedModel (polynomial torque)."""
    if kind == "full":
        return FullMechanism(params)
    if kind == "reduced":
        return ReducedModel(params)
    raise ParameterError("model", kind, "'full' or 'reduced'")


def make_rhs(model, excitation: Excitation):
    """A right-hand side f(t, y) for scipy's solve_ivp with y = [phi, phi_dot]."""
    acc = model.acceleration

    def rhs(t, y):
        th, thd, thdd = excitation(t)
        return [y[1], acc(y[0], y[1], th, thd, thdd)]

    return rhs


#: Evaluations of the equations of motion one monolithic run may take (about two minutes here): a run
#: past this is stopped with the figures rather than left to run for hours. The paper's experiments
#: take about 7,400 (40 periods); a stiff damper no longer comes near it (see :func:`choose_method`).
MAX_EVALUATIONS = 2_000_000

#: Evaluations of the explicit DOP853 per unit of (damping rate x simulated time) once the damping
#: limits its step (measured: 396,053 evaluations for c_t = 1e3 N m s/rad, a rate of
#: 1,563 /s, over 48 s: 5.28), and the most :func:`choose_method` lets it take before it picks the
#: implicit Radau instead (about 1.5 s of DOP853 here).
EXPLICIT_EVALUATIONS_PER_RATE_SECOND = 5.3
EXPLICIT_BUDGET = 100_000


def damping_rate(model, excitation: Excitation, phi0: float = 0.0, phi_dot0: float = 0.0) -> float:
    """The stiffness of the equations of motion: |d phi'' / d phi'| [1/s] at the start (psi' = 0,
    where Coulomb friction's tanh is steepest), by a central difference: (c_t + the linkage's
    dampers + friction's T_f / friction_rate) / I_eff, whatever makes it. An explicit method's step
    must stay below about 3/rate to be stable, whatever the accuracy asks."""
    th, thd, thdd = excitation(0.0)
    rate = getattr(getattr(model, "params", None), "friction_rate", 1e-3)
    delta = 1e-3 * min(rate, 1.0)
    acc = model.acceleration
    with np.errstate(all="ignore"):
        hi = acc(th, thd + delta, th, thd, thdd)  # psi = 0, psi' = +-delta
        lo = acc(th, thd - delta, th, thd, thdd)
    d = abs(hi - lo) / (2.0 * delta)
    return float(d) if math.isfinite(d) else math.inf


def choose_method(model, excitation: Excitation, t_end: float, phi0: float = 0.0,
                  phi_dot0: float = 0.0) -> tuple[str, float]:
    """The solve_ivp method for a run, and the damping rate it was chosen by: DOP853 (the reference of
    every accuracy test) unless the damping would hold its step below what the accuracy needs for
    more than :data:`EXPLICIT_BUDGET` evaluations; then Radau (implicit, L-stable: its cost does not
    grow with the damping). Measured on the paper's T = 12 s, 3 deg rocking over 480 s:
    Radau takes 135,000 evaluations (9-11 s) for c_t = 1e5 and 1e6 alike, within 2e-12 rad of DOP853
    at c_t = 1e3, where DOP853 needs 396,000 evaluations for 48 s and reaches MAX_EVALUATIONS at
    c_t = 1e4 within 60 s."""
    rate = damping_rate(model, excitation, phi0, phi_dot0)
    explicit = EXPLICIT_EVALUATIONS_PER_RATE_SECOND * rate * t_end
    return ("Radau" if explicit > EXPLICIT_BUDGET else "DOP853"), rate


class _OverBudget(Exception):
    def __init__(self, t: float):
        self.t = t


class _Diverged(Exception):
    def __init__(self, t: float, exc: BaseException):
        self.t, self.exc = t, exc


class _Budget:
    """Counts the evaluations of right-hand sides against ``limit`` and turns a numerical exception
    inside one (an overflowed state) into :class:`_Diverged` with the time it happened."""

    def __init__(self, limit: int):
        self.limit, self.used = int(limit), 0

    def wrap(self, rhs):
        def counted(t, y):
            self.used += 1
            if self.used > self.limit:
                raise _OverBudget(t)
            try:
                out = rhs(t, y)
            except (ArithmeticError, ValueError) as exc:
                raise _Diverged(t, exc) from None
            if not (math.isfinite(out[0]) and math.isfinite(out[1])):
                raise _Diverged(t, OverflowError("the state is no longer finite"))
            return out
        return counted

    def error(self, exc: BaseException, t_end: float) -> LimitError:
        if isinstance(exc, _OverBudget):
            return LimitError("evaluations", f"the monolithic run needs more than {self.limit:,} evaluations of "
                              f"the equations of motion (the limit; stopped at t = {exc.t:.4g} s of {t_end:g} s): "
                              f"the run is too long, or too stiff for its method; shorten the run")
        return LimitError("phi", f"the monolithic run diverged at t = {exc.t:.4g} s: {numerical_reason(exc.exc)}")


@dataclass
class SimulationResult:
    """Time histories of a simulation [s, rad, rad/s, rad/s^2] and what produced them."""

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    phi: np.ndarray
    phi_dot: np.ndarray
    phi_ddot: np.ndarray
    model: str = ""
    info: dict = field(default_factory=dict)

    @property
    def psi(self) -> np.ndarray:
        return self.phi - self.theta

    def window(self, t_from: float) -> "SimulationResult":
        """The part of the result with t >= t_from."""
        sel = self.t >= t_from - 1e-12
        return SimulationResult(*(getattr(self, n)[sel] for n in
                                  ("t", "theta", "theta_dot", "theta_ddot", "phi", "phi_dot",
                                   "phi_ddot")), self.model, dict(self.info))


def half_peak_to_peak(x) -> float:
    """Half the peak-to-peak range of a signal: the 'amplitude' of docs/derivation.md section 5."""
    x = np.asarray(x)
    return 0.5 * float(x.max() - x.min())


def output_times(t_end: float, dt_out: float) -> np.ndarray:
    """The output grid k dt_out, k = 0, 1, ..., of a run from 0 to ``t_end`` [s], never past t_end.

    When t_end is a whole number of steps (to 1e-9 of a step) the last point is t_end itself: k dt_out
    computed in floating point can exceed t_end by an ulp (40 * 1.1 vs 8000 * (1.1 / 200)), which
    solve_ivp refuses ("Values in t_eval are not within t_span")."""
    if not (math.isfinite(dt_out) and dt_out > 0):
        raise ParameterError("dt_out", dt_out, "dt_out > 0 s", "s")
    ratio = t_end / dt_out
    n = round(ratio) if abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio) else math.floor(ratio)
    t = np.arange(n + 1) * dt_out
    if abs(ratio - n) <= 1e-9 * max(1.0, ratio):
        t[-1] = t_end
    return t[t <= t_end]


def simulate(model, excitation: Excitation, t_end: float, *, phi0: float = 0.0,
             phi_dot0: float = 0.0, dt_out: float = 0.01, t_eval=None, method: str = "auto",
             rtol: float = 1e-10, atol: float = 1e-12, max_step: float = np.inf,
             max_evaluations: int = MAX_EVALUATIONS) -> SimulationResult:
    """Integrate ``model`` under ``excitation`` with scipy's solve_ivp (the monolithic reference).

    At most ``max_evaluations`` evaluations of the equations of motion (:data:`MAX_EVALUATIONS`):
    past them, or when the state overflows, :class:`LimitError` with the figures. ``method`` "auto":
    DOP853, or Radau for a stiff damper (:func:`choose_method`; ``info`` records which, and the
    damping rate).

    Outputs at ``t_eval`` (default: every ``dt_out`` from 0 to t_end) through the solver's dense
    output. Raises RuntimeError if the integration fails.
    """
    # not at the top: the QzsIsolator FMU imports this module and never needs scipy (0.25 s CPU a process)
    from scipy.integrate import solve_ivp

    if not t_end > 0:
        raise ParameterError("t_end", t_end, "t_end > 0 s", "s")
    if t_eval is None:
        t_eval = output_times(t_end, dt_out)
    t_eval = np.asarray(t_eval, dtype=float)
    outside = t_eval[(t_eval < 0.0) | (t_eval > t_end) | ~np.isfinite(t_eval)]
    if outside.size:
        raise ParameterError("t_eval", float(outside[0]), f"0 s <= t_eval <= {t_end:g} s", "s")
    rate = None
    if method == "auto":
        method, rate = choose_method(model, excitation, float(t_end), phi0, phi_dot0)
    budget = _Budget(max_evaluations)
    try:
        if getattr(model, "stop", None) is not None:
            return _simulate_with_stop(model, excitation, float(t_end), phi0, phi_dot0, t_eval,
                                       method, rtol, atol, max_step, budget)
        sol = solve_ivp(budget.wrap(make_rhs(model, excitation)), (0.0, float(t_end)), [phi0, phi_dot0],
                        method=method, t_eval=t_eval, rtol=rtol, atol=atol, max_step=max_step)
    except (_OverBudget, _Diverged) as exc:
        raise budget.error(exc, float(t_end)) from None
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    ex = np.array([excitation(t) for t in sol.t]).reshape(-1, 3)
    acc = np.array([model.acceleration(a, b, *e) for a, b, e in zip(sol.y[0], sol.y[1], ex)])
    return SimulationResult(sol.t, ex[:, 0], ex[:, 1], ex[:, 2], sol.y[0], sol.y[1], acc,
                            getattr(model, "name", ""), {"nfev": int(sol.nfev), "method": method,
                                                         "rtol": rtol, "atol": atol, "damping_rate": rate})


def _simulate_with_stop(model, excitation: Excitation, t_end: float, phi0: float, phi_dot0: float,
                        t_eval: np.ndarray, method: str, rtol: float, atol: float,
                        max_step: float, budget: "_Budget | None" = None) -> SimulationResult:
    """:func:`simulate` of a model with an end stop: solve_ivp mode by mode, each segment ended by
    a terminal event where psi reaches the limit (located by scipy on its dense output), the next
    started there in the other mode. ``info`` adds ``stop_mode``, ``stop_contacts`` and
    ``stop_time`` at the output times and the totals ``contacts`` and ``time_at_stop``."""
    from scipy.integrate import solve_ivp  # (not at the top: the FMU, as in simulate)

    stop = model.stop
    L = stop.limit

    def boundary(offset, direction):
        def g(t, y):
            return y[0] - excitation(t)[0] - offset
        g.terminal, g.direction = True, direction
        return g

    events = {0: [boundary(L, 1.0), boundary(-L, -1.0)], 1: [boundary(L, -1.0)],
              -1: [boundary(-L, 1.0)]}
    t0, y = 0.0, [float(phi0), float(phi_dot0)]
    mode = stop.mode(y[0] - excitation(0.0)[0])
    contacts, time_at = (1 if mode else 0), 0.0
    n = len(t_eval)
    phi, phi_dot = np.empty(n), np.empty(n)
    modes, counts, times = np.zeros(n, dtype=int), np.zeros(n, dtype=int), np.zeros(n)
    nfev, segments, i = 0, 0, 0
    while True:
        acc = model.acceleration_in(mode)

        def rhs(t, yy, acc=acc):
            return [yy[1], acc(yy[0], yy[1], *excitation(t))]

        sol = solve_ivp(budget.wrap(rhs) if budget else rhs, (t0, t_end), y, method=method, rtol=rtol, atol=atol,
                        max_step=max_step, events=events[mode], dense_output=True)
        if sol.status == -1:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        segments += 1
        nfev += int(sol.nfev)
        t1 = float(sol.t[-1])
        last = sol.status == 0 or t1 >= t_end
        j = n if last else int(np.searchsorted(t_eval, t1, side="left"))
        if j > i:  # the output times of this segment: [t0, t1), the last one [t0, t_end]
            yy = sol.sol(t_eval[i:j])
            phi[i:j], phi_dot[i:j] = yy[0], yy[1]
            modes[i:j], counts[i:j] = mode, contacts
            times[i:j] = time_at + (t_eval[i:j] - t0 if mode else 0.0)
            i = j
        if mode:
            time_at += t1 - t0
        if last:
            break
        if mode:
            mode = 0
        else:
            mode = 1 if len(sol.t_events[0]) else -1
            contacts += 1
        t0, y = t1, [float(sol.y[0, -1]), float(sol.y[1, -1])]
    ex = np.array([excitation(t) for t in t_eval]).reshape(-1, 3)
    acc = np.array([model.acceleration_in(int(m))(a, b, *e)
                    for a, b, e, m in zip(phi, phi_dot, ex, modes)])
    return SimulationResult(np.asarray(t_eval, dtype=float), ex[:, 0], ex[:, 1], ex[:, 2], phi,
                            phi_dot, acc, getattr(model, "name", ""),
                            {"nfev": nfev, "method": method, "rtol": rtol, "atol": atol,
                             "segments": segments, "stop_mode": modes, "stop_contacts": counts,
                             "stop_time": times, "contacts": contacts, "time_at_stop": time_at})
