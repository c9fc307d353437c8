"""First-harmonic views of the isolator: describing-function stiffness and damping at an amplitude,
and the averaged response curve of Eq. (18) traced through its amplitude.

Describing functions (psi = rho cos(phase), psi' = -V sin(phase), V the rate amplitude): a torque
M(psi) acts on the first harmonic like a linear spring K_eq psi and a damping torque D(psi) psi' like
a viscous c_eq psi', with::

    K_eq(rho) = (1/(pi rho)) int_0^2pi M(rho cos u) cos u du          [N m/rad]
    c_eq(rho) = (1/pi)       int_0^2pi D(rho cos u) sin^2 u du        [N m s/rad]
    Coulomb friction F(psi') = T_f tanh(psi'/rate):
    c_eq(V)   = (1/(pi V))   int_0^2pi F(V sin u) sin u du            (-> 4 T_f/(pi V) for V >> rate)

The integrands are smooth and periodic, so the mean over an even grid of u (the trapezoidal rule) is
exact to round-off with a few hundred points; for the odd polynomial torque K_eq is Delta(rho)/rho
in closed form (:func:`rockiso.models.qzs_frequency.equivalent_stiffness`).

Response curve of Eq. (18): for a given relative amplitude rho, Eq. (23)
Omega^4 Theta^2 = (Delta - rho Omega^2)^2 + 4 zeta^2 rho^2 Omega^2 is a quadratic in x = Omega^2::

    (rho^2 - Theta^2) x^2 + (4 zeta^2 rho^2 - 2 Delta rho) x + Delta^2 = 0

so sweeping rho gives every fixed point as two smooth families of (Omega, rho), folds included,
without root-finding in Omega; this is what a plot of the stable and unstable branches needs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import qzs_mechanism as mech
from .qzs_frequency import PAPER_LAMBDA_BAR, delta
from .validation import check_value

_N_QUADRATURE = 512


def _phases(n: int = _N_QUADRATURE) -> np.ndarray:
    return 2.0 * math.pi * np.arange(n) / n


def equivalent_spring_stiffness(p, rho: float) -> float:
    """K_eq [N m/rad] of the exact spring torque M_k(psi) at relative amplitude rho [rad]."""
    check_value("rho", rho, 0.0, None, lo_open=True, unit="rad")
    u = _phases()
    return float(2.0 * np.mean(mech.spring_torque(p, rho * np.cos(u)) * np.cos(u)) / rho)


def equivalent_static_torque_stiffness(p, rho: float) -> float:
    """K_eq [N m/rad] of the whole static torque M_t (gravity g S sin(phi) + spring) at amplitude
    rho, for the platform swinging about the central position with the base at rest."""
    check_value("rho", rho, 0.0, None, lo_open=True, unit="rad")
    u = _phases()
    return float(2.0 * np.mean(mech.torque(p, rho * np.cos(u)) * np.cos(u)) / rho)


def equivalent_polynomial_stiffness(p, rho: float) -> float:
    """K_eq [N m/rad] of the reduced model's odd polynomial lambda1 psi^3 + lambda2 psi^5 +
    lambda3 psi^7: Delta(rho)/rho with the dimensional lambdas (closed form)."""
    check_value("rho", rho, 0.0, None, lo_open=True, unit="rad")
    return float(delta(rho, (p.lambda1, p.lambda2, p.lambda3))) / rho


def equivalent_axial_damping(p, rho: float) -> float:
    """c_eq [N m s/rad] of the damper along the spring, c (dl_s/dpsi)^2 psi', at amplitude rho.

    Zero at rho = 0 (the spring's length has zero slope at the central position); about
    c (sqrt2 l4 d3/l_s(0))^2 rho^2/4 for small rho."""
    check_value("rho", rho, 0.0, None, unit="rad")
    u = _phases()
    slope = mech.spring_length_slope(p, rho * np.cos(u))
    return float(2.0 * np.mean(p.c * slope * slope * np.sin(u) ** 2))


def equivalent_friction_damping(p, rate_amplitude: float) -> float:
    """c_eq [N m s/rad] of the regularised Coulomb friction T_f tanh(psi'/friction_rate) at the
    relative-rate amplitude V [rad/s]; 0 without friction."""
    T_f = p.mu * p.r_b * p.joint_load
    if T_f == 0.0:
        return 0.0
    check_value("rate_amplitude", rate_amplitude, 0.0, None, lo_open=True, unit="rad/s")
    u = _phases()
    s = np.sin(u)
    return float(2.0 * np.mean(T_f * np.tanh(rate_amplitude * s / p.friction_rate) * s)
                 / rate_amplitude)


def relative_damping(p, rho: float, rate_amplitude: float | None = None) -> float:
    """Every damping torque on psi' as one equivalent viscous c_eq [N m s/rad] at amplitude rho:
    c_t + the spring-axis damper + joint friction (``rate_amplitude`` needed when mu > 0)."""
    c = p.c_t + equivalent_axial_damping(p, rho)
    if p.mu > 0.0:
        if rate_amplitude is None:
            raise ValueError("rate_amplitude is needed for the friction's describing function (mu > 0)")
        c += equivalent_friction_damping(p, rate_amplitude)
    return c


# ----------------------------------------------------------------------------- response curve

@dataclass(frozen=True)
class ResponseCurve:
    """Every averaged fixed point of Eq. (18) along a grid of relative amplitudes.

    ``rho`` has shape (n,); the other arrays (n, 2): column 0 is the *rising* part of the curve (the
    smaller root x = Omega^2; for rho < Theta the only positive one), from Omega -> 0 up to the peak,
    column 1 the *falling* part (the larger root) from the peak back to the isolation branch,
    Omega -> infinity as rho -> Theta; NaN where a root is not a positive real number.
    Nondimensional: Omega = omega/w0, Theta in rad; transmissibility = |phi_1|/Theta (the corrected
    Eq. 26) and ``phase`` [rad] its angle against the base motion."""

    Theta: float
    rho: np.ndarray
    zeta: np.ndarray  # (n,): the damping ratio at each rho
    Omega: np.ndarray
    transmissibility: np.ndarray
    phase: np.ndarray
    stable: np.ndarray


def response_curve(Theta: float, zeta, lb=PAPER_LAMBDA_BAR, rho_max: float = 1.5,
                   n: int = 4000) -> ResponseCurve:
    """The averaged response of Eq. (18) as two families of fixed points over rho in (0, rho_max].

    ``zeta`` is a damping ratio, or a function zeta(rho) of the relative amplitude (an amplitude-
    dependent equivalent damping such as the spring-axis damper's, :func:`relative_damping`). The
    slow flow rho' = -zeta(rho) rho - (Theta Omega/2) sin alpha keeps Eq. (23) with zeta(rho) and its
    stability test becomes trace = -(2 zeta + rho zeta') < 0 and
    det = zeta (zeta + rho zeta') - (Delta - rho Omega^2)(Omega^2 - Delta')/(4 rho Omega^2) > 0
    (the test of :func:`~.qzs_frequency.fixed_points` for a constant zeta). The grid is denser near
    rho = Theta, where the isolation branch goes to Omega -> infinity."""
    check_value("Theta", Theta, 0.0, None, lo_open=True, unit="rad")
    check_value("rho_max", rho_max, 0.0, None, lo_open=True, unit="rad")
    rho = np.unique(np.concatenate([np.geomspace(1e-4 * Theta, rho_max, n // 2),
                                    Theta * (1.0 + np.linspace(-0.5, 0.5, n // 2) ** 3)]))
    rho = rho[(rho > 0) & (rho <= rho_max)]
    if callable(zeta):
        z = np.asarray(zeta(rho), dtype=float) * np.ones_like(rho)
        dz = np.gradient(z, rho)
    else:
        check_value("zeta", zeta, 0.0, None)
        z, dz = np.full_like(rho, float(zeta)), np.zeros_like(rho)
    if not np.all(np.isfinite(z)) or np.any(z < 0):
        raise ValueError("zeta(rho) must be finite and >= 0 over the whole curve")
    D = delta(rho, lb)
    lb_ = np.asarray(lb, dtype=float)
    dD = 2.25 * lb_[0] * rho ** 2 + 3.125 * lb_[1] * rho ** 4 + 245.0 / 64.0 * lb_[2] * rho ** 6
    a = rho ** 2 - Theta ** 2
    b = 4.0 * z ** 2 * rho ** 2 - 2.0 * D * rho
    c = D ** 2
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        disc = b * b - 4.0 * a * c
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        # the numerically stable pair of roots: q = -(b + sign(b) sq)/2, x = q/a and c/q
        q = -0.5 * (b + np.where(b >= 0, 1.0, -1.0) * sq)
        r1 = np.where(np.abs(a) > 0, q / a, np.nan)
        r2 = np.where(q != 0, c / q, np.nan)
        r1 = np.where(np.isfinite(r1) & (r1 > 0), r1, np.nan)
        r2 = np.where(np.isfinite(r2) & (r2 > 0), r2, np.nan)
        both = np.isfinite(r1) & np.isfinite(r2)
        lo = np.where(both, np.fmin(r1, r2), np.fmax(r1, r2))  # the one positive root, if single
        hi = np.where(both, np.fmax(r1, r2), np.nan)
        x = np.stack([lo, hi], axis=1)
        W = np.sqrt(x)
        R, Dd, Z, dZ = rho[:, None], D[:, None], z[:, None], dz[:, None]
        TR = np.sqrt(Dd ** 2 + 4 * Z ** 2 * R ** 2 * x) / (Theta * x)
        # phi_1/theta_1 = 1 + (rho/Theta) e^{i alpha}, cos alpha = (Delta - rho Omega^2)/(Theta Omega^2),
        # sin alpha = -2 zeta rho/(Theta Omega)
        ratio = (1.0 + R * (Dd - R * x) / (Theta ** 2 * x)) - 2j * Z * R ** 2 / (Theta ** 2 * W)
        phase = np.angle(ratio)
        det = Z * (Z + R * dZ) - (Dd - R * x) * (x - dD[:, None]) / (4.0 * R * x)
        trace = -(2.0 * Z + R * dZ)
    stable = np.isfinite(W) & (det > 0) & (trace < 0)
    return ResponseCurve(Theta, rho, z, W, TR, phase, stable)


def curve_jumps(curve: ResponseCurve) -> tuple[float | None, float | None]:
    """(Omega_u, Omega_d): the folds of a response curve, where a slow sweep jumps.

    Omega_u, the lowest turning point of Omega along the curve, ends the isolation branch: a downward
    sweep jumps up there. Omega_d, the highest, ends the resonant branch: an upward sweep jumps down.
    None where there is no such fold (single-valued, or the resonant branch leaves through rho_max
    without turning: no down-jump). For the one hysteresis loop of a hardening response."""
    W = curve.Omega
    rising, falling = W[:, 0], W[:, 1]
    r = rising[np.isfinite(rising)]
    f_ = falling[np.isfinite(falling)][::-1]
    if np.isfinite(rising[-1]) and np.isfinite(falling[-1]):
        # both parts still apart at rho_max: the resonant branch has left the window (two arcs)
        arcs = [r, f_]
    else:
        # the parts meet at the peak: one arc, up the rising part and back down the falling one
        arcs = [np.concatenate([r, f_])]
    maxima, minima = [], []
    for arc in arcs:
        if arc.size < 3:
            continue
        d = np.diff(arc)
        s = np.sign(d)
        for i in range(1, s.size):
            if s[i - 1] > 0 and s[i] < 0:
                maxima.append(float(arc[i]))
            elif s[i - 1] < 0 and s[i] > 0:
                minima.append(float(arc[i]))
    return (min(minima) if minima else None), (max(maxima) if maxima else None)


def fixed_points_on_curve(curve: ResponseCurve, Omega: float) -> list[dict]:
    """The fixed points of a response curve at one frequency, rho ascending: dicts with ``rho``,
    ``transmissibility``, ``phase`` [rad] and ``stable``, interpolated linearly in Omega between the
    curve's grid points (the curve is sampled densely enough for plots and tables, not for folds)."""
    out = []
    for col in range(2):
        W = curve.Omega[:, col]
        ok = np.isfinite(W)
        for i in np.flatnonzero(ok[:-1] & ok[1:]):
            w0, w1 = W[i], W[i + 1]
            if (w0 - Omega) * (w1 - Omega) > 0 or w0 == w1:
                continue
            if w1 == Omega and i + 2 < W.size and np.isfinite(W[i + 2]):
                continue  # counted as the start of the next segment
            s = (Omega - w0) / (w1 - w0)
            j = i if s < 0.5 else i + 1
            out.append({"rho": float(curve.rho[i] + s * (curve.rho[i + 1] - curve.rho[i])),
                        "transmissibility": float(curve.transmissibility[i, col] + s *
                                                  (curve.transmissibility[i + 1, col]
                                                   - curve.transmissibility[i, col])),
                        "phase": float(curve.phase[i, col] + s * (curve.phase[i + 1, col]
                                                                  - curve.phase[i, col])),
                        "stable": bool(curve.stable[j, col])})
    out.sort(key=lambda d: d["rho"])
    return out
