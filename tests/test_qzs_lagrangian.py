"""The equation of motion against a Lagrangian built independently, body by body, with sympy.

The kinematics are written out here from docs/derivation.md section 1.1 (not taken from rockiso's
body table), the
spring end points from the corrected Eq. (3), and the three dampers as Rayleigh dissipation
functions. Lagrange's equation for phi with theta(t) prescribed is solved for phi'' and compared
with FullMechanism.acceleration at random states and base motions.
"""
import math

import numpy as np
import pytest
import sympy as sp

from rockiso.models.qzs_dynamics import FullMechanism, ReducedModel
from rockiso.models.qzs_params import IsolatorParameters


def _symbolic_acceleration():
    t = sp.symbols("t")
    th = sp.Function("theta")(t)
    ph = sp.Function("phi")(t)
    (l1, l2, l4, R, L, H, d1, d2, d3, h, g, k, c, ct, cp) = sp.symbols(
        "l1 l2 l4 R L H d1 d2 d3 h g k c c_t c_p", real=True)
    m = sp.symbols("m0:8", positive=True)
    I = sp.symbols("Iz0:8", positive=True)
    r2 = sp.sqrt(2)

    def rot(a, v):
        return sp.Matrix([sp.cos(a) * v[0] - sp.sin(a) * v[1], sp.sin(a) * v[0] + sp.cos(a) * v[1]])

    o2 = sp.Matrix([0, R])
    down_left = sp.Matrix([-1, -1]) / r2
    down_right = sp.Matrix([1, -1]) / r2
    # (base-frame point, platform-frame offset, own rotation angle) per body
    bodies = [
        (o2, sp.Matrix([0, -h]), ph),                                               # 0 load
        (sp.Matrix([-L / 2 - l2 / r2, H + l2 / r2]), l1 / 2 * down_left, ph),       # 1 rod A1A2
        (o2 + d2 * down_left, sp.Matrix([-l4 / 2, -d1]), th),                       # 2 T-frame A
        (sp.Matrix([-L / 2, H]), l1 / 2 * down_left, ph),                           # 3 rod A3A4
        (o2, sp.Matrix([0, -d1]), ph),                                              # 4 platform
        (sp.Matrix([L / 2 + l2 / r2, H + l2 / r2]), l1 / 2 * down_right, ph),       # 5 rod B1B2
        (o2 + d2 * down_right, sp.Matrix([l4 / 2, -d1]), th),                       # 6 T-frame B
        (sp.Matrix([L / 2, H]), l1 / 2 * down_right, ph),                           # 7 rod B3B4
    ]
    T = 0
    V = 0
    for i, (P, cvec, angle) in enumerate(bodies):
        r = rot(th, P) + rot(ph, cvec)
        v = r.diff(t)
        T += sp.Rational(1, 2) * m[i] * (v.T * v)[0] + sp.Rational(1, 2) * I[i] * angle.diff(t) ** 2
        V += m[i] * g * r[1]
    # corrected Eq. (3)
    Mp = sp.Matrix([-R * sp.sin(th) + d1 * sp.sin(ph) - l4 / 2 * sp.cos(ph) - d3 * sp.cos(sp.pi / 4 + th),
                    R * sp.cos(th) - d1 * sp.cos(ph) - l4 / 2 * sp.sin(ph) - d3 * sp.sin(sp.pi / 4 + th)])
    Np = sp.Matrix([l4 / 2 * sp.cos(ph) - R * sp.sin(th) + d1 * sp.sin(ph) + d3 * sp.sin(sp.pi / 4 + th),
                    R * sp.cos(th) - d1 * sp.cos(ph) + l4 / 2 * sp.sin(ph) - d3 * sp.cos(sp.pi / 4 + th)])
    ls = sp.sqrt(((Np - Mp).T * (Np - Mp))[0])
    l5 = l4 + r2 * d3
    V += k / 2 * (ls - l5) ** 2
    vMN = (Np - Mp).diff(t)
    F = (c / 2 * ls.diff(t) ** 2 + ct / 2 * (ph.diff(t) - th.diff(t)) ** 2
         + cp / 2 * (vMN.T * vMN)[0])
    Lag = T - V
    q, qd = ph, ph.diff(t)
    eom = sp.diff(sp.diff(Lag, qd), t) - sp.diff(Lag, q) + sp.diff(F, qd)
    a, b, ad, bd, add, bdd = sp.symbols("th thd thdd ph phd phdd")
    subs = {th.diff(t, 2): add, ph.diff(t, 2): bdd}
    eom = eom.subs(subs).subs({th.diff(t): ad, ph.diff(t): bd}).subs({th: a, ph: b})
    # Lagrange's equation is linear in phi'': no sp.solve (slow on this expression) is needed.
    eom = sp.expand(eom, deep=False)
    sol = -eom.subs(bdd, 0) / eom.diff(bdd)
    names = [l1, l2, l4, R, L, H, d1, d2, d3, h, g, k, c, ct, cp, *m, *I]
    return sp.lambdify([a, b, ad, bd, add, *names], sol, "math"), names


