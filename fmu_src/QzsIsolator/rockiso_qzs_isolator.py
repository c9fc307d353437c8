"""QzsIsolator: the QZS dual-parallelogram rocking isolator as an FMI 2.0 co-simulation slave.

The physics is rockiso.models (FullMechanism, ReducedModel); this file maps the FMU variables onto
it and advances one communication step with classical RK4 sub-steps. Inside a step the base motion
is a polynomial in s = t' - t extrapolated from the inputs seen so far (see readme.md):

* use_rate_inputs = true: the quintic Hermite polynomial matching (theta, theta', theta'') at t and at
  the previous communication point;
* use_rate_inputs = false: the quintic through theta at t and the five previous points.

Either way theta'' is wrong by O(H^4) inside the step. Each step first re-integrates the previous
step from its settled state with the new polynomial, which interpolates there (correct), then
integrates the new step with it extrapolated (predict): the extrapolation error reaches the outputs
of one step only and never accumulates in the neutrally stable mechanism. phi is accurate to O(H^4).
"""
from __future__ import annotations

import math

from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from rockiso.fmu_src.base import RockisoSlave
from rockiso.fmu_src.fmu_state import StateFormatError
from rockiso.models.qzs_dynamics import FullMechanism, ReducedModel
from rockiso.models.qzs_params import DERIVED, IsolatorParameters
from rockiso.models.validation import parameter_names

N_SAMPLES = 6  # past theta samples kept: a quintic through them when the rates are estimated
MIN_SUBSTEP = 1e-6  # s, smallest max_substep accepted
# RK4 sub-steps one communication step may take (~50 ms); a step re-integrates at most the
# N_SAMPLES - 1 steps before it, so no fmi2DoStep takes more than N_SAMPLES times this many.
MAX_SUBSTEPS_PER_STEP = 10_000
_HISTORY = ("_ht", "_hth", "_hthd", "_hthdd")


