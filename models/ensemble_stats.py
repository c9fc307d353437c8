"""Statistics of an ensemble of sea-state runs, physics-free (numpy/scipy only): the drift indicator
(the share of a signal's variance below the sea's band) and the most probable maximum from a fitted
extreme-value distribution.

**The sea's band and the drift fraction.** The band's lower edge is half the frequency below which
the excitation (the deck angle theta) holds :data:`BAND_QUANTILE` (1 %) of its variance. The drift
fraction of an output is the share of its variance (mean removed) below that edge: near 0 when the
output moves with the sea (a harmonic input: the same line, with the same leakage, as theta's), near 1
when a slow motion the sea does not contain dominates it (the QZS isolator's slow drift,
docs/physics.md). Half the 1 % frequency keeps the spectral leakage of a line at the band's edge
out: the edge of a harmonic's own spectrum holds far less than 1 % of its variance below half its
frequency.

**The most probable maximum (MPM).** Method of block maxima: each run is cut into
``n_blocks`` equal blocks, the blocks' maxima (pooled over the seeds) are fitted with a Gumbel (Type I)
distribution by maximum likelihood (``scipy.stats.gumbel_r.fit``), and the maximum over a whole
run then follows a Gumbel of location mu + beta ln(n_blocks) and the same scale: its mode, the MPM,
is mu + beta ln(n_blocks). The standard error is the delta method on the Gumbel's Fisher information
(per observation (1/beta^2) [[1, -(1 - gamma)], [-(1 - gamma), (1 - gamma)^2 + pi^2/6]], gamma
Euler's constant). Checked in tests/test_ensemble_stats.py on synthetic Rayleigh peaks against the
exact mode of the maximum of N Rayleigh variables (10 seeds x 1350 peaks: bias 0.5 % of the MPM, a
quarter of the stated error; 97 % of 200 estimates within two stated errors).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["BAND_QUANTILE", "band_edge", "drift_fraction", "welch_psd", "GumbelFit", "gumbel_mpm",
           "percentiles"]

#: The excitation's variance fraction that defines the sea's band's lower edge (halved: see above).
BAND_QUANTILE = 0.01
EULER_GAMMA = 0.5772156649015329


def welch_psd(x: np.ndarray, fs: float, segment_s: float = 1024.0) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectral density of ``x`` (sampled at ``fs`` Hz): Welch, Hann segments of
    ``segment_s`` seconds (the whole signal when shorter), mean removed. The zero frequency is
    dropped."""
    from scipy.signal import welch

    x = np.asarray(x, dtype=float)
    nper = int(min(len(x), max(8, round(segment_s * fs))))
    f, p = welch(x, fs=fs, nperseg=nper, detrend="constant")
    return f[1:], p[1:]


def band_edge(f: np.ndarray, p_reference: np.ndarray, quantile: float = BAND_QUANTILE) -> float:
    """Half the frequency below which ``p_reference`` (a power spectrum on ``f``) holds ``quantile``
    of its variance: the lower edge of the excitation's band [the unit of f]."""
    f = np.asarray(f, dtype=float)
    c = np.cumsum(np.asarray(p_reference, dtype=float))
    if not len(c) or not c[-1] > 0:
        return float("nan")
    i = int(np.searchsorted(c / c[-1], quantile))
    return 0.5 * float(f[min(i, len(f) - 1)])


def drift_fraction(f: np.ndarray, p_reference: np.ndarray, p_output: np.ndarray,
                   quantile: float = BAND_QUANTILE) -> float:
    """The share of ``p_output``'s variance below the band edge of ``p_reference`` (both power
    spectra on the same frequencies ``f``, zero frequency excluded): 0..1, NaN for a silent output."""
    edge = band_edge(f, p_reference, quantile)
    p = np.asarray(p_output, dtype=float)
    total = float(p.sum())
    if not total > 0 or not math.isfinite(edge):
        return float("nan")
    return float(p[np.asarray(f) < edge].sum() / total)


@dataclass(frozen=True)
class GumbelFit:
    """A Gumbel fit to block maxima and the most probable maximum over ``n_blocks`` blocks."""

    mu: float
    beta: float
    n_maxima: int
    n_blocks: int          # blocks per run: the MPM is of the maximum over this many blocks
    mpm: float             # mu + beta ln(n_blocks)
    mpm_error: float       # standard error (delta method)
    method: str = "block maxima, Gumbel (Type I) fitted by maximum likelihood (scipy.stats.gumbel_r)"

    def as_dict(self) -> dict:
        return {"mu": self.mu, "beta": self.beta, "n_maxima": self.n_maxima, "n_blocks": self.n_blocks,
                "mpm": self.mpm, "mpm_error": self.mpm_error, "method": self.method}

    def exceedance(self, level: float) -> float:
        """P(the maximum over a whole run (``n_blocks`` blocks) > ``level``) under the fit:
        1 - F(level)^n_blocks, F(x) = exp(-exp(-(x - mu)/beta)) the blocks' Gumbel. NaN for a
        degenerate fit (beta 0)."""
        if not (self.beta > 0 and math.isfinite(self.mu)):
            return float("nan")
        # -expm1(n log F) = 1 - F^n without the cancellation when the probability is small
        return float(-math.expm1(-self.n_blocks * math.exp(-(level - self.mu) / self.beta)))


def gumbel_mpm(block_maxima, n_blocks: int) -> GumbelFit:
    """Fit a Gumbel to ``block_maxima`` (pooled over runs; each run cut into ``n_blocks`` blocks) and
    return the most probable maximum of a whole run with its standard error (module docstring).
    Needs at least 3 finite maxima that are not all equal (else mpm is the largest, error NaN)."""
    from scipy import stats

    x = np.asarray(block_maxima, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 3 or np.ptp(x) <= 1e-12 * max(1.0, float(np.abs(x).max())):
        top = float(x.max()) if len(x) else float("nan")
        return GumbelFit(top, 0.0, len(x), int(n_blocks), top, float("nan"))
    mu, beta = (float(v) for v in stats.gumbel_r.fit(x))
    ln_n = math.log(n_blocks)
    g1 = 1.0 - EULER_GAMMA
    # inverse Fisher information per observation: beta^2/(pi^2/6) [[g1^2 + pi^2/6, g1], [g1, 1]]
    c = beta * beta / (math.pi ** 2 / 6.0)
    var = c * ((g1 * g1 + math.pi ** 2 / 6.0) + 2.0 * g1 * ln_n + ln_n * ln_n) / len(x)
    return GumbelFit(mu, beta, len(x), int(n_blocks), mu + beta * ln_n, math.sqrt(var))


def percentiles(values) -> dict[str, float]:
    """median, p10, p90 (numpy's linear interpolation) of the finite values; NaN when none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {"median": float("nan"), "p10": float("nan"), "p90": float("nan")}
    p10, med, p90 = np.percentile(v, [10, 50, 90])
    return {"median": float(med), "p10": float(p10), "p90": float(p90)}
