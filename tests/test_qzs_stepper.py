"""The isolator's communication step as pure physics (rockiso.models.qzs_stepper), without an FMU.

References: scipy's RK45 (same Dormand-Prince tableau, step control and dense output), closed forms
(a damped linear oscillator, polynomials), and the monolithic solve of the same model with the exact
base motion (``qzs_dynamics.simulate``, DOP853 at rtol 1e-13). The accuracy case is the FMU readme's:
15 deg, 12 s period, a 36 s C2 ramp, 120 s, full mechanism, c = 10 N s/m.
"""
from __future__ import annotations

import math
import pickle
import random

import numpy as np
import pytest

from rockiso.models.excitation import Harmonic
from rockiso.models.qzs_dynamics import FullMechanism, make_rhs, simulate
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models import qzs_stepper as qs
from rockiso.models.qzs_stepper import (DOPRI5, RK4, IsolatorStepper, StepperSettings, dopri5,
                                        hermite_quintic, newton_quintic, polynomial, rk4)
from rockiso.models.validation import ParameterError

CASE = Harmonic(math.radians(15.0), 12.0, ramp_time=36.0)
T_END = 120.0
MODEL = FullMechanism(IsolatorParameters())
REF_DT = 0.001


@pytest.fixture(scope="module")
def reference():
    """phi of the accuracy case every 1 ms (DOP853, rtol 1e-13)."""
    t = np.arange(int(round(T_END / REF_DT)) + 1) * REF_DT
    return simulate(MODEL, CASE, T_END, t_eval=t, rtol=1e-13, atol=1e-15).phi


def run(H: float, t_end: float = T_END, model=MODEL, excitation=CASE, **settings):
    """phi at t = n H of the stepper driven by the samples of ``excitation`` at n H, and its nfev."""
    st = IsolatorStepper(model, **settings)
    n = int(round(t_end / H))
    phi = np.empty(n + 1)
    phi[0] = st.phi
    for i in range(n):
        assert st.step(i * H, H, *excitation(i * H))
        phi[i + 1] = st.phi
    return phi, st.nfev


def max_error(reference, H, **settings):
    phi, nfev = run(H, **settings)
    return float(np.max(np.abs(phi - reference[::int(round(H / REF_DT))]))), nfev


def tiny_rk4(H: float) -> dict:
    """Fixed-step RK4 whose sub-steps are small enough that the extrapolation alone sets the error."""
    return dict(integrator=RK4, max_substep=min(H / 2, 0.0025))


# ----------------------------------------------------------------------------- the pair itself
def test_tableau_is_scipys_rk45():
    from scipy.integrate import RK45

    A = [[qs._A21], [qs._A31, qs._A32], [qs._A41, qs._A42, qs._A43],
         [qs._A51, qs._A52, qs._A53, qs._A54], [qs._A61, qs._A62, qs._A63, qs._A64, qs._A65]]
    for i, row in enumerate(A):
        assert row == pytest.approx(list(RK45.A[i + 1, :i + 1]), rel=1e-15, abs=1e-16)
    assert [qs._C2, qs._C3, qs._C4, qs._C5] == pytest.approx(list(RK45.C[1:5]), rel=1e-15)
    assert [qs._B1, 0.0, qs._B3, qs._B4, qs._B5, qs._B6] == pytest.approx(list(RK45.B), rel=1e-15)
    E = [qs._E1, 0.0, qs._E3, qs._E4, qs._E5, qs._E6, qs._E7]
    assert E == pytest.approx(list(RK45.E), rel=1e-15)
    P = np.delete(RK45.P, 1, axis=0)  # k2 has no weight in the dense output
    assert np.allclose(RK45.P[1], 0.0)
    assert np.allclose(np.array(qs._P), P, rtol=1e-15, atol=0)


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-9])
def test_same_steps_and_solution_as_scipy_rk45(rtol):
    from scipy.integrate import solve_ivp

    atol = rtol * 1e-2
    sol = solve_ivp(make_rhs(MODEL, CASE), (0.0, T_END), [0.0, 0.0], method="RK45", rtol=rtol,
                    atol=atol, dense_output=True)
    phi, phi_dot, _, _, nfev, _ = dopri5(MODEL.acceleration, CASE, 0.0, T_END, 0.0, 0.0, 0.0, rtol,
                                         atol)
    assert nfev == sol.nfev
    assert abs(phi - sol.y[0, -1]) < 1e-12 and abs(phi_dot - sol.y[1, -1]) < 1e-12
    # the dense output inside one of scipy's steps, taken as one step of ours
    k = len(sol.t) // 2
    t0, t1 = sol.t[k], sol.t[k + 1]
    mid = t0 + 0.3 * (t1 - t0)
    *_, n1, dense = dopri5(MODEL.acceleration, CASE, t0, t1, *sol.y[:, k], t1 - t0, 1.0, 1.0,
                           s_dense=mid)
    assert n1 == 7  # one step
    assert np.allclose(dense, sol.sol(mid), rtol=0, atol=1e-14)