class QzsIsolator(RockisoSlave):
    """Platform angle phi(t) of the QZS isolator driven by the base (deck) rocking angle theta(t)."""

    description = ("QZS dual-parallelogram passive rocking vibration isolator (Wang et al. 2017): "
                   "platform angle from the base rocking angle; full mechanism or reduced Eq. (17)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=120.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = IsolatorParameters()  # derives h, I_phi, lambda1..3
        self.declare_input("theta", 0.0, "rad", "base (deck) rocking angle, absolute")
        self.declare_input("theta_dot", 0.0, "rad/s", "base angular rate (used when use_rate_inputs)")
        self.declare_input("theta_ddot", 0.0, "rad/s2",
                           "base angular acceleration (used when use_rate_inputs)")
        self.declare_output("phi", "rad", "platform absolute angle")
        self.declare_output("phi_dot", "rad/s", "platform angular rate")
        self.declare_output("phi_ddot", "rad/s2", "platform angular acceleration")
        self.declare_output("psi", "rad", "relative angle phi - theta")
        self.declare_parameter("model", 1, "", "1 = full mechanism, 2 = reduced model Eq. (17)",
                               1, 2, kind="integer")
        self.declare_parameter("use_rate_inputs", False, "",
                               "false: estimate theta' and theta'' from the theta samples; "
                               "true: use the inputs theta_dot and theta_ddot", kind="boolean")
        self.declare_parameters(IsolatorParameters, defaults={n: getattr(defaults, n) for n in DERIVED})
        self.declare_parameter("phi0", 0.0, "rad", "initial platform angle")
        self.declare_parameter("phi_dot0", 0.0, "rad/s", "initial platform rate")
        # The floor keeps a step's cost bounded: 1e-6 s is 1e4 RK4 sub-steps (~50 ms) per 10 ms
        # step; a value near 0 (1e-300 passed the old "> 0") made fmi2DoStep never return.
        self.declare_parameter("max_substep", 0.01, "s", "largest internal RK4 step",
                               MIN_SUBSTEP, 1.0)
        self.given: set[str] = set()
        # Importers that write every parameter's start value (some do) would freeze the derived
        # defaults: a derived parameter set to its declared start value counts as not given.
        self._derived_start = {n: getattr(defaults, n) for n in DERIVED}
        self.phi_ddot = 0.0
        self._reset_history()

    def _set_parameter(self, info, value):
        super()._set_parameter(info, value)
        if info.name in self._derived_start and value == self._derived_start[info.name]:
            self.given.discard(info.name)
        else:
            self.given.add(info.name)

    def _reset_history(self) -> None:
        self._n = 0  # samples held; index 0 is the newest
        self._ht = [0.0] * N_SAMPLES
        self._hth = [0.0] * N_SAMPLES
        self._hthd = [0.0] * N_SAMPLES
        self._hthdd = [0.0] * N_SAMPLES
        self._c = [0.0] * N_SAMPLES  # theta(t + s) = sum c[j] s^j inside the current step
        self._dd = [0.0] * N_SAMPLES  # divided differences (scratch)
        # settled state: (phi, phi') at the time _ts of an earlier sample, integrated with a polynomial
        # that interpolated there; every step re-integrates from it
        self._ts, self._phis, self._phids = 0.0, 0.0, 0.0

    # ------------------------------------------------------------------ initialization
    def _build_model(self) -> IsolatorParameters:
        values = self.parameter_values(parameter_names(IsolatorParameters))
        for name in DERIVED:
            if name not in self.given:
                values[name] = None
        params = IsolatorParameters(**values)
        self.model_obj = FullMechanism(params) if self.model == 1 else ReducedModel(params)
        self._acc = self.model_obj.acceleration
        return params

    def initialize(self) -> None:
        params = self._build_model()
        for name in DERIVED:  # report what was derived
            setattr(self, name, getattr(params, name))
        self.phi, self.phi_dot = self.phi0, self.phi_dot0
        self._reset_history()
        thd, thdd = (self.theta_dot, self.theta_ddot) if self.use_rate_inputs else (0.0, 0.0)
        self._set_outputs(self.theta, thd, thdd)

    def _set_outputs(self, th: float, thd: float, thdd: float) -> None:
        self.psi = self.phi - th
        self.phi_ddot = self._acc(self.phi, self.phi_dot, th, thd, thdd)

    # ------------------------------------------------------------------ stepping
    def _push_sample(self, t: float) -> None:
        ht, hth, hthd, hthdd = self._ht, self._hth, self._hthd, self._hthdd
        if self._n and t <= ht[0] + 1e-12 * max(1.0, abs(t)):
            if t < ht[0] - 1e-12 * max(1.0, abs(t)):
                self._n = 0  # the host went back in time without restoring a state
            else:
                self._n -= 1  # the same communication point again: replace its sample
                for buf in (ht, hth, hthd, hthdd):
                    buf.append(buf.pop(0))
        ht.pop()
        ht.insert(0, t)
        hth.pop()
        hth.insert(0, self.theta)
        hthd.pop()
        hthd.insert(0, self.theta_dot)
        hthdd.pop()
        hthdd.insert(0, self.theta_ddot)
        if self._n < N_SAMPLES:
            self._n += 1

    def _fit_base(self) -> None:
        """Coefficients c[0..5] of the base-motion polynomial in s = t' - t (t = newest sample)."""
        c, n = self._c, self._n
        if self.use_rate_inputs:
            y0, v0, a0 = self._hth[0], self._hthd[0], self._hthdd[0]
            c[0], c[1], c[2] = y0, v0, 0.5 * a0
            if n < 2:
                c[3] = c[4] = c[5] = 0.0
                return
            # Quintic Hermite: also match (y1, v1, a1) at s = u < 0. With C_j = c_j u^j and the
            # residuals R0, R1 u, R2 u^2 of the quadratic Taylor part, C3..C5 solve a fixed 3x3 system.
            u = self._ht[1] - self._ht[0]
            R0 = self._hth[1] - (y0 + u * (v0 + 0.5 * a0 * u))
            R1 = (self._hthd[1] - (v0 + a0 * u)) * u
            R2 = (self._hthdd[1] - a0) * u * u
            u3 = u * u * u
            c[3] = (10.0 * R0 - 4.0 * R1 + 0.5 * R2) / u3
            c[4] = (-15.0 * R0 + 7.0 * R1 - R2) / (u3 * u)
            c[5] = (6.0 * R0 - 3.0 * R1 + 0.5 * R2) / (u3 * u * u)
            return
        # Newton divided differences through the n newest samples (nodes x_j = t_j - t <= 0),
        # then expanded to monomials in s.
        x = self._ht
        t0 = x[0]
        d = self._dd
        for j in range(n):
            d[j] = self._hth[j]
        for level in range(1, n):
            for j in range(n - 1, level - 1, -1):
                d[j] = (d[j] - d[j - 1]) / (x[j] - x[j - level])
        for j in range(N_SAMPLES):
            c[j] = 0.0
        c[0] = d[n - 1]
        for k in range(n - 2, -1, -1):  # p <- p * (s - x_k) + d_k, degree grows by one
            xk = x[k] - t0
            for j in range(n - 1 - k, 0, -1):
                c[j] = c[j - 1] - xk * c[j]
            c[0] = d[k] - xk * c[0]

    def _advance(self, phi: float, phi_dot: float, s_from: float, s_to: float):
        """RK4 from s_from to s_to (s = time - newest sample) with sub-steps <= max_substep."""
        c0, c1, c2, c3, c4, c5 = self._c
        acc = self._acc
        n_sub = max(1, math.ceil((s_to - s_from) / self.max_substep - 1e-9))
        h = (s_to - s_from) / n_sub
        hh = 0.5 * h
        h6 = h / 6.0
        s = s_from
        b0 = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
        b1 = c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
        b2 = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
        for i in range(n_sub):
            sm = s_from + (i + 0.5) * h
            m0 = c0 + sm * (c1 + sm * (c2 + sm * (c3 + sm * (c4 + sm * c5))))
            m1 = c1 + sm * (2.0 * c2 + sm * (3.0 * c3 + sm * (4.0 * c4 + sm * 5.0 * c5)))
            m2 = 2.0 * c2 + sm * (6.0 * c3 + sm * (12.0 * c4 + sm * 20.0 * c5))
            se = s_from + (i + 1) * h
            e0 = c0 + se * (c1 + se * (c2 + se * (c3 + se * (c4 + se * c5))))
            e1 = c1 + se * (2.0 * c2 + se * (3.0 * c3 + se * (4.0 * c4 + se * 5.0 * c5)))
            e2 = 2.0 * c2 + se * (6.0 * c3 + se * (12.0 * c4 + se * 20.0 * c5))
            k1 = acc(phi, phi_dot, b0, b1, b2)
            v2 = phi_dot + hh * k1
            k2 = acc(phi + hh * phi_dot, v2, m0, m1, m2)
            v3 = phi_dot + hh * k2
            k3 = acc(phi + hh * v2, v3, m0, m1, m2)
            v4 = phi_dot + h * k3
            k4 = acc(phi + h * v3, v4, e0, e1, e2)
            phi, phi_dot = (phi + h6 * (phi_dot + 2.0 * (v2 + v3) + v4),
                            phi_dot + h6 * (k1 + 2.0 * (k2 + k3) + k4))
            b0, b1, b2 = e0, e1, e2
        return phi, phi_dot, b0, b1, b2

    # ------------------------------------------------------------------ FMU state
    def dynamic_state(self):
        state = {name[1:]: tuple(getattr(self, name)) for name in _HISTORY}
        state.update(n=self._n, ts=self._ts, phis=self._phis, phids=self._phids)
        state.update({f"given.{name}": name in self.given for name in DERIVED})
        return state

    def restore_dynamic_state(self, values) -> None:
        if not 0 <= values["n"] <= N_SAMPLES:  # it indexes the history
            raise StateFormatError(f"the state's sample count {values['n']} is not 0 to {N_SAMPLES}")
        self.given = {name for name in DERIVED if values[f"given.{name}"]}
        for name in _HISTORY:
            setattr(self, name, list(values[name[1:]]))
        self._n, self._ts, self._phis, self._phids = (values["n"], values["ts"], values["phis"],
                                                      values["phids"])
        if self.initialized:
            self._build_model()  # from the restored parameters, derived ones as initialize did

    # ------------------------------------------------------------------ stepping
    def step(self, current_time: float, step_size: float) -> bool:
        n_sub = math.ceil(step_size / self.max_substep - 1e-9)
        if n_sub > MAX_SUBSTEPS_PER_STEP:  # keeps every fmi2DoStep short: no step can hang the host
            return self.discard(
                f"a step of {step_size!r} s needs {float(n_sub):.6g} RK4 sub-steps of max_substep = "
                f"{self.max_substep!r} s; at most {MAX_SUBSTEPS_PER_STEP} per fmi2DoStep: use "
                f"communication steps <= {MAX_SUBSTEPS_PER_STEP * self.max_substep:g} s")
        self._push_sample(current_time)
        if self._n == 1:  # first sample, or the host went back in time: restart from here
            self._ts, self._phis, self._phids = current_time, self.phi, self.phi_dot
        self._fit_base()
        t0 = self._ht[0]
        # Correct: re-integrate from the settled state (an earlier communication point) to t with the
        # polynomial that now interpolates there. Predict: extrapolate from t to t + H.
        phi, phi_dot = self._phis, self._phids
        if self._ts < t0:
            phi, phi_dot = self._advance(phi, phi_dot, self._ts - t0, 0.0)[:2]
        phi_t, phi_dot_t = phi, phi_dot
        phi, phi_dot, th, thd, thdd = self._advance(phi, phi_dot, 0.0, step_size)
        phi_ddot = self._acc(phi, phi_dot, th, thd, thdd)
        if not (math.isfinite(phi) and math.isfinite(phi_dot) and math.isfinite(phi_ddot)):
            self.log(f"{self.modelName} {self.instance_name!r}: the solution became non-finite in "
                     f"the step from t = {current_time!r} s; the step is discarded",
                     Fmi2Status.discard)
            return False
        if self._n >= (2 if self.use_rate_inputs else N_SAMPLES):
            # the polynomial had its full degree: the state at t is final
            self._ts, self._phis, self._phids = t0, phi_t, phi_dot_t
        self.phi, self.phi_dot, self.phi_ddot = phi, phi_dot, phi_ddot
        self.psi = phi - th  # th: the extrapolated theta at t + H, consistent with phi
        return True
