"""Wave spectra, ship roll response and the irregular-sea excitation.

References are independent of the model code: the spectra are re-written here in frequency (Hz) form
(as in DNV-RP-C205 and mhkit's ``jonswap_spectrum``), integrals use scipy.integrate.quad, and the
sea-state-5 figure (sigma_roll = 7.85 deg) is the reference figure of docs/sea-and-sensor.md section 3.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from rockiso.models.sea_wave import (
    IrregularSea, SeaWaveParameters, dnv_gamma, jonswap, make_excitation, pierson_moskowitz,
    roll_rao, roll_spectrum,
)
from rockiso.models.excitation import Chirp, Harmonic
from rockiso.models.validation import ParameterError

SEA_STATE_5 = dict(Hs=3.25, Tp=9.7, spectrum=2, gamma=3.3, roll_period=8.0, roll_damping=0.1,
                   slope_factor=1.0)


def jonswap_hz(f, Hs, Tp, gamma):
    """JONSWAP in m^2/Hz, written from DNV-RP-C205 in frequency form (mhkit's formulation)."""
    f = np.asarray(f, dtype=float)
    fp = 1.0 / Tp
    b = 1.25 * fp ** 4
    s_pm = b * (Hs / 2.0) ** 2 * f ** -5.0 * np.exp(-b * f ** -4.0)
    sig = np.where(f <= fp, 0.07, 0.09)
    return (1 - 0.287 * np.log(gamma)) * s_pm * gamma ** np.exp(-(f - fp) ** 2 / (2 * sig ** 2 * fp ** 2))


def m0(s, lo=1e-3, hi=60.0, peak=None):
    return quad(s, lo, hi, limit=500, points=None if peak is None else [peak], epsabs=0, epsrel=1e-11)[0]


@pytest.mark.parametrize("Hs, Tp", [(1.0, 5.0), (3.25, 9.7), (9.0, 15.0)])
def test_pierson_moskowitz_m0_is_hs2_over_16(Hs, Tp):
    got = m0(lambda w: pierson_moskowitz(w, Hs, Tp), peak=2 * math.pi / Tp)
    assert got == pytest.approx(Hs * Hs / 16.0, rel=1e-6)  # exact for PM


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 4.0, 5.0])
def test_jonswap_m0_within_half_percent(gamma):
    Hs, Tp = 3.25, 9.7
    got = m0(lambda w: jonswap(w, Hs, Tp, gamma), peak=2 * math.pi / Tp)
    assert abs(got / (Hs * Hs / 16.0) - 1.0) < 0.005


@pytest.mark.parametrize("gamma", [1.0, 3.3, 5.0, 7.0])
def test_jonswap_shape_matches_frequency_form(gamma):
    Hs, Tp = 2.0, 8.0
    f = np.linspace(0.02, 1.0, 2000)
    # S(omega) = S(f) / (2 pi)
    got = 2 * np.pi * jonswap(2 * np.pi * f, Hs, Tp, gamma)
    ref = jonswap_hz(f, Hs, Tp, gamma)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * ref.max())
    assert np.array_equal(jonswap(np.array([0.0, -1.0]), Hs, Tp, gamma), [0.0, 0.0])


def test_dnv_gamma_rule():
    assert dnv_gamma(4.0, 7.0) == 5.0  # Tp/sqrt(Hs) = 3.5
    assert dnv_gamma(1.0, 5.5) == 1.0
    assert dnv_gamma(4.0, 8.6) == pytest.approx(math.exp(5.75 - 1.15 * 4.3))


def test_roll_rao_limits():
    Tn, z = 8.0, 0.1
    wn = 2 * np.pi / Tn
    # Far below resonance the roll follows the wave slope k*a = omega^2/g; at resonance |H| = k/(2 z).
    w = np.array([0.01, wn])
    h = roll_rao(w, Tn, z)
    assert abs(h[0]) == pytest.approx(w[0] ** 2 / 9.80665, rel=1e-3)
    assert abs(h[1]) == pytest.approx(wn ** 2 / 9.80665 / (2 * z), rel=1e-12)
    assert np.angle(h[1]) == pytest.approx(-np.pi / 2)


def test_sea_state_5_roll_figure_matches_the_derivation():
    s = lambda w: roll_spectrum(w, **SEA_STATE_5)
    wp, wn = 2 * np.pi / 9.7, 2 * np.pi / 8.0
    mom0 = quad(s, 1e-3, 20, points=[wp, wn], limit=500)[0]
    mom2 = quad(lambda w: w * w * s(w), 1e-3, 20, points=[wp, wn], limit=500)[0]
    assert math.degrees(math.sqrt(mom0)) == pytest.approx(7.85, abs=0.02)
    assert 2 * math.pi * math.sqrt(mom0 / mom2) == pytest.approx(7.85, abs=0.02)  # Tz
    assert math.degrees(math.sqrt(mom2)) == pytest.approx(6.28, abs=0.02)  # roll-rate sigma


