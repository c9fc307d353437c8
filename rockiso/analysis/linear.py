"""Linear references for the QZS isolator, as python-control systems (docs/derivation.md section 7).

* :func:`linear_isolator` -- the linear isolator with the same inertia and damping, M_QZS replaced by
  a linear stiffness: phi'' + 2 zeta w0 (phi' - theta') + w0^2 (phi - theta) = 0, so
  G(s) = phi/theta = (2 zeta w0 s + w0^2)/(s^2 + 2 zeta w0 s + w0^2); as a transfer function or in the
  observable state-space form x1 = phi, x2 = phi' + 2 zeta w0 (phi - theta), whose only input is theta.
* :func:`equivalent_linear` -- the describing-function model of the QZS reduced model at amplitude rho:
  k_eq = Delta(rho)/rho, G_eq(s) = (2 zeta s + k_eq)/(s^2 + 2 zeta s + k_eq) (nondimensional). At
  s = j Omega, with rho from Eq. (23), |G_eq| is the averaged transmissibility: one LTI model per
  (Omega, Theta), not one transfer function.
* :func:`linearised_full_mechanism` -- the full mechanism linearised about psi = 0:
  G(s) = (-C s^2 + c s + K_s)/(I_eff s^2 + c s + g S + K_s) (plus the paper's damper's terms when
  c_paper > 0). Gravity acts on the absolute angle, so g S is not in the numerator (an early version
  of the derivation put it there too; see docs/physics.md). The high-frequency limit is the inertial
  floor -C/I_eff.
* :func:`linearised_reduced_model` -- Eq. (17) linearised: (c s + K)/(I_phi s^2 + c s + K).
* :func:`spring_damper` -- a conventional linear isolator, the platform of inertia I on a torsional
  spring K and damper c to the base: (c s + K)/(I s^2 + c s + K). It has no inertial coupling, so it
  isolates without bound above its resonance (|G| ~ c/(I omega) -> 0).
* :func:`coupled_spring_damper` -- the same with the mechanism's inertial coupling C theta'' (the
  T-frames and rods attached away from the platform's pivot): (-C s^2 + c s + K)/(I s^2 + c s + K),
  whose high-frequency limit is the inertial floor -C/I (docs/derivation.md section 4.1).

This is analysis (python-control), not physics: the models themselves stay numpy/scipy in
``rockiso.models`` and the FMUs never import this.
"""
from __future__ import annotations

import math

import control

from ..models import qzs_mechanism as mech
from ..models.qzs_frequency import PAPER_LAMBDA_BAR, equivalent_stiffness
from ..models.qzs_params import IsolatorParameters
from ..models.validation import check_value


def linear_isolator(zeta: float, w0: float = 1.0, form: str = "tf"):
    """The linear reference isolator theta -> phi ('tf' or 'ss')."""
    check_value("zeta", zeta, 0.0, None)
    check_value("w0", w0, 0.0, None, lo_open=True, unit="rad/s")
    if form == "tf":
        return control.tf([2 * zeta * w0, w0 ** 2], [1.0, 2 * zeta * w0, w0 ** 2],
                          inputs="theta", outputs="phi")
    if form == "ss":
        A = [[-2 * zeta * w0, 1.0], [-w0 ** 2, 0.0]]
        B = [[2 * zeta * w0], [w0 ** 2]]
        return control.ss(A, B, [[1.0, 0.0]], [[0.0]], inputs="theta", outputs="phi",
                          states=["phi", "phi_dot_plus"])
    raise ValueError(f"form = {form!r}: valid is 'tf' or 'ss'")


def equivalent_linear(rho: float, zeta: float, lb=PAPER_LAMBDA_BAR):
    """Describing-function LTI model of Eq. (18) at relative amplitude rho (nondimensional time)."""
    k = equivalent_stiffness(rho, lb)
    return control.tf([2 * zeta, k], [1.0, 2 * zeta, k], inputs="theta", outputs="phi")


