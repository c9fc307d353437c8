"""Frequency response of the nondimensional reduced model, Eq. (18), by first-order averaging
(docs/derivation.md section 6), and the linear reference isolator (section 7).

Eq. (18): v'' + 2 zeta v' + lb1 v^3 + lb2 v^5 + lb3 v^7 = Theta Omega^2 cos(Omega tau), the relative
angle v = phi - theta under theta = Theta cos(Omega tau). With v = rho cos(Omega tau + alpha) the
averaged fixed points satisfy Eq. (23)::

    Omega^4 Theta^2 = (Delta - rho Omega^2)^2 + 4 zeta^2 rho^2 Omega^2,
    Delta(rho) = 3/4 lb1 rho^3 + 5/8 lb2 rho^5 + 35/64 lb3 rho^7

a polynomial of degree 14 in rho, solved for all its positive roots (every branch at once, so the
multi-valued band and its folds come out without continuation). A branch is stable iff
det = zeta^2 - (Delta - rho Omega^2)(Omega^2 - Delta')/(4 rho Omega^2) > 0 (the trace is -2 zeta).
The transmissibility of the absolute angle uses the corrected Eq. (26)::

    T_R = |phi| / Theta = sqrt(Delta^2 + 4 zeta^2 rho^2 Omega^2) / (Theta Omega^2)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .validation import check_value

PAPER_LAMBDA_BAR = (2.2, -0.18, 0.08)


def _delta_coeffs(lb) -> np.ndarray:
    """Coefficients (ascending powers of rho) of Delta(rho)."""
    c = np.zeros(8)
    c[3], c[5], c[7] = 0.75 * lb[0], 0.625 * lb[1], 35.0 / 64.0 * lb[2]
    return c


def delta(rho, lb=PAPER_LAMBDA_BAR):
    """Delta(rho): the first harmonic of the polynomial torque at amplitude rho."""
    return np.polynomial.polynomial.polyval(rho, _delta_coeffs(lb))


@dataclass(frozen=True)
class Branch:
    """One fixed point of the averaged equations at a frequency."""

    Omega: float
    rho: float  # relative amplitude [rad]
    alpha: float  # phase of v against the excitation [rad]
    stable: bool
    transmissibility: float  # |phi| / Theta

    @property
    def transmissibility_db(self) -> float:
        return 20.0 * math.log10(self.transmissibility)


def fixed_points(Omega: float, Theta: float, zeta: float, lb=PAPER_LAMBDA_BAR,
                 rho_max: float = math.inf) -> list[Branch]:
    """All averaged steady states (positive roots of Eq. 23) at one frequency, rho ascending."""
    check_value("Omega", Omega, 0.0, None, lo_open=True)
    check_value("Theta", Theta, 0.0, None, lo_open=True, unit="rad")
    check_value("zeta", zeta, 0.0, None)
    P = np.polynomial.Polynomial
    d = P(_delta_coeffs(lb))
    u = d - P([0.0, Omega ** 2])  # Delta - rho Omega^2
    poly = u * u + P([0.0, 0.0, 4.0 * zeta ** 2 * Omega ** 2]) - Omega ** 4 * Theta ** 2
    roots = poly.roots()
    out = []
    dd = d.deriv()
    for r in roots:
        if abs(r.imag) > 1e-9 * max(1.0, abs(r.real)) or r.real <= 0 or r.real > rho_max:
            continue
        rho = float(r.real)
        # polish on the real axis (Newton on the real polynomial) for a clean residual
        for _ in range(3):
            der = poly.deriv()(rho)
            if der != 0:
                rho -= poly(rho) / der
        D = float(d(rho))
        cos_a = (D - rho * Omega ** 2) / (Theta * Omega ** 2)
        sin_a = -2.0 * zeta * rho / (Theta * Omega)
        det = zeta ** 2 - (D - rho * Omega ** 2) * (Omega ** 2 - float(dd(rho))) / (4 * rho * Omega ** 2)
        TR = math.sqrt(D * D + 4 * zeta ** 2 * rho ** 2 * Omega ** 2) / (Theta * Omega ** 2)
        out.append(Branch(Omega, rho, math.atan2(sin_a, cos_a), det > 0, TR))
    out.sort(key=lambda b: b.rho)
    # merge duplicates (a double root near a fold)
    merged: list[Branch] = []
    for b in out:
        if merged and abs(b.rho - merged[-1].rho) < 1e-9 * max(1.0, b.rho):
            continue
        merged.append(b)
    return merged


@dataclass(frozen=True)
class FrequencyResponse:
    """Averaged frequency response over a grid: the isolation (lowest) and resonant (highest stable)
    branches, and the fold frequencies where the response jumps."""

    Omega: np.ndarray
    rho_low: np.ndarray
    rho_high: np.ndarray  # equal to rho_low where the response is single-valued
    T_low: np.ndarray
    T_high: np.ndarray
    multivalued: np.ndarray  # bool: two stable fixed points (any rho)
    up_jump: float | None  # Omega_u: the isolation branch ends here (down-sweep jumps up)
    down_jump: float | None  # Omega_d: the resonant branch ends here (up-sweep jumps down)


def frequency_response(Omegas, Theta: float, zeta: float, lb=PAPER_LAMBDA_BAR,
                       rho_max: float = 1.5) -> FrequencyResponse:
    """The response on a grid of Omega (ascending).

    Only fixed points with rho <= rho_max count (the polynomial torque is fitted for |psi| <= 0.26 rad;
    far outside it Eq. 23 has further, unphysical branches). The resonant branch is unbounded in
    first-order averaging when zeta < 0.642 Theta (docs/derivation.md section 6): where it leaves the
    window through rho_max instead of folding back, there is no down-jump (``down_jump = None``).
    Folds are located to the grid's resolution, then refined by bisection on the number of stable
    fixed points."""
    Omegas = np.asarray(Omegas, dtype=float)
    lo, hi, Tl, Th, multi = [], [], [], [], []
    for W in Omegas:
        stable = [b for b in fixed_points(W, Theta, zeta, lb, rho_max) if b.stable]
        if not stable:
            raise ArithmeticError(f"no stable fixed point at Omega = {W} below rho_max = {rho_max}")
        lo.append(stable[0].rho)
        hi.append(stable[-1].rho)
        Tl.append(stable[0].transmissibility)
        Th.append(stable[-1].transmissibility)
        multi.append(len(stable) > 1)
    multi = np.array(multi)

    def stable_at(W):
        return [b for b in fixed_points(W, Theta, zeta, lb, rho_max) if b.stable]

    def n_stable(W):
        return len(stable_at(W))

    def refine(a, b, want_multi_at_b):
        for _ in range(40):
            m = 0.5 * (a + b)
            if (n_stable(m) > 1) == want_multi_at_b:
                b = m
            else:
                a = m
        return 0.5 * (a + b)

    up = down = None
    idx = np.flatnonzero(multi)
    if idx.size:
        i0, i1 = idx[0], idx[-1]
        if i0 > 0:
            up = refine(Omegas[i0 - 1], Omegas[i0], True)
        if i1 < len(Omegas) - 1:
            down = refine(Omegas[i1 + 1], Omegas[i1], True)
            # a fold, or the resonant branch leaving the window through rho_max?
            inside = stable_at(down - 1e-9 * max(1.0, down))
            if len(inside) > 1 and inside[-1].rho > 0.99 * rho_max:
                down = None
    return FrequencyResponse(Omegas, np.array(lo), np.array(hi), np.array(Tl), np.array(Th), multi,
                             up, down)


def equivalent_stiffness(rho: float, lb=PAPER_LAMBDA_BAR) -> float:
    """k_eq(rho) = Delta(rho)/rho: the describing-function stiffness of the polynomial torque."""
    return float(delta(rho, lb)) / rho


def linear_transmissibility(Omega, zeta):
    """|phi/theta| of the linear reference isolator v'' + 2 zeta v' + v = -theta'' (docs/derivation.md
    section 7)."""
    Omega = np.asarray(Omega, dtype=float)
    return np.sqrt(1 + 4 * zeta ** 2 * Omega ** 2) / np.sqrt((1 - Omega ** 2) ** 2 + 4 * zeta ** 2 * Omega ** 2)
