"""Deterministic excitations (harmonic, chirp) against closed forms written here independently."""
import math

import numpy as np
import pytest

from rockiso.models.excitation import Chirp, Harmonic, smooth_ramp, smooth_ramp_array
from rockiso.models.validation import ParameterError


def evaluate(e, t):
    return np.array([e(float(x)) for x in t]).T


def test_harmonic_matches_closed_form_after_ramp():
    A, T, ph, off = 0.2, 7.3, 0.4, -0.01
    e = Harmonic(A, T, ph, off, ramp_time=5.0)
    t = np.linspace(5.0, 60.0, 777)
    w = 2 * np.pi / T
    th, thd, thdd = evaluate(e, t)
    np.testing.assert_allclose(th, off + A * np.sin(w * t + ph), rtol=0, atol=1e-14)
    np.testing.assert_allclose(thd, A * w * np.cos(w * t + ph), rtol=0, atol=1e-14)
    np.testing.assert_allclose(thdd, -A * w * w * np.sin(w * t + ph), rtol=0, atol=1e-14)


def test_chirp_matches_closed_form_during_sweep():
    A, f0, f1, T, off = 0.15, 0.05, 0.4, 300.0, 0.02
    e = Chirp(A, f0, f1, T, off, ramp_time=0.0)
    t = np.linspace(0.0, T, 3001)
    c = (f1 - f0) / T
    psi = 2 * np.pi * (f0 * t + c * t * t / 2)
    dpsi = 2 * np.pi * (f0 + c * t)
    ddpsi = 2 * np.pi * c
    th, thd, thdd = evaluate(e, t)
    np.testing.assert_allclose(th, off + A * np.sin(psi), rtol=0, atol=1e-12)
    np.testing.assert_allclose(thd, A * dpsi * np.cos(psi), rtol=0, atol=1e-12)
    np.testing.assert_allclose(thdd, A * (ddpsi * np.cos(psi) - dpsi ** 2 * np.sin(psi)), rtol=0,
                               atol=1e-12)


def test_chirp_holds_f_end_after_sweep_with_continuous_phase():
    A, f0, f1, T = 0.1, 0.1, 0.3, 100.0
    e = Chirp(A, f0, f1, T, 0.0, 0.0)
    psi_T = 2 * np.pi * (f0 * T + (f1 - f0) * T / 2)
    t = np.linspace(T + 0.1, T + 50.0, 500)
    th, thd, thdd = evaluate(e, t)
    psi = psi_T + 2 * np.pi * f1 * (t - T)
    np.testing.assert_allclose(th, A * np.sin(psi), atol=1e-12)
    np.testing.assert_allclose(thd, A * 2 * np.pi * f1 * np.cos(psi), atol=1e-12)
    np.testing.assert_allclose(thdd, -A * (2 * np.pi * f1) ** 2 * np.sin(psi), atol=1e-12)
    # theta and theta' continuous at the end of the sweep; theta'' jumps by -A 2 pi c cos(psi_T).
    before, after = e(T - 1e-9), e(T + 1e-9)
    assert abs(before[0] - after[0]) < 1e-9 and abs(before[1] - after[1]) < 1e-8
    jump = after[2] - before[2]
    assert jump == pytest.approx(-A * 2 * np.pi * (f1 - f0) / T * math.cos(psi_T), abs=1e-7)


@pytest.mark.parametrize("e", [Harmonic(0.2, 4.0, 0.3, 0.0, 6.0), Chirp(0.2, 0.1, 0.5, 60.0, 0.0, 6.0)],
                         ids=["harmonic", "chirp"])
def test_rates_match_finite_differences(e):
    t = np.linspace(0.5, 80.0, 400)
    h = 1e-4
    th_p, thd_p, _ = evaluate(e, t + h)
    th_m, thd_m, _ = evaluate(e, t - h)
    _, thd, thdd = evaluate(e, t)
    np.testing.assert_allclose(thd, (th_p - th_m) / (2 * h), atol=2e-8)
    np.testing.assert_allclose(thdd, (thd_p - thd_m) / (2 * h), atol=2e-8)


@pytest.mark.parametrize("e", [Harmonic(0.2, 3.0, 1.0, 0.05, 9.0), Chirp(0.2, 0.2, 0.5, 60.0, 0.05, 9.0)],
                         ids=["harmonic", "chirp"])
def test_ramp_is_c2_at_both_ends(e):
    Tr = e.ramp_time
    eps = 1e-7
    # At t = 0 the ramped signal starts at rest: theta = offset, theta' = theta'' = 0, no jump.
    for t0 in (0.0, Tr):
        lo, hi = e(t0 - eps), e(t0 + eps)
        for i in range(3):
            assert abs(hi[i] - lo[i]) < 1e-5, (t0, i, lo, hi)
    assert e(-1.0) == (e.offset, 0.0, 0.0)
    # theta'' is continuous across the whole ramp: halving the grid spacing halves its largest
    # increment (a jump anywhere would keep it constant).
    def largest_increment(n):
        return np.max(np.abs(np.diff(evaluate(e, np.linspace(-1.0, Tr + 1.0, n))[2])))

    assert largest_increment(20001) < 0.6 * largest_increment(10001)


def test_ramp_array_matches_scalar():
    t = np.linspace(-1.0, 7.0, 101)
    ref = np.array([smooth_ramp(float(x), 5.0) for x in t]).T
    np.testing.assert_allclose(np.array(smooth_ramp_array(t, 5.0)), ref, atol=1e-15)
    np.testing.assert_array_equal(np.array(smooth_ramp_array(t, 0.0)),
                                  np.array([[1.0] * 101, [0.0] * 101, [0.0] * 101]))


@pytest.mark.parametrize("kwargs, text", [
    (dict(f_start=0.0), "f_start = 0.0 Hz is out of range: valid is 0 Hz < f_start <= 10 Hz"),
    (dict(f_end=-1.0), "f_end = -1.0 Hz is out of range: valid is 0 Hz < f_end <= 10 Hz"),
    (dict(sweep_time=0.0), "sweep_time = 0.0 s is out of range: valid is sweep_time >= 1 s"),
    (dict(ramp_time=-2.0), "ramp_time = -2.0 s is out of range: valid is ramp_time >= 0 s"),
    (dict(amplitude=float("nan")), "amplitude = nan rad is out of range"),
])
def test_chirp_rejects_bad_parameters(kwargs, text):
    with pytest.raises(ParameterError) as err:
        Chirp(**kwargs)
    assert text in str(err.value)


def test_harmonic_rejects_nonpositive_period():
    with pytest.raises(ParameterError, match=r"period = 0(\.0)? s is out of range: valid is period > 0 s"):
        Harmonic(0.1, 0.0)
