"""Kinematics, statics and inertia of the dual-parallelogram mechanism (docs/derivation.md sections
1-4).

Every body's centre of mass is ``r_i = Rot(theta) P_i + Rot(phi) c_i`` with P_i fixed in the base
frame and c_i keeping the platform's orientation (the remote-centre-of-motion linkage turns the
platform about o2 = (0, R)). Bodies: 0 load, 1 rod A1A2, 2 T-frame A2A3C1, 3 rod A3A4, 4 platform,
5 rod B1B2, 6 T-frame B2B3C2, 7 rod B3B4. Rods, load and platform turn with phi; the T-frames only
translate relative to the base (they turn with theta).

Functions take an :class:`~.qzs_params.IsolatorParameters` and angles in rad; statics are at theta = 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SQ2 = math.sqrt(2.0)
S2 = 1.0 / SQ2
N_BODIES = 8


@dataclass(frozen=True)
class BodyTable:
    """P (8, 2) base-frame points, c (8, 2) platform-frame offsets [m], m (8,) [kg], Iz (8,) [kg m2],
    turns_with_phi (8,) bool (False: the body's own rotation is theta)."""

    P: np.ndarray
    c: np.ndarray
    m: np.ndarray
    Iz: np.ndarray
    turns_with_phi: np.ndarray


def body_table(p) -> BodyTable:
    """The mechanism's bodies (docs/derivation.md section 1.1, with the corrected A row 2 sign and B
    rows 2, 3 of section 1.2)."""
    o2 = (0.0, p.R)
    rod_a = (-0.5 * p.l1 * S2, -0.5 * p.l1 * S2)
    rod_b = (0.5 * p.l1 * S2, -0.5 * p.l1 * S2)
    P = [
        o2,
        (-p.L / 2 - p.l2 * S2, p.H + p.l2 * S2),
        (-p.d2 * S2, p.R - p.d2 * S2),
        (-p.L / 2, p.H),
        o2,
        (p.L / 2 + p.l2 * S2, p.H + p.l2 * S2),
        (p.d2 * S2, p.R - p.d2 * S2),
        (p.L / 2, p.H),
    ]
    c = [(0.0, -p.h), rod_a, (-p.l4 / 2, -p.d1), rod_a, (0.0, -p.d1), rod_b, (p.l4 / 2, -p.d1), rod_b]
    m = [getattr(p, f"m{i}") for i in range(N_BODIES)]
    Iz = [getattr(p, f"Iz{i}") for i in range(N_BODIES)]
    turns = [True, True, False, True, True, True, False, True]
    return BodyTable(np.array(P), np.array(c), np.array(m), np.array(Iz), np.array(turns))


def rot(a):
    """Rotation matrix (..., 2, 2) for angle(s) a."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def body_positions(p, theta: float, phi: float) -> np.ndarray:
    """Centres of mass of the 8 bodies, (8, 2) [m], in the absolute frame (origin O)."""
    b = body_table(p)
    return b.P @ rot(theta).T + b.c @ rot(phi).T


def spring_endpoints(p, theta: float, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """Spring end points M and N (corrected Eq. 3: y_N has cos, not sin) [m]."""
    o2 = np.array([0.0, p.R])
    M = rot(theta) @ (o2 + p.d3 * np.array([-S2, -S2])) + rot(phi) @ np.array([-p.l4 / 2, -p.d1])
    N = rot(theta) @ (o2 + p.d3 * np.array([S2, -S2])) + rot(phi) @ np.array([p.l4 / 2, -p.d1])
    return M, N


def spring_length(p, psi):
    """l_s(psi) = sqrt(l4^2 + 2 d3^2 + 2 sqrt(2) l4 d3 cos psi) [m]; a function of psi alone."""
    return np.sqrt(p.l4 ** 2 + 2 * p.d3 ** 2 + 2 * SQ2 * p.l4 * p.d3 * np.cos(psi))


def spring_length_slope(p, psi):
    """d l_s / d psi [m/rad] (zero at psi = 0: the spring has no linear torsional stiffness)."""
    return -SQ2 * p.l4 * p.d3 * np.sin(psi) / spring_length(p, psi)


# ---------------------------------------------------------------------------------------------
# Statics at theta = 0


def first_moment(p, h: float | None = None) -> float:
    """S(h) = -sum m_i c_iy [kg m]; gravity's torque is g S sin(phi). Uses p.h unless h is given."""
    b = body_table(p if h is None else _with_h(p, h))
    return float(-(b.m * b.c[:, 1]).sum())


def lateral_moment(p) -> float:
    """Sx = sum m_i c_ix [kg m]: zero for the symmetric mechanism; with asymmetric masses gravity adds
    a torque g Sx cos(phi) (the platform then does not balance at phi = 0)."""
    b = body_table(p)
    return float((b.m * b.c[:, 0]).sum())


def critical_height(p) -> float:
    """h_c [m] at which S = 0: gravity's torque vanishes identically (-36.870 mm for Table 1)."""
    return -first_moment(p, 0.0) / p.m0


class _WithH:
    """A view of the parameters with another h (cheaper than building new IsolatorParameters, and
    usable inside IsolatorParameters.__post_init__ while h is still being derived)."""

    def __init__(self, p, h):
        self._p, self.h = p, h

    def __getattr__(self, name):
        return getattr(self._p, name)


def _with_h(p, h):
    return _WithH(p, h)


def spring_torque(p, psi):
    """M_k(psi) = k sqrt(2) l4 d3 sin(psi) (l5 - l_s)/l_s [N m]: dV_spring/dpsi."""
    ls = spring_length(p, psi)
    return p.k * SQ2 * p.l4 * p.d3 * np.sin(psi) * (p.l5 - ls) / ls


def spring_stiffness(p, psi):
    """dM_k/dpsi [N m/rad]."""
    ls = spring_length(p, psi)
    a = SQ2 * p.l4 * p.d3
    return p.k * a * (np.cos(psi) * (p.l5 / ls - 1.0) + a * p.l5 * np.sin(psi) ** 2 / ls ** 3)


def torque(p, phi):
    """Total static torque M_t(phi) = dV/dphi = g S(h) sin(phi) + M_k(phi) [N m] at theta = 0
    (plus g Sx cos(phi) for an asymmetric mass distribution)."""
    return (p.g * first_moment(p) * np.sin(phi) + p.g * lateral_moment(p) * np.cos(phi)
            + spring_torque(p, phi))


def stiffness(p, phi):
    """K_t(phi) = dM_t/dphi [N m/rad] at theta = 0 (K_t(0) = g m0 (h - h_c))."""
    return (p.g * first_moment(p) * np.cos(phi) - p.g * lateral_moment(p) * np.sin(phi)
            + spring_stiffness(p, phi))


def potential_energy(p, theta: float, phi: float) -> float:
    """V = g sum m_i y_i + k/2 (l_s - l5)^2 [J], body by body (zero reference: the origin)."""
    y = body_positions(p, theta, phi)[:, 1]
    ls = spring_length(p, phi - theta)
    return float(p.g * (body_table(p).m * y).sum() + 0.5 * p.k * (ls - p.l5) ** 2)


def taylor_coefficients(p, gravity: bool = True, n_points: int = 64, radius: float = 0.5) -> dict:
    """Exact Taylor coefficients of the static torque, M = lambda0 phi + lambda1 phi^3 + ... + lambda3 phi^7.

    The torque is analytic and odd, so its coefficients come from a Cauchy integral on a circle of
    ``radius`` in the complex plane (trapezoidal rule, exponentially accurate). A hand-written series
    would have to be re-derived for every change of the model; the contour integral needs only the
    closed-form torque. ``gravity=False`` gives the spring torque alone (Eq. 17's M_QZS).
    """
    z = radius * np.exp(2j * np.pi * np.arange(n_points) / n_points)
    A = p.l4 ** 2 + 2 * p.d3 ** 2
    B = 2 * SQ2 * p.l4 * p.d3
    ls = np.sqrt(A + B * np.cos(z))
    M = p.k * (B / 2) * np.sin(z) * (p.l5 - ls) / ls
    if gravity:
        M = M + p.g * first_moment(p) * np.sin(z)
    a = np.fft.fft(M) / n_points
    coef = lambda n: float((a[n] / radius ** n).real)  # noqa: E731
    return {"lambda0": coef(1), "lambda1": coef(3), "lambda2": coef(5), "lambda3": coef(7),
            "lambda4": coef(9)}


@dataclass(frozen=True)
class PolynomialFit:
    """Least-squares odd-polynomial fit M = lambda1 phi^3 + lambda2 phi^5 + lambda3 phi^7."""

    lambda1: float
    lambda2: float
    lambda3: float
    r_squared: float
    max_stiffness_error: float  # max |K_fit - K_t| / max |K_t| over the fit range
    max_stiffness_error_inner: float  # the same within |phi| <= 0.1 rad
    phi_max: float

    def torque(self, phi):
        return self.lambda1 * phi ** 3 + self.lambda2 * phi ** 5 + self.lambda3 * phi ** 7

    def stiffness(self, phi):
        return 3 * self.lambda1 * phi ** 2 + 5 * self.lambda2 * phi ** 4 + 7 * self.lambda3 * phi ** 6


def fit_polynomial(p, phi_max: float = math.pi / 12, n: int = 2001) -> PolynomialFit:
    """Fit the odd polynomial to M_t over [-phi_max, phi_max] (least squares on M, n points)."""
    phi = np.linspace(-phi_max, phi_max, n)
    M = torque(p, phi)
    X = np.stack([phi ** 3, phi ** 5, phi ** 7], 1)
    lam, *_ = np.linalg.lstsq(X, M, rcond=None)
    resid = M - X @ lam
    ss_tot = float(((M - M.mean()) ** 2).sum())
    r2 = 1.0 - float((resid ** 2).sum()) / ss_tot if ss_tot > 0 else 1.0
    fit = PolynomialFit(*map(float, lam), r2, 0.0, 0.0, phi_max)
    K = stiffness(p, phi)
    err = np.abs(fit.stiffness(phi) - K)
    scale = float(np.abs(K).max()) or 1.0
    inner = np.abs(phi) <= 0.1
    return PolynomialFit(*map(float, lam), r2, float(err.max() / scale),
                         float(err[inner].max() / scale), phi_max)


# ---------------------------------------------------------------------------------------------
# Inertia: T = 1/2 I_eff phi'^2 + C(psi) theta' phi' + 1/2 J(psi) theta'^2


def effective_inertia(p) -> float:
    """I_eff = sum m_i |c_i|^2 + sum of Iz over the bodies turning with phi [kg m2] (0.6407)."""
    b = body_table(p)
    return float((b.m * (b.c ** 2).sum(1)).sum() + b.Iz[b.turns_with_phi].sum())


def coupling_coefficients(p) -> tuple[float, float]:
    """(Ca, Cb) with C(psi) = sum m_i P_i . Rot(psi) c_i = Ca cos(psi) + Cb sin(psi) [kg m2]."""
    b = body_table(p)
    Ca = float((b.m * (b.P * b.c).sum(1)).sum())
    Cb = float((b.m * (-b.P[:, 0] * b.c[:, 1] + b.P[:, 1] * b.c[:, 0])).sum())
    return Ca, Cb


def coupling(p, psi):
    """Inertial coupling C(psi) between base and platform rates [kg m2] (C(0) = 0.2277 at h_c)."""
    Ca, Cb = coupling_coefficients(p)
    return Ca * np.cos(psi) + Cb * np.sin(psi)


def reduced_inertia(p) -> float:
    """The paper's I_phi = I1 - I3 of Eq. (17) with '(O)' read as 'about the rotation point':
    load and platform about o2 (I1) minus the rods about their pivots (I3): 0.358 kg m2."""
    I1 = p.Iz0 + p.m0 * p.h ** 2 + p.Iz4 + p.m4 * p.d1 ** 2
    I3 = sum(getattr(p, f"Iz{i}") + getattr(p, f"m{i}") * (p.l1 / 2) ** 2 for i in (1, 3, 5, 7))
    return I1 - I3


def kinetic_energy(p, theta, phi, theta_dot, phi_dot) -> float:
    """Kinetic energy [J], body by body from r_i(theta, phi) (used to check I_eff and C)."""
    b = body_table(p)
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    v = theta_dot * (b.P @ (rot(theta) @ J).T) + phi_dot * (b.c @ (rot(phi) @ J).T)
    omega = np.where(b.turns_with_phi, phi_dot, theta_dot)
    return float(0.5 * (b.m * (v ** 2).sum(1)).sum() + 0.5 * (b.Iz * omega ** 2).sum())


# ---------------------------------------------------------------------------------------------
# Joint reactions (for Coulomb friction)

JOINTS = ("A1", "A2", "A3", "A4", "C1", "B1", "B2", "B3", "B4", "C2")


def static_joint_loads(p) -> np.ndarray:
    """Magnitudes of the 10 joint reactions [N] in the central position (theta = phi = 0), in the
    order of :data:`JOINTS`.

    Planar statics of the 7 moving bodies (4 rods, 2 T-frames, the platform with the load): 3
    equations each, 21 unknowns (10 joint forces and the torque holding the platform, which is zero at
    h = h_c). The spring is unstressed there. The system is square and regular (the mechanism has one
    degree of freedom); it is solved directly, with a residual check.
    """
    u_a = np.array([-S2, -S2])  # rods of the A side point down-left from their fixed pivots
    o2 = np.array([0.0, p.R])
    pts, cog, mass = {}, {}, {}
    for side, sign, u, (mr1, mT, mr3) in (("A", 1.0, u_a, (p.m1, p.m2, p.m3)),
                                          ("B", -1.0, u_a * [-1, 1], (p.m5, p.m6, p.m7))):
        J1 = np.array([sign * (-p.L / 2 - p.l2 * S2), p.H + p.l2 * S2])
        J4 = np.array([sign * -p.L / 2, p.H])
        C = o2 + np.array([sign * -p.l4 / 2, -p.d1])
        pts.update({side + "1": J1, side + "2": J1 + p.l1 * u, side + "3": J4 + p.l1 * u,
                    side + "4": J4, "C1" if side == "A" else "C2": C})
        cog.update({f"rod{side}1": J1 + 0.5 * p.l1 * u, f"rod{side}3": J4 + 0.5 * p.l1 * u,
                    f"T{side}": C + p.d2 * u})
        mass.update({f"rod{side}1": mr1, f"rod{side}3": mr3, f"T{side}": mT})
    m_pl = p.m0 + p.m4
    cog["plat"] = (p.m0 * (o2 + [0.0, -p.h]) + p.m4 * (o2 + [0.0, -p.d1])) / m_pl
    mass["plat"] = m_pl
    bodies = list(cog)
    # (body the joint force acts on, body it reacts on (None: ground), joint)
    links = [("rodA1", None, "A1"), ("TA", "rodA1", "A2"), ("rodA3", "TA", "A3"), ("rodA3", None, "A4"),
             ("plat", "TA", "C1"), ("rodB1", None, "B1"), ("TB", "rodB1", "B2"), ("rodB3", "TB", "B3"),
             ("rodB3", None, "B4"), ("plat", "TB", "C2")]
    n = 3 * len(bodies)
    A = np.zeros((n, n))
    b = np.zeros(n)
    for j, (on, react, name) in enumerate(links):
        r = pts[name]
        for body, sgn in ((on, 1.0), (react, -1.0)):
            if body is None:
                continue
            i = 3 * bodies.index(body)
            A[i, 2 * j] += sgn
            A[i + 1, 2 * j + 1] += sgn
            A[i + 2, 2 * j] -= sgn * r[1]  # moment about O of (Fx, Fy) at r
            A[i + 2, 2 * j + 1] += sgn * r[0]
    for body in bodies:
        i = 3 * bodies.index(body)
        w = mass[body] * p.g
        b[i + 1] = w  # sum of forces + weight (0, -w) = 0
        b[i + 2] = w * cog[body][0]
    A[3 * bodies.index("plat") + 2, n - 1] = 1.0  # the holding torque
    x = np.linalg.solve(A, b)
    if not np.allclose(A @ x, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max())):
        raise ArithmeticError("the linkage's statics have no unique solution for this geometry")
    F = x[:20].reshape(10, 2)
    return np.hypot(F[:, 0], F[:, 1])