@pytest.fixture(scope="module")
def symbolic():
    return _symbolic_acceleration()


CASES = {"conservative": {}, "spring_damper": {"c": 10.0}, "torsional": {"c_t": 0.3},
         "paper_damper": {"c_paper": 10.0}, "all": {"c": 7.0, "c_t": 0.2, "c_paper": 3.0}}


@pytest.mark.parametrize("seed, case", list(enumerate(CASES)))
def test_full_mechanism_matches_sympy_lagrangian(symbolic, seed, case):
    f, names = symbolic
    rng = np.random.default_rng(seed)
    for trial in range(20):
        # random h (gravity on), k, geometry and per-body masses and inertias, so that nothing relies
        # on the Table 1 values or on the mirror symmetry
        kw = {"c": 0.0, **CASES[case], "h": rng.uniform(-0.05, 0.0), "k": rng.uniform(50, 2000),
              "L": 0.2 * rng.uniform(0.9, 1.1), "d2": 0.1597 * rng.uniform(0.9, 1.1),
              "d3": 0.012125 * rng.uniform(0.5, 2.0)}
        base = IsolatorParameters()
        for i in range(8):
            kw[f"m{i}"] = getattr(base, f"m{i}") * rng.uniform(0.7, 1.3)
            kw[f"Iz{i}"] = getattr(base, f"Iz{i}") * rng.uniform(0.7, 1.3)
        p = IsolatorParameters(**kw)
        th, ph, thd, phd, thdd = rng.uniform(-0.4, 0.4, 5)
        vals = {n.name: getattr(p, n.name.replace("c_p", "c_paper")) for n in names}
        expected = f(th, ph, thd, phd, thdd, *(vals[n.name] for n in names))
        got = FullMechanism(p).acceleration(ph, phd, th, thd, thdd)
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-12), (trial, p)


def test_reduced_model_is_eq17():
    # I_phi psi'' + c_t psi' + lambda1 psi^3 + lambda2 psi^5 + lambda3 psi^7 = -I_phi theta''
    p = IsolatorParameters(c=0.0, c_t=0.07, lambda1=0.3, lambda2=-0.1, lambda3=0.02)
    m = ReducedModel(p)
    th, ph, thd, phd, thdd = 0.1, -0.2, 0.3, 0.05, 1.1
    psi, psid = ph - th, phd - thd
    psidd = (-p.I_phi * thdd - p.c_t * psid - (0.3 * psi ** 3 - 0.1 * psi ** 5 + 0.02 * psi ** 7)) / p.I_phi
    assert m.acceleration(ph, phd, th, thd, thdd) == pytest.approx(thdd + psidd, rel=1e-14)
    # the exact-torque variant uses the spring torque M_k of the full mechanism
    mx = ReducedModel(p, torque="exact")
    full = FullMechanism(p.replace(c_t=0.0))
    assert mx.relative_torque(0.2) == pytest.approx(
        -full.acceleration(0.2, 0.0, 0.0, 0.0, 0.0) * full.I_eff, rel=1e-12)


def test_friction_torque_closed_form():
    # T_f = mu r_b sum|F_N|: 6.1e-3 N m for the paper's mu = 8e-4 and r_b = 5 mm
    p = IsolatorParameters(mu=8e-4, c=0.0)
    full = FullMechanism(p)
    assert full.T_f == pytest.approx(6.1e-3, rel=0.01)
    # far above the regularisation rate it is Coulomb: a constant torque opposing psi'
    a_pos = full.acceleration(0.0, 1.0, 0.0, 0.0, 0.0)
    a_neg = full.acceleration(0.0, -1.0, 0.0, 0.0, 0.0)
    assert a_pos * full.I_eff == pytest.approx(-full.T_f, rel=1e-9)
    assert a_neg == pytest.approx(-a_pos, rel=1e-12)
    assert math.isclose(full.acceleration(0.0, 0.0, 0.0, 0.0, 0.0), 0.0, abs_tol=1e-18)