def _damped_oscillator():
    z, w = 0.1, 2.0
    wd = w * math.sqrt(1 - z * z)

    def exact(t):  # y(0) = 1, y'(0) = 0
        return math.exp(-z * w * t) * (math.cos(wd * t) + z * w / wd * math.sin(wd * t))

    return (lambda x, v, th, thd, thdd: -2 * z * w * v - w * w * x), exact


def test_orders_of_the_fixed_step_pair_and_its_dense_output():
    acc, exact = _damped_oscillator()
    zero = lambda s: (0.0, 0.0, 0.0)  # noqa: E731
    hs = (0.2, 0.1, 0.05)
    end, mid, classic = [], [], []
    for h in hs:  # an error control that accepts everything: fixed steps of max_step
        phi, _, _, _, _, dense = dopri5(acc, zero, 0.0, 10.0, 1.0, 0.0, h, 1.0, 1e30, max_step=h,
                                        s_dense=4.37)
        end.append(abs(phi - exact(10.0)))
        mid.append(abs(dense[0] - exact(4.37)))
        classic.append(abs(rk4(acc, zero, 0.0, 10.0, 1.0, 0.0, h)[0] - exact(10.0)))
    order = lambda e: [math.log2(a / b) for a, b in zip(e, e[1:])]  # noqa: E731
    assert all(4.8 <= p <= 6.5 for p in order(end)), order(end)  # 5th order (measured 5.9)
    assert all(4.5 <= p <= 5.5 for p in order(mid)), order(mid)  # 4th-order interpolant: 5 pointwise
    assert all(3.8 <= p <= 4.2 for p in order(classic)), order(classic)


def test_error_control_honours_the_tolerance_within_a_factor_10(reference):
    # One integration over the whole case with the exact base motion: the global error follows the
    # tolerance atol + rtol max|phi| (measured 0.3x to 7.5x from rtol 1e-3 to 1e-9). The control is
    # per step, so the ratio grows as the steps multiply (11.7x at rtol 1e-10).
    scale = float(np.max(np.abs(reference)))
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
        atol = rtol * 1e-2
        phi = dopri5(MODEL.acceleration, CASE, 0.0, T_END, 0.0, 0.0, 0.0, rtol, atol)[0]
        tol = atol + rtol * scale
        assert tol / 10 <= abs(phi - reference[-1]) <= 10 * tol, (rtol, abs(phi - reference[-1]))


@pytest.mark.parametrize("H", [0.1, 0.5, 1.0])
def test_stepper_integration_error_stays_within_10x_the_tolerance(H):
    # Against the same co-simulation (same samples, same polynomials) integrated by RK4 with
    # 0.5 ms sub-steps: what is left is dopri5's own error (measured at most 5.5x the tolerance).
    exact, _ = run(H, use_rate_inputs=True, integrator=RK4, max_substep=min(H / 8, 0.0005))
    for rtol in (1e-4, 1e-6, 1e-8, 1e-10):
        atol = rtol * 1e-2
        phi, _ = run(H, use_rate_inputs=True, rtol=rtol, atol=atol)
        tol = atol + rtol * float(np.max(np.abs(exact)))
        assert np.max(np.abs(phi - exact)) <= 10 * tol, (rtol, np.max(np.abs(phi - exact)) / tol)


