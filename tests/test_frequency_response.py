"""Averaged frequency response of Eq. (18) and the linear references, against docs/derivation.md
sections 6-7,
direct integration and python-control."""
import math

import control
import numpy as np
import pytest

from rockiso.analysis.linear import equivalent_linear, linear_isolator, linearised_full_mechanism
from rockiso.models.qzs_frequency import (fixed_points, frequency_response,
                                          linear_transmissibility)

GRID = np.linspace(0.1, 3.0, 300)
SQRT2 = math.sqrt(2)


def _db(x):
    return 20 * math.log10(x)


# docs/derivation.md section 6: Theta, zeta -> up-jump, down-jump, T_R(sqrt 2) isolation [dB], resonant [dB]
TABLE = [
    (0.26, 0.05, 0.850, None, -19.9, 15.1),
    (0.26, 0.10, 0.807, None, -15.8, 14.7),
    (0.26, 0.17, 0.649, 0.776, -11.9, None),
    (0.26, 0.20, None, None, -10.7, None),
    (0.13, 0.05, 0.405, None, -22.7, 19.8),
    (0.13, 0.10, None, None, -16.9, None),
    (0.13, 0.20, None, None, -11.2, None),
    (0.05, 0.05, None, None, -23.0, None),
    (0.05, 0.10, None, None, -17.1, None),
    (0.05, 0.20, None, None, -11.3, None),
]


@pytest.mark.parametrize("Theta, zeta, up, down, iso_db, res_db", TABLE)
def test_averaging_table(Theta, zeta, up, down, iso_db, res_db):
    fr = frequency_response(GRID, Theta, zeta)
    if up is None:
        assert fr.up_jump is None and not fr.multivalued.any()
    else:
        assert fr.up_jump == pytest.approx(up, abs=1.5e-3)
    if down is None:
        assert fr.down_jump is None
    else:
        assert fr.down_jump == pytest.approx(down, abs=1.5e-3)
    stable = [b for b in fixed_points(SQRT2, Theta, zeta, rho_max=1.5) if b.stable]
    assert stable[0].transmissibility_db == pytest.approx(iso_db, abs=0.06)
    if res_db is None:
        assert len(stable) == 1
    else:
        assert stable[-1].transmissibility_db == pytest.approx(res_db, abs=0.06)


def test_finite_down_jump_window():
    # docs/derivation.md section 6: Theta = 0.26 has a finite down-jump only for zeta in [0.165, 0.177];
    # 0.942 at 0.1675
    assert frequency_response(GRID, 0.26, 0.1675).down_jump == pytest.approx(0.942, abs=2e-3)
    assert frequency_response(GRID, 0.26, 0.15).down_jump is None
    assert frequency_response(GRID, 0.13, 0.085).down_jump is not None


def test_fixed_points_solve_eq23_and_transmissibility_identity():
    for b in fixed_points(1.1, 0.26, 0.1, rho_max=1.5):
        # the corrected Eq. (26) equals |theta + v|/Theta from the phase
        direct = math.sqrt(1 + (b.rho / 0.26) ** 2 + 2 * (b.rho / 0.26) * math.cos(b.alpha))
        assert b.transmissibility == pytest.approx(direct, rel=1e-10)


def _integrate_eq18(Theta, zeta, Omega, lb=(2.2, -0.18, 0.08), periods=(60, 10), n=400, v0=0.0):
    # RK4, 400 steps per period, as the check of docs/derivation.md section 6; returns the first-harmonic
    # amplitudes of the
    # relative angle v and of the absolute angle phi/Theta (averaging predicts the first harmonic)
    T = 2 * math.pi / Omega
    h = T / n

    def f(t, v, w):
        v2 = v * v
        return w, -2 * zeta * w - v * v2 * (lb[0] + v2 * (lb[1] + v2 * lb[2])) + Theta * Omega ** 2 * math.cos(Omega * t)

    v, w, t = v0, 0.0, 0.0
    vs, ps, ts = [], [], []
    for i in range((periods[0] + periods[1]) * n):
        k1 = f(t, v, w)
        k2 = f(t + h / 2, v + h / 2 * k1[0], w + h / 2 * k1[1])
        k3 = f(t + h / 2, v + h / 2 * k2[0], w + h / 2 * k2[1])
        k4 = f(t + h, v + h * k3[0], w + h * k3[1])
        v += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        w += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        t = (i + 1) * h
        if i >= periods[0] * n:
            vs.append(v)
            ps.append(v + Theta * math.cos(Omega * t))
            ts.append(t)
    e = np.exp(-1j * Omega * np.array(ts))
    h1 = lambda x: 2 * abs(np.mean(np.array(x) * e))  # noqa: E731  (whole periods: exact projection)
    return h1(vs), h1(ps) / Theta