def band_integral(sea, n):
    wp, wn = 2 * np.pi / sea.Tp, 2 * np.pi / sea.roll_period
    return quad(lambda w: w ** n * sea.roll_spectrum(w), sea.omega_min, sea.omega_max,
                points=[wp, wn], limit=500)[0]


def test_variance_over_one_hour_and_ten_seeds_matches_roll_spectrum():
    t = np.arange(0.0, 3600.0, 0.5)
    var, var_rate = [], []
    for seed in range(10):
        sea = IrregularSea(**SEA_STATE_5, seed=seed, ramp_time=0.0)
        th, thd, _ = sea(t)
        var.append(th.var())
        var_rate.append(thd.var())
    sea = IrregularSea(**SEA_STATE_5, ramp_time=0.0)
    assert np.mean(var) / band_integral(sea, 0) == pytest.approx(1.0, abs=0.03)
    assert np.mean(var_rate) / band_integral(sea, 2) == pytest.approx(1.0, abs=0.03)
    assert math.degrees(math.sqrt(np.mean(var))) == pytest.approx(7.85, abs=0.25)


def test_rayleigh_amplitudes_have_the_right_mean_variance():
    # Fixed amplitudes: the same variance in every realisation; Rayleigh: a spread, same mean.
    fixed = [IrregularSea(seed=s).variance for s in range(200)]
    rayleigh = [IrregularSea(seed=s, random_amplitudes=True).variance for s in range(200)]
    target = band_integral(IrregularSea(), 0)
    assert np.std(fixed) / target < 0.02
    assert np.mean(rayleigh) / target == pytest.approx(1.0, abs=0.05)
    assert np.std(rayleigh) / target > 0.1
    # Frequencies and phases do not depend on the amplitude choice.
    a, b = IrregularSea(seed=4), IrregularSea(seed=4, random_amplitudes=True)
    assert np.array_equal(a.omega, b.omega) and np.array_equal(a.phase, b.phase)


def test_rates_match_finite_differences():
    sea = IrregularSea(seed=3, ramp_time=20.0)
    # Grid off the ramp's ends, where the third derivative (not checked here) has its jumps.
    t = np.linspace(0.0, 200.0, 2001) + 0.037
    h = 1e-4
    thp, thdp, _ = sea(t + h)
    thm, thdm, _ = sea(t - h)
    _, thd, thdd = sea(t)
    assert np.max(np.abs(thd - (thp - thm) / (2 * h))) < 1e-7 * np.max(np.abs(thd))
    assert np.max(np.abs(thdd - (thdp - thdm) / (2 * h))) < 1e-7 * np.max(np.abs(thdd))


def test_no_repetition_within_three_hours():
    sea = IrregularSea(**SEA_STATE_5, seed=11, ramp_time=0.0)
    # Equally spaced components w_i = i dw repeat every 2 pi / dw (449 s here):
    dw = (sea.omega_max - sea.omega_min) / sea.n_components
    period = 2 * np.pi / dw
    dt = period / 900  # the repetition lags fall on the grid
    t = np.arange(0.0, 3 * 3600.0, dt)
    x = sea(t)[0]
    lags = [900 * k for k in range(1, int(t[-1] / period))]
    w_eq = dw * (np.arange(sea.n_components) + math.ceil(sea.omega_min / dw))
    x_eq = np.cos(np.multiply.outer(t, w_eq) + sea.phase) @ sea.amplitude

    def corr(y, n):
        return np.corrcoef(y[:-n], y[n:])[0, 1]

    assert min(corr(x_eq, n) for n in lags) > 0.95  # the check sees repetition when there is one
    rho = np.array([corr(x, n) for n in lags])
    # Random-in-bin frequencies: what is left at those lags is the realisation's sampling noise,
    # about 1/sqrt(effective number of components) ~ 0.2 (max 0.48 and mean 0.17 over seeds 0-9).
    assert np.max(np.abs(rho)) < 0.7
    assert np.mean(np.abs(rho)) < 0.3


def test_same_instants_same_values_on_any_grid():
    sea = IrregularSea(seed=5)
    out = {}
    for h in (0.001, 0.01, 0.25):
        n = int(round(60.0 / h))
        t = np.arange(n + 1) * h  # a master's grid: t_k = k h
        th, thd, thdd = sea(t)
        stride = int(round(0.25 / h))
        out[h] = np.array([th[::stride], thd[::stride], thdd[::stride]])
    np.testing.assert_allclose(out[0.001], out[0.25], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[0.01], out[0.25], rtol=0, atol=1e-12)
    # Scalar calls (the FMU path) give the array values, in any order.
    for tk in (59.75, 0.25, 13.0):
        k = int(round(tk / 0.25))
        np.testing.assert_allclose(sea(tk), out[0.25][:, k], rtol=0, atol=1e-13)