# ----------------------------------------------------------------------------- base motion
def test_base_polynomials_reproduce_a_quintic():
    rng = random.Random(3)
    c = [rng.uniform(-1, 1) for _ in range(6)]
    p = polynomial(c)
    u = -0.37
    y0, y1 = p(0.0), p(u)
    assert hermite_quintic(u, *y0, *y1) == pytest.approx(c, rel=1e-9, abs=1e-12)
    x = [5.0, 4.9, 4.75, 4.7, 4.5, 4.2]  # newest first, uneven spacing
    y = [p(xi - x[0])[0] for xi in x]
    assert newton_quintic(x, y, 6) == pytest.approx(c, rel=1e-8, abs=1e-10)
    lower = newton_quintic(x, y, 3)  # a quadratic through the 3 newest samples
    q = polynomial(lower)
    assert lower[3:] == [0.0, 0.0, 0.0]
    assert [q(xi - x[0])[0] for xi in x[:3]] == pytest.approx(y[:3], rel=1e-12)


# ----------------------------------------------------------------------------- the stepper
@pytest.mark.parametrize("rate_inputs, steps", [(True, (0.16, 0.08, 0.04)),
                                                (False, (0.08, 0.04, 0.02))])
def test_stepper_converges_at_fourth_order_in_the_communication_step(reference, rate_inputs,
                                                                     steps):
    errors = [max_error(reference, H, use_rate_inputs=rate_inputs)[0] for H in steps]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(3.6 <= p <= 4.6 for p in orders), (errors, orders)


def test_stepper_meets_the_contract_at_10_ms(reference):
    assert max_error(reference, 0.01, use_rate_inputs=True)[0] <= 1e-7
    assert max_error(reference, 0.01, use_rate_inputs=False)[0] <= 1e-6


@pytest.mark.parametrize("H", [0.001, 0.01, 0.1, 0.25, 0.5, 1.0])
@pytest.mark.parametrize("rate_inputs", [True, False])
def test_default_integrator_within_2x_of_tiny_rk4_over_the_step_range(reference, H, rate_inputs):
    # The base-motion extrapolation, not the integrator, sets the error (measured ratios 0.94-1.16)
    err, nfev = max_error(reference, H, use_rate_inputs=rate_inputs)
    err_rk4, nfev_rk4 = max_error(reference, H, use_rate_inputs=rate_inputs, **tiny_rk4(H))
    assert err <= 2.0 * err_rk4, (err, err_rk4)
    assert nfev < nfev_rk4 / 2


def test_step_size_is_carried_so_a_short_step_costs_one_runge_kutta_step():
    st = IsolatorStepper(MODEL, use_rate_inputs=True)
    for i in range(100):
        st.step(i * 0.01, 0.01, *CASE(i * 0.01))
    n0 = st.nfev
    for i in range(100, 200):
        st.step(i * 0.01, 0.01, *CASE(i * 0.01))
    # per step: one acceleration at the settled state + one 6-stage step over t_{n-1} .. t_n + H
    assert st.nfev - n0 == 7 * 100
    assert st.get_state()[1 + 4 * qs.N_SAMPLES + 3] > 0.02  # the carried step outgrew the window


def test_fewer_evaluations_than_the_old_fixed_substeps_at_long_steps(reference):
    # the co-simulation's equal-accuracy case: 0.5 s communication steps with the rates
    err, nfev = max_error(reference, 0.5, use_rate_inputs=True, rtol=1e-5, atol=1e-7)
    err_old, nfev_old = max_error(reference, 0.5, use_rate_inputs=True, integrator=RK4,
                                  max_substep=0.01)
    assert err <= 1e-5 and err_old <= 1e-5
    assert nfev * 20 < nfev_old, (nfev, nfev_old)


def test_stiff_damping_is_handled_by_the_error_control():
    # c_t = 1e4 N m s/rad: RK4 with 10 ms sub-steps diverges (the FMU discards the step); the
    # error control shortens the steps and matches an implicit solver (Radau)
    model = FullMechanism(IsolatorParameters(c_t=1e4))
    ex = Harmonic(math.radians(15), 3.0, ramp_time=9.0)
    t = np.arange(201) * 0.01
    ref = simulate(model, ex, 2.0, t_eval=t, method="Radau", rtol=1e-11, atol=1e-13)
    phi, _ = run(0.01, 2.0, model, ex, use_rate_inputs=True)
    assert np.max(np.abs(phi - ref.phi)) < 1e-9
    st = IsolatorStepper(model, use_rate_inputs=True, integrator=RK4, max_substep=0.01)
    assert not all(st.step(i * 0.01, 0.01, *ex(i * 0.01)) for i in range(200))


