"""The hand-written wave spectra (rockiso.models.sea_wave) against MHKiT's, an independent marine
library (NREL's Marine and Hydrokinetic Toolkit), and the sea's statistics recovered by MHKiT from our
realisations.

MHKiT is not a test dependency (``pip install "mhkit[wave]"``: about 20 packages, among them
scikit-learn, statsmodels, pyarrow, netCDF4 and h5pyd, and a minute of import on a busy machine), so
these tests skip where it is absent. Both libraries use the same definitions: the two-parameter
(Bretschneider/ITTC) Pierson-Moskowitz spectrum in Hs and Tp, and DNV's JONSWAP with
A_gamma = 1 - 0.287 ln(gamma) and sigma 0.07/0.09; MHKiT states S(f) in m^2/Hz, ours S(omega) in
m^2 s/rad = S(f) / (2 pi).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from rockiso.models.rao_table import RaoTable
from rockiso.models.sea_wave import IrregularSea, jonswap, pierson_moskowitz, spectral_moment, wave_spectrum

pytestmark = pytest.mark.slow  # importing MHKiT's wave module takes long


@pytest.fixture(scope="module")
def resource():
    return pytest.importorskip("mhkit.wave.resource",
                               reason='MHKiT is not installed (pip install "mhkit[wave]")')


F = np.linspace(0.005, 1.5, 3000)  # Hz


def _compare(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Largest relative difference where MHKiT's value is a normal number; both zero elsewhere."""
    normal = theirs > 1e-300
    assert np.all(ours[~normal] < 1e-290)
    return float(np.max(np.abs(ours[normal] / theirs[normal] - 1.0)))


@pytest.mark.parametrize("hs, tp", [(3.25, 9.7), (0.875, 7.5), (7.5, 15.0), (1.0, 3.0)])
def test_pierson_moskowitz_equals_mhkit(resource, hs, tp):
    theirs = np.asarray(resource.pierson_moskowitz_spectrum(F, tp, hs, to_pandas=False).to_array()).ravel()
    ours = pierson_moskowitz(2 * math.pi * F, hs, tp) * 2 * math.pi
    assert _compare(ours, theirs) <= 1e-10


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 5.0, 7.0])
@pytest.mark.parametrize("hs, tp", [(3.25, 9.7), (7.5, 15.0)])
def test_jonswap_with_gamma_and_sigma_equals_mhkit(resource, hs, tp, gamma):
    theirs = np.asarray(resource.jonswap_spectrum(F, tp, hs, gamma=gamma, to_pandas=False).to_array()).ravel()
    ours = jonswap(2 * math.pi * F, hs, tp, gamma) * 2 * math.pi
    assert _compare(ours, theirs) <= 1e-10


def test_hs_and_tp_recovered_from_our_realisations(resource):
    """The wave elevation itself is our synthesis through a unit RAO (amplitude 1 rad/m, phase 0):
    10 realisations of 1 h (2000 components, Rayleigh amplitudes: a Gaussian sea), each analysed by MHKiT (Welch
    spectrum, Hs = 4 sqrt(m0), Tp = 1 / f at the spectral peak). Their mean is within three standard
    errors of the seeds' spread (plus one spectral bin for Tp) of the sea's own values: Hs of the
    synthesised band's m0 (the components span omega_min..omega_max = 0.2..3 rad/s) and Tp."""
    pd = pytest.importorskip("pandas")
    hs, tp, fs, nnft = 3.25, 9.7, 4.0, 4096
    w = np.linspace(0.1, 3.5, 341)
    unit = RaoTable.from_complex(w, [90.0], np.ones_like(w))
    t = np.arange(0.0, 3600.0, 1.0 / fs)
    hs_hat, tp_hat = [], []
    for seed in range(10):
        sea = IrregularSea(Hs=hs, Tp=tp, roll_model=2, rao=unit, random_amplitudes=True, seed=seed,
                           n_components=2000,
                           ramp_time=0.0)
        eta = pd.Series(sea(t)[0], index=t)
        spectrum = resource.elevation_spectrum(eta, fs, nnft)
        hs_hat.append(float(np.asarray(resource.significant_wave_height(spectrum)).ravel()[0]))
        tp_hat.append(float(np.asarray(resource.peak_period(spectrum)).ravel()[0]))
    m0_band = spectral_moment(lambda x: wave_spectrum(x, hs, tp), 0, 0.2, 3.0)
    hs_band = 4 * math.sqrt(m0_band)
    bin_period = tp * tp * fs / nnft  # one frequency bin at Tp, in seconds
    hs_mean, hs_se = np.mean(hs_hat), np.std(hs_hat, ddof=1) / math.sqrt(10)
    tp_mean, tp_se = np.mean(tp_hat), np.std(tp_hat, ddof=1) / math.sqrt(10)
    print(f"Hs {hs_mean:.4f} +- {hs_se:.4f} m (band {hs_band:.4f}, nominal {hs}); "
          f"Tp {tp_mean:.3f} +- {tp_se:.3f} s (nominal {tp}, one bin {bin_period:.3f} s)")
    assert abs(hs_mean - hs_band) <= 3 * hs_se
    assert abs(tp_mean - tp) <= 3 * tp_se + bin_period
    assert abs(hs_band / hs - 1) <= 0.01  # the band holds nearly all of Hs^2/16
