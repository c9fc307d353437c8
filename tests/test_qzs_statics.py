"""Statics, kinematics and inertia of the mechanism against docs/derivation.md and independent
references."""
import math

import numpy as np
import pytest

from rockiso.models import qzs_mechanism as mech
from rockiso.models.qzs_params import IsolatorParameters

P0 = IsolatorParameters()


def test_critical_height_and_inertia():
    assert mech.critical_height(P0) * 1e3 == pytest.approx(-36.870, abs=1e-3)
    assert P0.h == mech.critical_height(P0)  # the default h is the critical one
    # h_c does not depend on k
    assert mech.critical_height(P0.replace(k=1000.0)) == pytest.approx(P0.h, abs=1e-15)
    assert mech.effective_inertia(P0) == pytest.approx(0.6407, abs=1e-4)
    assert float(mech.coupling(P0, 0.0)) == pytest.approx(0.2277, abs=1e-4)
    assert P0.I_phi == pytest.approx(0.358, abs=1e-3)
    assert P0.l5 * 1e3 == pytest.approx(299.167, abs=1e-3)


def test_critical_height_closed_form():
    # h_c = -(m4 d1 + 2 m2 d1 + sqrt2 m1 l1)/m0 (docs/derivation.md section 2), written out independently
    p = P0
    hc = -(p.m4 * p.d1 + 2 * p.m2 * p.d1 + math.sqrt(2) * p.m1 * p.l1) / p.m0
    assert mech.critical_height(p) == pytest.approx(hc, rel=1e-12)
    # K_t(0) = g m0 (h - h_c): 0.2943 N m/rad per mm
    assert float(mech.stiffness(p.replace(h=hc + 1e-3), 0.0)) == pytest.approx(0.2943, abs=1e-4)


# docs/derivation.md section 2: h [mm] -> K_t(0), K_t(0.1), K_t(pi/12), M_t(pi/12) at k=200;
# K_t, M_t(pi/12) at k=1000
TABLE = [
    (-20, 4.965, 4.941, 4.801, 1.2855, 4.822, 1.2873),
    (-23.29, 3.997, 3.978, 3.866, 1.0349, 3.887, 1.0367),
    (-30, 2.022, 2.013, 1.958, 0.5238, 1.979, 0.5256),
    (-36, 0.2562, 0.2557, 0.2527, 0.0668, 0.2736, 0.0686),
    (-36.87, 1.05e-4, 8.86e-4, 5.35e-3, 4.89e-4, 2.63e-2, 2.34e-3),
    (None, 0.0, 7.81e-4, 5.24e-3, 4.62e-4, 2.62e-2, 2.31e-3),
    (-37, -0.0382, -0.0372, -0.0316, -9.4e-3, -0.0106, -7.6e-3),
    (-40, -0.921, -0.916, -0.884, -0.238, -0.863, -0.236),
]


@pytest.mark.parametrize("row", TABLE, ids=lambda r: f"h={r[0]}")
def test_torque_stiffness_table(row):
    h_mm, *expected = row
    p = P0 if h_mm is None else P0.replace(h=h_mm * 1e-3)
    q = p.replace(k=1000.0)
    got = [mech.stiffness(p, 0.0), mech.stiffness(p, 0.1), mech.stiffness(p, math.pi / 12),
           mech.torque(p, math.pi / 12), mech.stiffness(q, math.pi / 12), mech.torque(q, math.pi / 12)]
    for g, e in zip(got, expected):
        if e == 0.0:
            assert abs(g) < 1e-12
        else:
            # 3 significant digits
            assert float(g) == pytest.approx(e, rel=6e-3), (g, e)


def test_torque_is_derivative_of_body_by_body_potential():
    # Numerical dV/dphi over all 8 bodies (positions from the body table) + spring, vs the closed form.
    for h in (P0.h, -0.02, -0.04):
        p = P0.replace(h=h, k=1000.0)
        for phi in (-0.25, 0.05, 0.2):
            # 4th-order central differences (V is ~100 J, so a tiny step would drown in round-off)
            eps = 1e-3
            V = lambda x: mech.potential_energy(p, 0.0, x)  # noqa: E731
            dV = (8 * (V(phi + eps) - V(phi - eps)) - (V(phi + 2 * eps) - V(phi - 2 * eps))) / (12 * eps)
            assert float(mech.torque(p, phi)) == pytest.approx(dV, rel=1e-6, abs=1e-8)
            Mt = lambda x: float(mech.torque(p, x))  # noqa: E731
            dM = (8 * (Mt(phi + eps) - Mt(phi - eps)) - (Mt(phi + 2 * eps) - Mt(phi - 2 * eps))) / (12 * eps)
            assert float(mech.stiffness(p, phi)) == pytest.approx(dM, rel=1e-6, abs=1e-9)