@pytest.mark.parametrize("Theta, zeta, Omega", [(0.26, 0.2, 0.5), (0.26, 0.2, SQRT2), (0.13, 0.1, 2.0)])
def test_averaging_against_direct_integration(Theta, zeta, Omega):
    # single-valued cases: docs/derivation.md section 6 gives |d rho|/rho <= 0.8 %, |d T_R|/T_R <= 2 %
    # (first harmonic)
    (b,) = [x for x in fixed_points(Omega, Theta, zeta, rho_max=1.5) if x.stable]
    rho, TR = _integrate_eq18(Theta, zeta, Omega)
    assert rho == pytest.approx(b.rho, rel=0.01)
    assert TR == pytest.approx(b.transmissibility, rel=0.025)


def test_linear_reference_tf_ss_formula_and_forced_response():
    z = 0.1
    G, S = linear_isolator(z), linear_isolator(z, form="ss")
    for W, expected in ((1.0, 5.099), (2.0, 0.3559)):
        assert abs(complex(G(1j * W))) == pytest.approx(expected, rel=1e-3)
        assert abs(complex(S(1j * W)[0, 0] if np.ndim(S(1j * W)) else S(1j * W))) == pytest.approx(expected, rel=1e-3)
        assert float(linear_transmissibility(W, z)) == pytest.approx(expected, rel=1e-3)
    # time domain: forced_response of the ss form at Omega = 2 reaches 0.3558 (docs/derivation.md section 7)
    t = np.linspace(0, 200, 40001)
    r = control.forced_response(S, t, np.sin(2 * t))
    y = np.asarray(r.outputs).ravel()[t > 150]
    assert 0.5 * (y.max() - y.min()) == pytest.approx(0.3558, abs=5e-4)


def test_describing_function_reproduces_averaging():
    # docs/derivation.md section 7: Theta 0.26, zeta 0.2, Omega sqrt 2 -> k_eq 0.1146, |G_eq| 0.2932 = T_R
    (b,) = [x for x in fixed_points(SQRT2, 0.26, 0.2) if x.stable]
    G = equivalent_linear(b.rho, 0.2)
    assert G.den[0][0][-1] == pytest.approx(0.1146, abs=1e-4)
    assert abs(complex(G(1j * SQRT2))) == pytest.approx(b.transmissibility, rel=1e-10)
    assert b.transmissibility == pytest.approx(0.2932, abs=1e-4)


def test_qzs_beats_linear_on_isolation_branch():
    # docs/derivation.md section 6, claim 3: at zeta 0.2, Omega 3 the linear isolator gives -14.3 dB,
    # the QZS -17.4 dB
    assert _db(float(linear_transmissibility(3.0, 0.2))) == pytest.approx(-14.3, abs=0.05)
    (b,) = [x for x in fixed_points(3.0, 0.26, 0.2) if x.stable]
    assert b.transmissibility_db == pytest.approx(-17.4, abs=0.05)
    assert float(linear_transmissibility(SQRT2, 0.2)) == pytest.approx(1.0, abs=1e-12)  # 0 dB at sqrt 2


def test_linearised_full_mechanism_limits():
    G = linearised_full_mechanism()
    # high-frequency floor -C/I_eff = -0.356; at h_c a pole at s = 0 (neutrally stable)
    assert complex(G(1e4j)).real == pytest.approx(-0.3555, abs=1e-3)
    # a double pole at s = 0 (g S(h_c) is zero to round-off)
    assert min(abs(p) for p in control.poles(G)) < 1e-6
    # off-critical (h above h_c): the gain at low frequency is ~0 (gravity levels the platform)
    from rockiso.models.qzs_params import IsolatorParameters
    assert abs(complex(linearised_full_mechanism(IsolatorParameters(h=0.0, c_t=0.1))(1e-4j))) < 1e-6
