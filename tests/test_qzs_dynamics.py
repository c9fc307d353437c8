"""Dynamics of the pure models: conservation, convergence, linear limits and the experiments of
docs/derivation.md section 5."""
import math

import numpy as np
import pytest

from rockiso.models.excitation import Harmonic
from rockiso.models.qzs_dynamics import (FullMechanism, Nondimensional, ReducedModel,
                                         half_peak_to_peak, make_model, simulate)
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.qzs_stepper import rk4

FIXED = lambda t: (0.0, 0.0, 0.0)  # noqa: E731


@pytest.mark.parametrize("h", [None, -0.030])
def test_full_model_conserves_energy_with_fixed_base(h):
    # no damping, no friction; h_c (spring-only QZS oscillation) and h above critical (pendulum-like)
    p = IsolatorParameters(h=h, c=0.0, k=1000.0)
    m = FullMechanism(p)
    phi0 = 0.25
    r = simulate(m, FIXED, 100.0, phi0=phi0, dt_out=0.02, rtol=1e-12, atol=1e-14)
    E = np.array([m.energy(a, b) for a, b in zip(r.phi, r.phi_dot)])
    E0 = m.energy(phi0, 0.0)
    # relative to the energy that moves: E0 - (minimum of the potential at phi = 0)
    scale = E0 - m.energy(0.0, 0.0)
    assert np.max(np.abs(E - E0)) / scale < 1e-8
    assert half_peak_to_peak(r.phi) == pytest.approx(phi0, rel=1e-3)  # it really oscillates


def test_reduced_model_conserves_energy_with_fixed_base():
    m = ReducedModel(IsolatorParameters(c=0.0, c_t=0.0))
    r = simulate(m, FIXED, 100.0, phi0=0.2, dt_out=0.5, rtol=1e-12, atol=1e-14)
    E = np.array([m.energy(a, b) for a, b in zip(r.phi, r.phi_dot)])
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-8


def test_damping_dissipates():
    m = FullMechanism(IsolatorParameters(h=-0.030, c=0.0, c_t=0.05))
    r = simulate(m, FIXED, 30.0, phi0=0.2, dt_out=0.1)
    E = np.array([m.energy(a, b) for a, b in zip(r.phi, r.phi_dot)])
    assert np.all(np.diff(E) <= 1e-15) and E[-1] < 0.5 * E[0] + 0.5 * m.energy(0.0, 0.0)


def test_rk4_converges_at_fourth_order():
    p = IsolatorParameters()
    m = FullMechanism(p)
    ex = Harmonic(math.radians(15), 3.0, ramp_time=3.0)
    ref = simulate(m, ex, 12.0, t_eval=[12.0], rtol=1e-13, atol=1e-15).phi[-1]
    errs = []
    for h in (0.2, 0.1, 0.05):
        phi, _, nfev = rk4(m.acceleration, ex, 0.0, 12.0, 0.0, 0.0, h)
        assert nfev == 4 * round(12.0 / h)
        errs.append(abs(phi - ref))
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.7 < o < 4.3 for o in orders), (errs, orders)


def test_small_amplitude_matches_linearised_transfer_function():
    # Linearised full model: I_eff phi'' + C theta'' + g S phi + c_t (phi' - theta') = 0, so
    # G(s) = (-C s^2 + c_t s)/(I_eff s^2 + c_t s + g S). Gravity acts on the absolute angle phi, so
    # g S is not in the numerator (docs/derivation.md section 7; an early version of that derivation put
    # K_t there: with it the low-frequency gain would be 1 instead of ~0). Built and evaluated with
    # python-control, an independent frequency response.
    import control

    p = IsolatorParameters(h=-0.030, c=0.0, c_t=0.2)
    m = FullMechanism(p)
    G = control.tf([-m.Ca, p.c_t, 0.0], [m.I_eff, p.c_t, m.gS])
    for T in (12.0, 3.0):
        A = 1e-4
        ex = Harmonic(A, T, ramp_time=3 * T)
        r = simulate(m, ex, 30 * T, dt_out=T / 400, rtol=1e-11, atol=1e-15).window(25 * T)
        w = 2 * math.pi / T
        gain = abs(complex(G(1j * w)))
        assert half_peak_to_peak(r.phi) / A == pytest.approx(gain, rel=2e-3)


def test_inertial_coupling_floor():
    # well above resonance (h slightly above critical) |phi/theta| -> C/I_eff = 0.356 (docs/derivation.md
    # section 4.1)
    m0 = FullMechanism(IsolatorParameters())
    assert m0.Ca / m0.I_eff == pytest.approx(0.356, abs=1e-3)
    p = IsolatorParameters(h=IsolatorParameters().h + 1e-4, c=0.0, c_t=0.0)
    m = FullMechanism(p)
    A, T = 1e-3, 1.0
    r = simulate(m, Harmonic(A, T, ramp_time=3 * T), 20 * T, dt_out=0.005).window(10 * T)
    # the floor is approached from below: |G| = C w^2 - K / (I w^2 - K) with a tiny K
    assert half_peak_to_peak(r.phi) / A == pytest.approx(m.Ca / m.I_eff, rel=0.02)