def test_taylor_coefficients():
    lam = mech.taylor_coefficients(P0)
    assert lam["lambda0"] == pytest.approx(0.0, abs=1e-12)
    assert lam["lambda1"] == pytest.approx(0.026129, rel=2e-5)
    assert lam["lambda2"] == pytest.approx(-0.0054734, rel=2e-5)
    assert lam["lambda3"] == pytest.approx(0.00034795, rel=3e-5)
    # leading term k (l4 d3 / l5)^2, and linear in k
    assert lam["lambda1"] == pytest.approx(P0.k * (P0.l4 * P0.d3 / P0.l5) ** 2, rel=1e-12)
    lam5 = mech.taylor_coefficients(P0.replace(k=1000.0))
    assert lam5["lambda1"] == pytest.approx(5 * lam["lambda1"], rel=1e-12)
    # the series reproduces the torque at small angles
    phi = 0.05
    series = sum(lam[f"lambda{i}"] * phi ** (2 * i + 1) for i in range(5))
    assert series == pytest.approx(float(mech.torque(P0, phi)), rel=1e-12)
    # off-critical: the linear term is g S(h)
    p = P0.replace(h=-0.02)
    assert mech.taylor_coefficients(p)["lambda0"] == pytest.approx(p.g * mech.first_moment(p), rel=1e-12)
    # the reduced model's default lambdas are these Taylor coefficients
    assert (P0.lambda1, P0.lambda2, P0.lambda3) == pytest.approx(
        (lam["lambda1"], lam["lambda2"], lam["lambda3"]), rel=1e-12)


def test_polynomial_fit_statistics():
    f = mech.fit_polynomial(P0)
    assert (f.lambda1, f.lambda2, f.lambda3) == pytest.approx((2.6129e-2, -5.4734e-3, 3.476e-4), rel=5e-4)
    assert 1 - f.r_squared < 1e-15
    assert f.max_stiffness_error < 1e-7
    # the rounded h = -36.87 mm (docs/derivation.md section 3): R^2 0.99984, 10.1 % / 2.0 % stiffness error
    g = mech.fit_polynomial(P0.replace(h=-0.03687))
    assert g.r_squared == pytest.approx(0.99984, abs=2e-5)
    assert g.max_stiffness_error == pytest.approx(0.101, abs=2e-3)
    assert g.max_stiffness_error_inner == pytest.approx(0.020, abs=1e-3)
    assert (g.lambda1, g.lambda2, g.lambda3) == pytest.approx((3.63e-2, -0.280, 2.22), rel=5e-3)


def test_spring_length_depends_on_psi_only():
    rng = np.random.default_rng(1)
    for theta, phi in rng.uniform(-0.4, 0.4, (20, 2)):
        M, N = mech.spring_endpoints(P0, theta, phi)
        assert np.hypot(*(N - M)) == pytest.approx(float(mech.spring_length(P0, phi - theta)), rel=1e-13)
    # unchanged by a rigid rotation phi = theta, and equal to the free length l5 there
    for a in (-0.3, 0.0, 0.2):
        M, N = mech.spring_endpoints(P0, a, a)
        assert np.hypot(*(N - M)) == pytest.approx(P0.l5, rel=1e-14)
    # zero slope at psi = 0 (no linear torsional stiffness from the spring)
    eps = 1e-5
    slope = (mech.spring_length(P0, eps) - mech.spring_length(P0, -eps)) / (2 * eps)
    assert abs(slope) < 1e-12
    assert float(mech.spring_length_slope(P0, 0.0)) == 0.0