def test_seeds():
    t = np.arange(0.0, 3600.0, 0.5)
    a = IrregularSea(seed=7)(t)[0]
    assert np.array_equal(a, IrregularSea(seed=7)(t)[0])
    xs = np.array([IrregularSea(seed=s)(t)[0] for s in range(8)])
    c = np.corrcoef(xs)
    assert np.max(np.abs(c - np.eye(len(xs)))) < 0.3


def test_offset_and_ramp():
    sea = IrregularSea(seed=1, offset=0.05, ramp_time=30.0)
    assert sea(0.0) == (0.05, 0.0, 0.0)
    plain = IrregularSea(seed=1, offset=0.05, ramp_time=0.0)
    np.testing.assert_allclose(sea(40.0), plain(40.0), atol=1e-15)


def test_make_excitation_modes():
    h = make_excitation(1, amplitude=0.1, period=5.0, phase=0.2, ramp_time=0.0)
    assert isinstance(h, Harmonic) and h(1.0) == Harmonic(0.1, 5.0, 0.2)(1.0)
    c = make_excitation(2, amplitude=0.1, f_start=0.1, f_end=0.2, sweep_time=50.0)
    assert isinstance(c, Chirp) and c.f_end == 0.2
    s = make_excitation(3, Hs=2.0, seed=9, n_components=50)
    assert isinstance(s, IrregularSea) and s.Hs == 2.0 and s.omega.size == 50
    with pytest.raises(TypeError):
        make_excitation(3, hs=2.0)  # misspelled names are not silently ignored


@pytest.mark.parametrize("kwargs, text", [
    (dict(period=0.0), "period = 0.0 s is out of range: valid is period >= 0.1 s"),
    (dict(Tp=-1.0), "Tp = -1.0 s is out of range: valid is 1 s <= Tp <= 40 s"),
    (dict(Hs=0.0), "Hs = 0.0 m is out of range: valid is 0 m < Hs <= 30 m"),
    (dict(n_components=0), "n_components = 0 is out of range: valid is 1 <= n_components <= 100000"),
    (dict(n_components=2.5), "n_components = 2.5 is out of range: valid is an integer"),
    (dict(omega_min=2.0, omega_max=1.0),
     "omega_min = 2.0 rad/s is out of range: valid is omega_min < omega_max = 1 rad/s"),
    (dict(mode=4), "mode = 4 is out of range: valid is 1 <= mode <= 3"),
    (dict(spectrum=3), "spectrum = 3 is out of range: valid is 1 <= spectrum <= 2"),
    (dict(roll_damping=0.0), "roll_damping = 0.0 is out of range: valid is 0 < roll_damping <= 1"),
    (dict(f_start=0.0), "f_start = 0.0 Hz is out of range: valid is 0 Hz < f_start <= 10 Hz"),
    (dict(gamma=0.5), "gamma = 0.5 is out of range: valid is 1 <= gamma <= 7"),
])
def test_bad_parameters_are_rejected_with_name_value_and_range(kwargs, text):
    with pytest.raises(ParameterError) as err:
        SeaWaveParameters(**kwargs)
    assert text in str(err.value)


def test_pickles_as_parameters_and_rebuilds_identically():
    import pickle

    sea = IrregularSea(seed=13, random_amplitudes=True, n_components=300)
    blob = pickle.dumps(sea)
    assert len(blob) < 1000  # the parameters, not the 300-component arrays
    again = pickle.loads(blob)
    assert again == sea and again(123.4) == sea(123.4)
    assert np.array_equal(again.omega, sea.omega) and np.array_equal(again.amplitude, sea.amplitude)


def test_scalar_types():
    sea = IrregularSea(seed=2)
    ref = sea(5.0)
    assert sea(5) == ref and sea(np.float64(5.0)) == ref and sea(np.int64(5)) == ref
    assert all(isinstance(x, float) for x in ref)


def test_spectral_moment_helper():
    from rockiso.models.sea_wave import spectral_moment

    s = lambda w: roll_spectrum(w, **SEA_STATE_5)
    for n in (0, 2):
        ref = quad(lambda w: w ** n * s(w), 0.2, 3.0, points=[2 * np.pi / 9.7, 2 * np.pi / 8.0],
                   limit=500)[0]
        assert spectral_moment(s, n, 0.2, 3.0) == pytest.approx(ref, rel=1e-6)