# ----------------------------------------------------------------------------- state
@pytest.mark.parametrize("integrator", [DOPRI5, RK4])
@pytest.mark.parametrize("rate_inputs", [True, False])
def test_state_is_plain_numbers_and_restores_bit_identically(integrator, rate_inputs):
    # 0.2 s steps that the error control shortens (its own steps are about 0.17 s at rtol 1e-9)
    settings = StepperSettings(use_rate_inputs=rate_inputs, integrator=integrator, rtol=1e-9,
                               max_substep=10.0 if integrator == DOPRI5 else 0.05)
    H = 0.2
    a = IsolatorStepper(MODEL, settings)
    a.start(0.0, 0.01, -0.002)

    def go(st, i0, n):
        out = []
        for i in range(i0, i0 + n):
            assert st.step(i * H, H, *CASE(i * H))
            out.append((st.phi, st.phi_dot, st.phi_ddot, st.theta))
        return out

    go(a, 0, 150)
    state = a.get_state()
    assert len(state) == IsolatorStepper.STATE_LENGTH
    assert type(state[0]) is int and all(type(x) is float for x in state[1:])
    first = go(a, 150, 100)
    b = IsolatorStepper(MODEL, settings)  # a fresh instance that never ran
    b.set_state(state)
    assert go(b, 150, 100) == first
    c = pickle.loads(pickle.dumps(a))  # the FMU's state serialization path
    a.set_state(state)
    c.set_state(state)
    assert go(a, 150, 100) == first and go(c, 150, 100) == first
    if integrator == DOPRI5:  # the step size is part of the state: another one gives other bits
        changed = list(state)
        k = 1 + 4 * qs.N_SAMPLES + 3
        assert changed[k] > 0
        changed[k] *= 0.5
        b.set_state(changed)
        assert go(b, 150, 100) != first


def test_a_failed_step_leaves_the_state_unchanged():
    st = IsolatorStepper(MODEL, use_rate_inputs=True)
    for i in range(50):
        st.step(i * 0.01, 0.01, *CASE(i * 0.01))
    before = st.get_state()
    assert not st.step(0.5, 0.01, math.nan, 0.0, 0.0)
    assert st.get_state() == before


def test_bad_settings_and_states_are_rejected_with_the_valid_range():
    with pytest.raises(ParameterError, match=r"integrator = 3 is out of range: valid is "
                                             r"1 <= integrator <= 2"):
        StepperSettings(integrator=3)
    with pytest.raises(ParameterError, match=r"rtol = 0.0 is out of range"):
        StepperSettings(rtol=0.0)
    with pytest.raises(ParameterError, match=r"max_substep = 1e-07 s is out of range: valid is "
                                             r"1e-06 s <= max_substep <= 10 s"):
        IsolatorStepper(MODEL, max_substep=1e-7)
    with pytest.raises(ParameterError, match="state"):
        IsolatorStepper(MODEL).set_state((0, 1.0))


def test_python_38s_nextafter_is_maths_bit_for_bit():
    """Python 3.8 has no math.nextafter: the stepper then uses numpy's, which must give the same
    floats (so a run on 3.8 takes the same steps as on 3.11)."""
    rng = random.Random(18)
    xs = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.0, -1.0, 1e300, 1.7976931348623157e308,
          0.1, 600.0, 86400.0] + [rng.uniform(-1e4, 1e4) for _ in range(200)] + \
         [math.ldexp(rng.random(), rng.randint(-1070, 1020)) for _ in range(200)]
    for x in xs:
        for toward in (math.inf, -math.inf, 0.0, x):
            got, want = qs.numpy_nextafter(x, toward), math.nextafter(x, toward)
            assert type(got) is float and math.copysign(1, got) == math.copysign(1, want)
            assert got == want or (math.isnan(got) and math.isnan(want)), (x, toward, got, want)
    assert qs._nextafter is (getattr(math, "nextafter", None) or qs.numpy_nextafter)