def test_printed_eq3_breaks_rigid_rotation_invariance():
    # docs/derivation.md section 1.3: with the printed sin in y_N, phi = theta = 0.2 gives 298.509 mm
    # instead of 299.167
    p, th, ph = P0, 0.2, 0.2
    d = p.l3 / 20
    xM = -p.R * math.sin(th) + p.d1 * math.sin(ph) - p.l4 / 2 * math.cos(ph) - d * math.cos(math.pi / 4 + th)
    yM = p.R * math.cos(th) - p.d1 * math.cos(ph) - p.l4 / 2 * math.sin(ph) - d * math.sin(math.pi / 4 + th)
    xN = p.l4 / 2 * math.cos(ph) - p.R * math.sin(th) + p.d1 * math.sin(ph) + d * math.sin(math.pi / 4 + th)
    yN_printed = p.R * math.cos(th) - p.d1 * math.cos(ph) + p.l4 / 2 * math.sin(ph) - d * math.sin(math.pi / 4 + th)
    yN_fixed = p.R * math.cos(th) - p.d1 * math.cos(ph) + p.l4 / 2 * math.sin(ph) - d * math.cos(math.pi / 4 + th)
    assert math.hypot(xN - xM, yN_printed - yM) * 1e3 == pytest.approx(298.509, abs=1e-3)
    assert math.hypot(xN - xM, yN_fixed - yM) * 1e3 == pytest.approx(299.167, abs=1e-3)
    M, N = mech.spring_endpoints(p, th, ph)
    assert (M[0], M[1], N[0], N[1]) == pytest.approx((xM, yM, xN, yN_fixed), abs=1e-15)


def test_kinetic_energy_form():
    # T = 1/2 I_eff phi'^2 + C(psi) theta' phi' + 1/2 J theta'^2: recover I_eff and C from the body sum
    th, ph = 0.13, -0.21
    T_phi = mech.kinetic_energy(P0, th, ph, 0.0, 1.0)
    assert 2 * T_phi == pytest.approx(mech.effective_inertia(P0), rel=1e-12)
    T_both = mech.kinetic_energy(P0, th, ph, 1.0, 1.0)
    T_th = mech.kinetic_energy(P0, th, ph, 1.0, 0.0)
    assert T_both - T_phi - T_th == pytest.approx(float(mech.coupling(P0, ph - th)), rel=1e-12)


def test_preloaded_spring_adds_linear_stiffness():
    # Table 1's rounded l5 = 299.17 mm instead of the unstressed 299.167 mm: a pre-load, and a linear
    # spring stiffness k sqrt2 l4 d3 (l5 - l_s(0))/l_s(0) (tiny: 1e-5 N m/rad)
    p = P0.replace(l5=0.29917)
    ls0 = P0.l4 + math.sqrt(2) * P0.d3
    K_lin = p.k * math.sqrt(2) * p.l4 * p.d3 * (p.l5 - ls0) / ls0
    assert float(mech.stiffness(p, 0.0)) == pytest.approx(K_lin, rel=1e-6)
    assert mech.taylor_coefficients(p)["lambda0"] == pytest.approx(K_lin, rel=1e-6)
    assert 0 < K_lin < 2e-5
    assert P0.replace(d3=0.02).l5 == pytest.approx(P0.l4 + math.sqrt(2) * 0.02, rel=1e-15)


def test_static_joint_loads():
    loads = mech.static_joint_loads(P0)
    # docs/derivation.md sections 2 and 4.2: sum |F_N| = 1533 N over the 10 joints, hence T_f = 6.1e-3 N m
    # for mu = 8e-4, r_b = 5 mm
    assert loads.sum() == pytest.approx(1533.0, abs=1.0)
    assert P0.joint_load == pytest.approx(loads.sum(), rel=1e-12)
    assert 8e-4 * 0.005 * P0.joint_load == pytest.approx(6.1e-3, rel=0.01)
    assert loads[:5] == pytest.approx(loads[5:], rel=1e-12)  # mirror symmetry
    # statics is linear in the masses: doubling every weight doubles every reaction
    heavy = P0.replace(**{f"m{i}": 2 * getattr(P0, f"m{i}") for i in range(8)})
    assert mech.static_joint_loads(heavy) == pytest.approx(2 * loads, rel=1e-12)
    # the platform joints C1, C2 carry half the platform and load weight at least
    assert loads[4] >= 0.5 * (P0.m0 + P0.m4) * P0.g
