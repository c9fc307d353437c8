"""The ensemble statistics of rockiso assess (models/ensemble_stats.py) against independent references:
the most probable maximum of synthetic Rayleigh peaks against the exact mode of their maximum, and
the drift indicator on the pure model (no FMU): a harmonic input does not drift over 3 h, two tones
of the same rms beating at 63 s do."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import optimize, stats

from rockiso.models.ensemble_stats import band_edge, drift_fraction, gumbel_mpm, percentiles, welch_psd
from rockiso.models.excitation import Harmonic
from rockiso.models.qzs_dynamics import FullMechanism, simulate
from rockiso.results import DRIFT_MESSAGE, Results, format_summary

DEG = math.pi / 180


def _rayleigh_mpm(n: int, sigma: float) -> float:
    """The exact mode of the maximum of n Rayleigh(sigma) variables: argmax of n f F^(n-1)."""
    def neg_log_density(x):
        return -(stats.rayleigh.logpdf(x, scale=sigma) + (n - 1) * stats.rayleigh.logcdf(x, scale=sigma))
    return float(optimize.minimize_scalar(neg_log_density, bounds=(0.5 * sigma, 8 * sigma), method="bounded",
                                          options={"xatol": 1e-10}).x)


def test_mpm_recovers_rayleigh_peaks_within_its_stated_error():
    # 10 "seeds" of 1350 peaks each (3 h of 8 s waves), each cut into 10 blocks
    n_peaks, seeds, blocks, sigma = 1350, 10, 10, 2.0
    truth = _rayleigh_mpm(n_peaks, sigma)
    assert truth == pytest.approx(sigma * math.sqrt(2 * math.log(n_peaks)), rel=0.01)  # the asymptote
    rng = np.random.default_rng(42)
    estimates, errors = [], []
    for _ in range(60):
        peaks = rng.rayleigh(sigma, (seeds, n_peaks))
        fit = gumbel_mpm(peaks.reshape(seeds, blocks, -1).max(axis=2).ravel(), blocks)
        estimates.append(fit.mpm)
        errors.append(fit.mpm_error)
    estimates, errors = np.array(estimates), np.array(errors)
    within = np.abs(estimates - truth) <= 2 * errors
    assert within.mean() >= 0.9  # two stated errors cover about 95 %
    assert abs(estimates.mean() - truth) < 0.5 * errors.mean()  # the method's bias is small against its error
    assert errors.std() < 0.3 * errors.mean() and errors.mean() == pytest.approx(estimates.std(), rel=0.3)


def test_exceedance_of_a_run_maximum_against_the_exact_rayleigh_answer():
    # the probability that a run's maximum (1350 Rayleigh peaks) exceeds a level: exactly
    # 1 - F_R(level)^1350. The Gumbel fitted to 10 seeds' block maxima (135 peaks a block, not yet
    # Gumbel-distributed) is conservative in the tail: measured, true 76 / 42 / 15 / 5.3 % read
    # 77 / 51 / 25 / 12 % (means of 40 ensembles); the assessment says so
    n_peaks, seeds, blocks, sigma = 1350, 10, 10, 2.0
    rng = np.random.default_rng(7)
    for level in (7.4, 7.9, 8.5, 9.0):
        exact = -math.expm1(n_peaks * stats.rayleigh.logcdf(level, scale=sigma))
        got = []
        for _ in range(40):
            peaks = rng.rayleigh(sigma, (seeds, n_peaks))
            got.append(gumbel_mpm(peaks.reshape(seeds, blocks, -1).max(axis=2).ravel(), blocks).exceedance(level))
        got = np.array(got)
        assert exact - 0.03 <= got.mean() <= 2.5 * exact + 0.02, (level, exact, got.mean())  # never optimistic
        assert got.std() < 0.7 * exact + 0.02
    # the closed form itself: at the MPM of a Gumbel run maximum, P(max > mpm) = 1 - 1/e
    fit = gumbel_mpm(rng.gumbel(3.0, 0.5, 400), 10)
    assert fit.exceedance(fit.mpm) == pytest.approx(1 - math.exp(-1), abs=1e-12)
    assert fit.exceedance(fit.mpm + 50 * fit.beta) == pytest.approx(10 * math.exp(-(fit.mpm + 50 * fit.beta - fit.mu) / fit.beta),
                                                                    rel=1e-9)  # tiny, no cancellation


def test_gumbel_fit_degenerate_input():
    fit = gumbel_mpm([1.0, 1.0, 1.0], 10)
    assert fit.mpm == 1.0 and math.isnan(fit.mpm_error)
    assert math.isnan(fit.exceedance(0.5))
    assert percentiles([]) == {"median": pytest.approx(math.nan, nan_ok=True), "p10": pytest.approx(math.nan, nan_ok=True),
                               "p90": pytest.approx(math.nan, nan_ok=True)}
    assert percentiles(range(11)) == {"median": 5.0, "p10": 1.0, "p90": 9.0}


def test_band_edge_and_drift_fraction_of_known_spectra():
    f = np.linspace(0.001, 1.0, 1000)
    p_ref = np.where((f > 0.1) & (f < 0.3), 1.0, 0.0)  # a flat band 0.1..0.3 Hz
    edge = band_edge(f, p_ref)
    assert edge == pytest.approx(0.5 * (0.1 + 0.01 * 0.2), abs=2e-3)  # half the 1 % point of the band
    p_out = np.where(f < 0.02, 3.0, 0.0) + p_ref  # 20 bins of 3 below the edge, 199 of 1 in the band
    below, total = 3.0 * np.sum(f < 0.02), 3.0 * np.sum(f < 0.02) + p_ref.sum()
    assert drift_fraction(f, p_ref, p_out) == pytest.approx(below / total)
    assert math.isnan(drift_fraction(f, p_ref, np.zeros_like(f)))


class _Tones:
    """theta = sum of ramped harmonics (the same ramp as the sea's), a pure-model excitation."""

    def __init__(self, amplitudes, periods, ramp=30.0):
        self.parts = [Harmonic(a, T, 0.0, 0.0, ramp) for a, T in zip(amplitudes, periods)]

    def __call__(self, t):
        r = [h(t) for h in self.parts]
        return tuple(sum(x[i] for x in r) for i in range(3))


RMS = 7.5 * DEG  # sea state 5's deck roll rms over 600 s


@pytest.fixture(scope="module")
def pure_runs():
    """The paper's bare design (h = h_c, c = 10, c_t = 0), pure model, 0.5 s output: a harmonic of
    8 s for 3 h; two tones of 8 s and the period beating with it at 63 s, the same rms, for 1 h."""
    m = FullMechanism()
    amp = RMS * math.sqrt(2)
    harmonic = simulate(m, Harmonic(amp, 8.0, 0.0, 0.0, 30.0), 3 * 3600.0, dt_out=0.5, rtol=1e-8, atol=1e-10)
    beat = simulate(m, _Tones([amp / math.sqrt(2)] * 2, [8.0, 1 / (1 / 8 - 1 / 63)]), 3600.0, dt_out=0.5,
                    rtol=1e-8, atol=1e-10)
    return {"harmonic": harmonic, "beat": beat}


def _drift(r) -> float:
    st = r.t >= r.t[-1] / 2
    f, p_th = welch_psd(r.theta[st], 2.0)
    _, p_ph = welch_psd(r.phi[st], 2.0)
    return drift_fraction(f, p_th, p_ph)


def test_drift_indicator_separates_a_harmonic_from_a_beat(pure_runs):
    h, b = _drift(pure_runs["harmonic"]), _drift(pure_runs["beat"])
    assert h < 0.01  # measured 1e-6
    assert b > 0.5   # measured 0.87
    red = lambda r: 1 - np.sqrt(np.mean(r.phi[r.t >= r.t[-1] / 2] ** 2) / np.mean(r.theta[r.t >= r.t[-1] / 2] ** 2))  # noqa: E731
    assert red(pure_runs["harmonic"]) == pytest.approx(0.64, abs=0.01)  # holds for 3 h (64 %)
    assert red(pure_runs["beat"]) < 0.3                                 # the beat falls (4-30 %)


@pytest.mark.parametrize("case, flagged", [("harmonic", False), ("beat", True)])
def test_run_summary_flags_the_slow_drift(pure_runs, case, flagged):
    r = pure_runs[case]
    res = Results.from_columns(["time", "wave.theta", "isolator.phi"], np.column_stack([r.t, r.theta, r.phi]),
                               scenario=case, units={"wave.theta": "rad", "isolator.phi": "rad"},
                               reference="wave.theta", step_size=0.5)
    s = res.summary()
    d = s["outputs"]["isolator.phi"]["drift_fraction"]
    assert (d >= 0.5) is flagged
    assert (DRIFT_MESSAGE in format_summary(s)) is flagged
    assert DRIFT_MESSAGE == "slow drift: a longer run will differ"
