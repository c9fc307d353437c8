"""The short-term statistics (models/short_term.py) against closed forms: the Rayleigh significant
amplitude and the exact mode of the largest of N Rayleigh amplitudes, Rice's zero-up-crossing period
of a linear filter driven by Gaussian noise (2 pi / omega_n whatever the damping), and a constructed
signal whose cycles have known Rayleigh amplitudes."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, optimize, stats

from rockiso.models.short_term import (RAYLEIGH_TOP_THIRD, ShortTerm, count_upcrossings,
                                       most_probable_maximum, pooled, significant_amplitude,
                                       spectral_moments, zero_upcrossing_period)


def oscillator_noise(n: int, dt: float, wn: float, zeta: float, rng) -> tuple[np.ndarray, float, float]:
    """A periodic Gaussian process of n samples: white noise through x'' + 2 zeta wn x' + wn^2 x =
    wn^2 w, synthesised in the frequency domain; with its exact m0 and m2 (sums over its bins)."""
    w = 2 * np.pi * np.fft.rfftfreq(n, dt)
    h2 = wn ** 4 / ((wn ** 2 - w ** 2) ** 2 + (2 * zeta * wn * w) ** 2)
    z = rng.standard_normal(len(w)) + 1j * rng.standard_normal(len(w))
    z[0] = 0.0
    z[-1] = z[-1].real * math.sqrt(2)  # the Nyquist bin of an even n is real
    x = np.fft.irfft(z * np.sqrt(h2), n)
    weight = np.full(len(w), 4.0 / n ** 2)  # E|z|^2 = 2, two bins (k, n-k) each
    weight[0] = 0.0
    weight[-1] = 2.0 / n ** 2
    return x, float(np.sum(weight * h2)), float(np.sum(weight * w ** 2 * h2))


def stream(x: np.ndarray, dt: float, chunk: int = 7919) -> ShortTerm:
    st = ShortTerm()
    t = np.arange(len(x)) * dt
    for i in range(0, len(x), chunk):
        st.update(t[i:i + chunk], x[i:i + chunk])
    return st


def test_significant_amplitude_is_half_hs_and_the_rayleigh_top_third():
    # Hs = 4 sqrt(m0) for elevation: the amplitude is half of it
    m0 = 0.66
    assert significant_amplitude(math.sqrt(m0)) == pytest.approx(4 * math.sqrt(m0) / 2, rel=1e-15)
    # the exact mean of the highest third of Rayleigh(sigma) amplitudes, by integration
    sigma = 1.0
    a3 = stats.rayleigh.ppf(2 / 3, scale=sigma)
    top, _ = integrate.quad(lambda a: a * stats.rayleigh.pdf(a, scale=sigma), a3, np.inf)
    assert RAYLEIGH_TOP_THIRD == pytest.approx(3 * top, rel=1e-10)
    assert RAYLEIGH_TOP_THIRD == pytest.approx(2.0, abs=0.005)


@pytest.mark.parametrize("n", [100, 1000, 1350, 10000])
def test_most_probable_maximum_against_the_exact_mode_of_n_rayleigh_amplitudes(n):
    # the density of the largest of n Rayleigh(1): n f(x) F(x)^(n-1); its mode numerically
    def minus_log_density(x):
        return -(math.log(n) + math.log(x) - x * x / 2 + (n - 1) * math.log(-math.expm1(-x * x / 2)))

    mode = optimize.minimize_scalar(minus_log_density, bounds=(0.5, 8), method="bounded",
                                    options={"xatol": 1e-10}).x
    mpm = most_probable_maximum(1.0, n)
    assert mpm == pytest.approx(math.sqrt(2 * math.log(n)))
    # asymptotic in n: within 1.2 % at 100 cycles, 0.5 % at a 3 h sea state's 1350
    assert abs(mpm - mode) / mode < (0.013 if n == 100 else 0.006)
    assert most_probable_maximum(2.5, n) == pytest.approx(2.5 * mpm)


def test_most_probable_maximum_refuses_less_than_one_cycle():
    assert math.isnan(most_probable_maximum(1.0, 0.5))
    assert math.isnan(most_probable_maximum(1.0, float("nan")))
    assert most_probable_maximum(1.0, 1.0) == 0.0


def test_zero_upcrossing_period_of_the_spectral_moments():
    # a single line of frequency w: T_z = 2 pi / w
    assert zero_upcrossing_period(3.0, 3.0 * 0.7 ** 2) == pytest.approx(2 * math.pi / 0.7)
    assert math.isnan(zero_upcrossing_period(1.0, 0.0))
    # an oscillator's response spectrum to white noise: m0 = pi/(4 zeta) wn, m2 = pi/(4 zeta) wn^3
    # (one-sided, unit input), so T_z = 2 pi / wn exactly
    wn, zeta = 0.8, 0.15
    w = np.linspace(0, 400, 2_000_001)
    s = wn ** 4 / ((wn ** 2 - w ** 2) ** 2 + (2 * zeta * wn * w) ** 2)
    m0, m2 = spectral_moments(w, s)
    assert m0 == pytest.approx(math.pi * wn / (4 * zeta), rel=1e-4)
    assert m2 == pytest.approx(math.pi * wn ** 3 / (4 * zeta), rel=5e-3)  # the tail beyond 400 rad/s
    assert zero_upcrossing_period(m0, m2) == pytest.approx(2 * math.pi / wn, rel=3e-3)


@pytest.mark.parametrize("zeta", [0.05, 0.3])
def test_counted_statistics_of_a_linear_filter_match_rice(zeta):
    rng = np.random.default_rng(7)
    dt, wn = 0.05, 1.0
    x, m0, m2 = oscillator_noise(2 ** 22, dt, wn, zeta, rng)
    r = stream(x, dt).result(duration=10800.0)
    assert r.sigma == pytest.approx(math.sqrt(m0), rel=0.03)
    assert r.rms == pytest.approx(math.sqrt(np.mean(x ** 2)), rel=1e-9)
    # Rice: T_z = 2 pi sqrt(m0/m2), equal to 2 pi/wn up to the part of m2 beyond Nyquist
    assert zero_upcrossing_period(m0, m2) == pytest.approx(2 * math.pi / wn, rel=5e-3)
    # about 33,000 cycles: the counted rate within 1.5 % of Rice's
    assert r.tz == pytest.approx(zero_upcrossing_period(m0, m2), rel=0.015)
    assert r.upcrossings == count_upcrossings(x)
    assert r.significant == pytest.approx(2 * r.sigma)
    assert r.mpm == pytest.approx(r.sigma * math.sqrt(2 * math.log(10800.0 / r.tz)))
    assert r.max_abs == pytest.approx(np.abs(x).max())


def test_most_probable_maximum_holds_on_a_gaussian_process():
    # a broad-band process (zeta 0.2): cut into windows of about 200 cycles, the share of windows whose
    # largest x stays below sigma sqrt(2 ln N) is P(max < mode) = 1/e for Rayleigh peaks
    rng = np.random.default_rng(11)
    dt = 0.05
    x, m0, m2 = oscillator_noise(2 ** 23, dt, 1.0, 0.2, rng)
    length = int(200 * 2 * math.pi / dt)
    k = len(x) // length
    tz = zero_upcrossing_period(m0, m2)
    mpm = most_probable_maximum(math.sqrt(m0), length * dt / tz)
    below = float(np.mean(x[:k * length].reshape(k, length).max(axis=1) < mpm))
    sd = math.sqrt(math.exp(-1) * (1 - math.exp(-1)) / k)
    assert abs(below - math.exp(-1)) < 3.5 * sd, (below, k)


def test_a_constructed_signal_of_rayleigh_cycles():
    # cycles of period T0, each a sine of its own Rayleigh amplitude: sigma^2 = E[a^2]/2 = s^2,
    # T_z = T0, half-heights = the amplitudes, the counted significant amplitude their top third
    rng = np.random.default_rng(3)
    s, T0, n_cycles, per = 0.2, 8.0, 20000, 64
    a = stats.rayleigh.rvs(scale=s, size=n_cycles, random_state=rng)
    phase = np.linspace(0, 2 * np.pi, per, endpoint=False) + np.pi / per  # never exactly 0
    x = (a[:, None] * np.sin(phase)[None, :]).ravel()
    st = stream(x, T0 / per, chunk=1000)
    r = st.result()
    assert r.upcrossings == n_cycles - 1  # the first cycle starts above zero
    # the window is the samples' span, (n_cycles per - 1) dt
    assert r.tz == pytest.approx(T0 * (n_cycles - 1 / per) / (n_cycles - 1), rel=1e-12)
    assert r.sigma == pytest.approx(s, rel=0.01)
    # the finished cycles lie between the first and the last crossing; their sampled extremes are
    # a cos(pi/per) (the samples nearest the crest and the trough)
    half = np.sort(a[1:-1]) * math.cos(math.pi / per)
    assert r.significant_counted == pytest.approx(half[len(half) - len(half) // 3:].mean(), rel=1e-12)
    assert r.significant_counted == pytest.approx(RAYLEIGH_TOP_THIRD * s, rel=0.02)
    assert r.mpm == pytest.approx(r.sigma * math.sqrt(2 * math.log(r.window / r.tz)))


def test_chunks_do_not_change_the_figures():
    rng = np.random.default_rng(5)
    x, _, _ = oscillator_noise(2 ** 14, 0.1, 1.0, 0.1, rng)
    whole = stream(x, 0.1, chunk=len(x)).result(3600.0)
    for chunk in (1, 2, 3, 97, 4096):
        part = stream(x, 0.1, chunk=chunk).result(3600.0)
        assert part.upcrossings == whole.upcrossings
        assert part.significant_counted == pytest.approx(whole.significant_counted, rel=1e-12)
        assert part.rms == pytest.approx(whole.rms, rel=1e-12)
        assert part.max_abs == whole.max_abs


def test_pooled_realisations_equal_one_long_record():
    rng = np.random.default_rng(9)
    dt = 0.1
    parts = [oscillator_noise(2 ** 15, dt, 1.0, 0.1, rng)[0] for _ in range(4)]
    each = [stream(p, dt).result(3600.0) for p in parts]
    p = pooled(each)
    assert p.rms == pytest.approx(math.sqrt(np.mean(np.concatenate(parts) ** 2)), rel=1e-9)
    assert p.upcrossings == sum(e.upcrossings for e in each)
    assert p.tz == pytest.approx(sum(e.window for e in each) / p.upcrossings)
    assert p.mpm == pytest.approx(p.sigma * math.sqrt(2 * math.log(3600.0 / p.tz)))
    assert p.max_abs == max(e.max_abs for e in each)
    assert math.isnan(pooled([]).rms)


def test_a_silent_or_short_signal_has_no_period_and_no_maximum():
    st = ShortTerm()
    st.update([0.0, 1.0, 2.0], [0.1, 0.2, 0.3])
    r = st.result(100.0)
    assert r.upcrossings == 0 and math.isnan(r.tz) and math.isnan(r.mpm)
    assert math.isnan(r.significant_counted)
    assert math.isnan(ShortTerm().result().rms)