def linearised_full_mechanism(params: IsolatorParameters | None = None,
                              spring_stiffness: float | None = None, damping: float | None = None):
    """The full mechanism linearised about the central position, theta -> phi (SI units)::

        (I_eff s^2 + (c_psi + c_paper l4^2) s + g S + K_s) phi
            = (-C(0) s^2 + (c_psi - c_paper sqrt2 l4 d3) s + K_s) theta

    ``spring_stiffness`` K_s [N m/rad] is the spring's torsional stiffness on psi (default: its
    tangent at psi = 0, zero for the unstressed spring, whose torque starts at psi^3; a pre-loaded
    l5 gives a non-zero one). ``damping`` c_psi [N m s/rad] is every damping torque on psi' (default:
    the tangent, c_t plus the friction's regularised slope mu r_b joint_load/friction_rate; the
    spring-axis damper has none at psi = 0). The describing-function models pass amplitude-dependent
    values of both (:mod:`rockiso.analysis.linear_compare`)."""
    p = params if params is not None else IsolatorParameters()
    I = mech.effective_inertia(p)
    C = float(mech.coupling(p, 0.0))
    gS = p.g * mech.first_moment(p)
    K = float(mech.spring_stiffness(p, 0.0)) if spring_stiffness is None else spring_stiffness
    c = linear_damping(p) if damping is None else damping
    cp_phi = p.c_paper * p.l4 ** 2
    cp_theta = p.c_paper * math.sqrt(2.0) * p.l4 * p.d3
    return control.tf([-C, c - cp_theta, K], [I, c + cp_phi, gS + K], inputs="theta", outputs="phi")


def linearised_reduced_model(params: IsolatorParameters | None = None,
                             spring_stiffness: float | None = None, damping: float | None = None):
    """The reduced model Eq. (17) linearised about psi = 0, theta -> phi (SI units)::

        I_phi psi'' + c_psi psi' + K psi = -I_phi theta''  =>  phi/theta = (c_psi s + K)/(I_phi s^2 + c_psi s + K)

    K defaults to 0 (the polynomial torque starts at psi^3), c_psi to :func:`linear_damping`."""
    p = params if params is not None else IsolatorParameters()
    K = 0.0 if spring_stiffness is None else spring_stiffness
    c = linear_damping(p) if damping is None else damping
    return control.tf([c, K], [p.I_phi, c, K], inputs="theta", outputs="phi")


def spring_damper(inertia: float, stiffness: float, damping: float):
    """The bare linear isolator theta -> phi: I phi'' + c (phi' - theta') + K (phi - theta) = 0 [SI]."""
    return coupled_spring_damper(inertia, 0.0, stiffness, damping)


def coupled_spring_damper(inertia: float, coupling: float, stiffness: float, damping: float):
    """The linear isolator with inertial coupling theta -> phi [SI]::

        I phi'' + C theta'' + c (phi' - theta') + K (phi - theta) = 0
        =>  G(s) = (-C s^2 + c s + K)/(I s^2 + c s + K)

    (the full mechanism's equation of motion with C(psi) = C(0), its torques replaced by one linear
    spring K and damper c on the relative angle)."""
    check_value("inertia", inertia, 0.0, None, lo_open=True, unit="kg.m2")
    check_value("coupling", coupling, None, None, unit="kg.m2")
    check_value("stiffness", stiffness, None, None, unit="N.m/rad")  # < 0: a design below h_c
    check_value("damping", damping, 0.0, None, unit="N.m.s/rad")
    return control.tf([-coupling, damping, stiffness], [inertia, damping, stiffness],
                      inputs="theta", outputs="phi")


def linear_damping(p: IsolatorParameters) -> float:
    """The damping torques' tangent on psi' at rest [N m s/rad]: c_t + mu r_b joint_load/friction_rate
    (the spring-axis damper c (dl_s/dpsi)^2 has none at psi = 0)."""
    return p.c_t + p.mu * p.r_b * p.joint_load / p.friction_rate
