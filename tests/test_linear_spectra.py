"""The transfer estimates of ``rockiso linear`` on constructed signals whose answer is known: a
filter with noise added in one band (known coherence), pure tones, and bands that stop at gaps."""
import math

import numpy as np
import pytest
from scipy import signal

from rockiso.analysis.linear_spectra import (WelchSettings, bands, tone_frequency, tone_response,
                                             transfer_estimate)

FS = 20.0  # Hz


def _record(seconds=4000.0, seed=7):
    """x white; y = h * x + n with n white noise band-passed to 1-2 Hz: the coherence is
    |H|^2 S_xx/(|H|^2 S_xx + S_nn), known at every frequency."""
    rng = np.random.default_rng(seed)
    n = int(2 * seconds * FS)  # the estimate takes the second half
    t = np.arange(n) / FS
    x = rng.standard_normal(n)
    b, a = signal.butter(2, 3.0, fs=FS)  # the system: a 3 Hz low-pass
    bn, an = signal.butter(4, [1.0, 2.0], btype="bandpass", fs=FS)
    gain = 1.2  # noise density ~ 1.44 |Bn|^2 against |H|^2 ~ 1 in the band: coherence near 0.4
    y = signal.lfilter(b, a, x) + gain * signal.lfilter(bn, an, rng.standard_normal(n))

    def truth(f):
        _, H = signal.freqz(b, a, worN=f, fs=FS)
        _, Bn = signal.freqz(bn, an, worN=f, fs=FS)
        sxy = np.abs(H) ** 2
        return H, sxy / (sxy + gain ** 2 * np.abs(Bn) ** 2)

    return t, x, y, truth


def test_coherence_and_transfer_of_a_constructed_record():
    t, x, y, truth = _record()
    e = transfer_estimate(t, x, y, WelchSettings(segments=40))
    H, coh = truth(e.f)
    # 80000 samples: segments of 1024 (the power of two within 80000/40), 154 steps of 512 after the first
    assert e.nperseg == 1024 and e.averages == 155 and e.resolution_hz == pytest.approx(FS / 1024)
    low, high = coh < 0.7, coh > 0.99
    inside = (e.f > 0.2) & (e.f < 4.0)  # where x has power through the 3 Hz filter and y too
    assert low[inside].sum() > 20 and high[inside].sum() > 20
    # the estimated coherence follows the known one (155 averages: random error ~ 0.06 at 0.5)
    assert np.max(np.abs(e.coherence[inside] - coh[inside])) < 0.15
    # no bin of low true coherence counts; nearly every bin of high coherence does
    assert not e.valid[inside & low].any()
    assert e.valid[inside & high].mean() > 0.95
    # where a bin counts, the H1 estimate is the filter (noise independent of x does not bias H1)
    v = e.valid
    assert np.max(np.abs(e.H[v] - H[v]) / np.abs(H[v])) < 0.05
    # the bins that count make two bands, one each side of the noisy band: never one across it
    runs = e.valid_bands()
    assert any(hi < 1.0 for lo, hi in runs) and any(lo > 2.0 for lo, hi in runs)
    assert not any(lo < 1.2 and hi > 1.8 for lo, hi in runs), runs


def test_bands_end_at_every_bin_that_does_not_count():
    f = np.arange(10) / 10
    inside = np.ones(10, dtype=bool)
    valid = np.array([0, 1, 1, 0, 1, 1, 1, 0, 0, 1], dtype=bool)
    assert bands(f, inside, valid) == [[0.1, 0.2], [0.4, 0.6], [0.9, 0.9]]
    inside[5] = False
    assert bands(f, inside, valid) == [[0.1, 0.2], [0.4, 0.4], [0.6, 0.6], [0.9, 0.9]]
    assert bands(f, inside, np.zeros(10, dtype=bool)) == []


def test_the_lowest_bins_do_not_count():
    # a record whose phi drifts slowly: the bins by 0 Hz hold the drift, not the transfer
    t = np.arange(0, 1200, 0.05)
    rng = np.random.default_rng(3)
    x = signal.lfilter(*signal.butter(2, 0.5, fs=20.0), rng.standard_normal(t.size))
    y = 0.4 * x + 1e-3 * t
    e = transfer_estimate(t, x, y)
    assert not e.valid[:e.settings.lowest_bin].any()
    assert e.describe()["lowest_frequency_hz"] == pytest.approx(2 * e.resolution_hz)


@pytest.mark.parametrize("f0", [1 / 12, 1 / 3, 0.2137])
def test_a_tone_is_found_and_measured_at_its_frequency(f0):
    t = np.linspace(0, 12 / f0, int(1200 / f0) + 1)  # about 0.01 s steps, the end included
    x = 0.05 * np.sin(2 * math.pi * f0 * t + 0.3) + 0.01
    y = 0.02 * np.sin(2 * math.pi * f0 * t + 0.3 - 2.5) + 0.003 * np.sin(2 * math.pi * 3 * f0 * t) - 0.2
    found = tone_frequency(t, x)
    assert found is not None and found[0] == pytest.approx(f0, rel=1e-7) and found[1] > 0.999999
    H, periods, window = tone_response(t, x, y, f0)
    assert periods == 6 and window[1] == t[-1]
    # whole periods: the mean and the third harmonic are orthogonal to the first (to 1e-6 where a
    # period is no whole number of samples: 0.2137 Hz)
    assert abs(H) == pytest.approx(0.4, rel=1e-6)
    assert np.angle(H) == pytest.approx(-2.5, abs=1e-6)
    # a component at no harmonic (a free oscillation of the platform) leaks, by about its share over
    # the periods averaged: 15 % of the amplitude at 3.1 f0 over 6 periods moves it by 0.2 %
    H, _, _ = tone_response(t, x, y + 0.003 * np.sin(2 * math.pi * 3.1 * f0 * t), f0)
    assert abs(H) == pytest.approx(0.4, rel=5e-3)


def test_a_sea_or_a_chirp_is_no_tone():
    t = np.arange(0, 600, 0.01)
    rng = np.random.default_rng(0)
    w = rng.uniform(0.3, 1.5, 100)
    sea = np.sum(np.cos(np.outer(t, w) + rng.uniform(0, 6.3, 100)), axis=1)
    assert tone_frequency(t, sea) is None
    chirp = signal.chirp(t, 0.02, 600, 0.5)
    assert tone_frequency(t, chirp) is None
    assert tone_frequency(t, np.zeros_like(t)) is None