# docs/derivation.md section 5, models B (reduced, c_t = 0.0669) and C2 (full, axial damper c = 10,
# ramped start)
EXPERIMENTS = [
    ("reduced", dict(c=0.0, c_t=0.0669), 12, 15, 0.660, None),
    ("reduced", dict(c=0.0, c_t=0.0669), 12, 3, None, 1.01),
    ("reduced", dict(c=0.0, c_t=0.0669), 3, 15, 0.911, None),
    ("reduced", dict(c=0.0, c_t=0.0669), 3, 3, None, 0.267),
    ("full", dict(), 12, 15, 0.632, 5.5),
    ("full", dict(), 12, 3, None, 1.07),
    ("full", dict(), 3, 3, None, 1.07),
    ("full", dict(c=0.0, c_paper=10.0), 12, 15, 0.849, None),
    ("full", dict(c=0.0, c_paper=10.0), 3, 3, None, 0.92),
    ("full", dict(c=0.0, c_t=10.0), 12, 3, None, 3.00),
]


@pytest.mark.parametrize("kind, kw, T, A, reduction, amp_deg", EXPERIMENTS)
def test_experiment_table_of_the_derivation(kind, kw, T, A, reduction, amp_deg):
    m = make_model(kind, IsolatorParameters(**kw))
    r = simulate(m, Harmonic(math.radians(A), T, ramp_time=3 * T), 40 * T, dt_out=T / 200,
                 rtol=1e-8, atol=1e-11)
    amp = half_peak_to_peak(r.window(35 * T).phi)
    if reduction is not None:
        assert 1 - amp / math.radians(A) == pytest.approx(reduction, abs=0.0015)
    if amp_deg is not None:
        assert math.degrees(amp) == pytest.approx(amp_deg, abs=0.006 + 0.01 * amp_deg)


def test_nondimensional_model_scaling():
    # Eq. (18) from Eq. (17): tau = w0 t; a run of the dimensional reduced model equals the
    # nondimensional one on the scaled time axis.
    K_t = 0.0119
    p = IsolatorParameters(c=0.0, c_t=0.01, lambda1=0.026, lambda2=-0.0055, lambda3=0.00035)
    nd = Nondimensional.from_dimensional(p.I_phi, p.c_t, (p.lambda1, p.lambda2, p.lambda3), K_t)
    w0 = math.sqrt(K_t / p.I_phi)
    red = ReducedModel(p)
    th, ph, thd, phd, thdd = 0.05, 0.2, 0.01, -0.02, 0.3
    # psi'' in t vs v'' in tau: psi''(t) = w0^2 v''(tau), psi'(t) = w0 v'(tau)
    psidd = red.acceleration(ph, phd, th, thd, thdd) - thdd
    vdd = nd.acceleration(ph - th, (phd - thd) / w0, thdd / w0 ** 2)
    assert psidd == pytest.approx(w0 ** 2 * vdd, rel=1e-12)
    assert nd.zeta == pytest.approx(p.c_t / (2 * math.sqrt(K_t * p.I_phi)), rel=1e-14)


def test_output_times_lie_in_the_span_for_every_two_decimal_period():
    # `rockiso simulate --period 1.1` failed with "Values in t_eval are not within t_span":
    # arange(n + 1) * (T/200) overshot 40 T by an ulp for 238 of the 1900 periods 1.00..19.99 s.
    from rockiso.models.harmonic_experiment import DEFAULT_PERIODS, SAMPLES_PER_PERIOD
    from rockiso.models.qzs_dynamics import output_times

    for i in range(100, 2000):
        T = i / 100
        t_end = DEFAULT_PERIODS * T
        t = output_times(t_end, T / SAMPLES_PER_PERIOD)
        assert t[0] == 0.0 and t[-1] == t_end and np.all(np.diff(t) > 0), T
        assert len(t) == DEFAULT_PERIODS * SAMPLES_PER_PERIOD + 1, T
    # a step that does not divide the span: the samples stop at or before t_end (never past it)
    assert list(output_times(1.0, 0.6)) == [0.0, 0.6]


@pytest.mark.parametrize("period, periods", [(1.1, 40), (1.02, 40), (1.57, 8), (3.13, 8)])
def test_harmonic_response_runs_on_periods_whose_grid_overshot(period, periods):
    from rockiso.models.harmonic_experiment import harmonic_response

    r = harmonic_response(ReducedModel(), math.radians(5.0), period, periods=periods, rtol=1e-6,
                          atol=1e-9)
    assert r.window[1] == periods * period and 0.0 < r.amplitude < math.radians(5.0) * 3


def test_simulate_refuses_output_times_outside_the_run():
    from rockiso.models.validation import ParameterError

    with pytest.raises(ParameterError, match=r"t_eval = 2.5 s is out of range: valid is 0 s <= t_eval <= 2 s"):
        simulate(ReducedModel(), FIXED, 2.0, t_eval=[0.0, 2.5])
