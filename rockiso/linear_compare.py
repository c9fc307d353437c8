"""How far linear models are from the co-simulated isolator: ``rockiso linear SCENARIO``.

A scenario is run (fmpy engine); its recorded theta(t) is fed through python-control's
``forced_response`` of three linear references built from the scenario's own isolator parameters
(the .ssv and the --set values, exactly what the FMU got):

* ``linearised`` -- the mechanism linearised about the central position (:mod:`rockiso.linear`);
* ``equivalent_linear`` -- the describing-function model at the run's amplitude: the same transfer
  function with the spring's stiffness and every damping torque replaced by their first-harmonic
  equivalents at the co-simulated relative amplitude rho = sqrt2 rms(psi - mean psi) (and, for the
  friction, the rate amplitude sqrt2 rms(psi')) over the steady state: the amplitude of a sine with
  the run's rms, so that one rule serves harmonic and irregular seas;
* ``spring_damper`` -- a conventional linear isolator, the platform on a torsional spring and damper
  to the base, (c s + K)/(I s^2 + c s + K), tuned to the isolator's static stiffness over the run's
  stroke: K = the secant M_t(rho)/rho of the static torque curve at theta = 0 (gravity and spring;
  for the reduced model its polynomial), the same inertia (I_eff, or I_phi for the reduced model)
  and the same equivalent damping c as ``equivalent_linear``. (The tangent stiffness at the centre
  would be zero at the QZS height h_c and give no isolator at all.)

Each is compared with the co-simulated phi(t) over the steady state (the second half of the run, as
in ``rockiso run``'s summary): rms, reduction (1 - A_phi/A_theta with the steady half peak-to-peak
amplitudes), rms reduction, and the rms error against phi(t); and the empirical transfer estimate
|Phi(f)|/|Theta(f)| = |P_theta,phi|/P_theta,theta (Welch cross-spectra, Hann, 50 % overlap), kept
where theta has power (above 1e-3 of its peak density) and the coherence is >= 0.9, against each
Bode magnitude: the bands where a model is within 10 % of the estimate make the verdict.

Angles in rad in the API and JSON, degrees in the printed text and the plots; frequencies in Hz.
"""
from __future__ import annotations

import dataclasses
import io
import json
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import RockisoError
from .models import qzs_mechanism as mech
from .models.qzs_params import DERIVED, IsolatorParams
from .models.validation import ParameterError

__all__ = ["isolator_params", "LinearModel", "linear_models", "LinearComparison", "compare",
           "run_linear", "VERDICT_TOLERANCE"]

#: Relative tolerance of the verdict: a model is "within" where ||G| - |H_emp|| <= 10 % |H_emp|.
VERDICT_TOLERANCE = 0.10
_FIELDS = {f.name: f for f in dataclasses.fields(IsolatorParams) if f.init and f.metadata}


def isolator_params(values: dict, origin: dict | None = None) -> IsolatorParams:
    """IsolatorParams from a QzsIsolator's FMU parameter values {name: value}, as the FMU builds them:
    names that are not IsolatorParams fields (model, use_rate_inputs, phi0, phi_dot0, max_substep)
    are left out, and a derived parameter (h, l5, joint_load, I_phi, lambda1..3) counts as given only
    if set to something else than its derived default. A rejected value names where it came from."""
    defaults = IsolatorParams()
    kw = {}
    for name, value in values.items():
        if name not in _FIELDS:
            continue
        if name in DERIVED and value == getattr(defaults, name):
            continue
        kw[name] = float(value)
    try:
        return IsolatorParams(**kw)
    except ParameterError as exc:
        where = (origin or {}).get(exc.name)
        raise RockisoError(f"{where + ': ' if where else ''}{exc}") from None


# --------------------------------------------------------------------------------- references

@dataclass
class LinearModel:
    """One linear reference: a python-control transfer function theta -> phi and what it used."""

    name: str
    description: str
    tf: object
    info: dict = field(default_factory=dict)

    def response(self, f_hz) -> np.ndarray:
        """Complex G(j 2 pi f) at the frequencies [Hz]."""
        return np.array([complex(self.tf(2j * math.pi * float(f))) for f in np.atleast_1d(f_hz)])


def linear_models(p: IsolatorParams, model: str = "full", rho: float | None = None,
                  rate_amplitude: float | None = None) -> dict[str, LinearModel]:
    """The three references of the module docstring; without ``rho`` [rad] only ``linearised``.

    ``model`` "full" or "reduced"; ``rate_amplitude`` [rad/s] of psi' (used only when mu > 0)."""
    from .linear import linear_damping, linearised_full_mechanism, linearised_reduced_model
    from .models.qzs_harmonic import (equivalent_polynomial_stiffness, equivalent_spring_stiffness,
                                      relative_damping)

    if model not in ("full", "reduced"):
        raise RockisoError(f"model {model!r}: valid is 'full' or 'reduced'")
    full = model == "full"
    lin = linearised_full_mechanism if full else linearised_reduced_model
    out = {"linearised": LinearModel(
        "linearised", "mechanism linearised about psi = 0" if full else "Eq. (17) linearised about psi = 0",
        lin(p), {"damping": linear_damping(p)})}
    if rho is None:
        return out
    if not (math.isfinite(rho) and rho > 0):
        raise RockisoError(f"the run's relative amplitude rho = {rho!r} rad: valid is rho > 0 (did the "
                           f"platform move?)")
    if p.mu > 0 and not (rate_amplitude and rate_amplitude > 0):
        raise RockisoError("joint friction (mu > 0) needs the run's relative-rate amplitude for its "
                           "describing function")
    c_eq = relative_damping(p, rho, rate_amplitude)
    K_eq = equivalent_spring_stiffness(p, rho) if full else equivalent_polynomial_stiffness(p, rho)
    out["equivalent_linear"] = LinearModel(
        "equivalent_linear", f"describing function at rho = {math.degrees(rho):.3g} deg",
        lin(p, spring_stiffness=K_eq, damping=c_eq), {"rho": rho, "stiffness": K_eq, "damping": c_eq})
    if full:
        K_s = float(mech.torque(p, rho)) / rho
        inertia = mech.effective_inertia(p)
    else:
        K_s = float(rho ** 2 * (p.lambda1 + rho ** 2 * (p.lambda2 + rho ** 2 * p.lambda3)))
        inertia = p.I_phi
    import control

    out["spring_damper"] = LinearModel(
        "spring_damper", f"spring-damper, K = {K_s:.4g} N m/rad (static secant at "
        f"{math.degrees(rho):.3g} deg)", control.tf([c_eq, K_s], [inertia, c_eq, K_s],
                                                    inputs="theta", outputs="phi"),
        {"stiffness": K_s, "damping": c_eq, "inertia": inertia})
    return out
