"""What a recorded run says about its transfer function theta -> phi, and where it says nothing.

Two estimators, one for each kind of base motion (``rockiso linear`` picks by the recorded theta):

* a **tone** (a harmonic base motion: one sinusoid explains at least :data:`TONE_FRACTION` of theta's
  variance over the steady state) has one frequency and one answer: the complex first-harmonic ratio
  phi_1/theta_1 by least squares at that frequency over the whole periods that end the run
  (:func:`tone_response`). No band is claimed from it: the neighbouring Welch bins of a tone hold
  only its leakage;
* a **broadband** motion (an irregular sea, a chirp) gets Welch's H1 estimate
  H = S_theta,phi/S_theta,theta with the magnitude-squared coherence (:func:`transfer_estimate`,
  settings in :class:`WelchSettings`, written into every result). A bin is *valid* where theta has
  power (above ``power_threshold`` of its peak density), the coherence reaches
  ``coherence_threshold``, and the bin lies outside the window's main lobe about 0 Hz. Bands are runs
  of adjacent valid bins (:func:`bands`): an invalid bin ends a band, so no band is claimed across a
  stretch the data cannot tell.

With ``n_d`` averaged segments the coherence of two unrelated signals is about 1/n_d, and it exceeds
a threshold x with probability (1 - x)^(n_d - 1) (Bendat and Piersol, Random Data, section 9.2.3;
for independent segments): with the default 0.9 and five segments, 1e-4 a bin.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize, signal

__all__ = ["WelchSettings", "TransferEstimate", "transfer_estimate", "bands", "TONE_FRACTION",
           "tone_frequency", "tone_response", "whole_periods", "steady"]

#: the share of theta's variance (about its mean) one sinusoid must explain for a run to be a tone
TONE_FRACTION = 0.99


def steady(t: np.ndarray) -> np.ndarray:
    """The second half of the run (as Results.summary's steady state), as a mask."""
    t = np.asarray(t, dtype=float)
    return t >= t[0] + 0.5 * (t[-1] - t[0])


@dataclass(frozen=True)
class WelchSettings:
    """How the broadband transfer estimate is made and which of its bins count."""

    #: scipy.signal's window of every segment (Hann: sidelobes fall off as 1/f^3)
    window: str = "hann"
    #: the segments overlap by this fraction of their length
    overlap: float = 0.5
    #: a segment is the largest power of two of samples within 1/segments of the steady state (three:
    #: five half-overlapping averages, and a resolution of 3/(steady time))
    segments: int = 3
    #: the fewest samples in a segment
    min_segment: int = 64
    #: the least magnitude-squared coherence of a bin that counts
    coherence_threshold: float = 0.9
    #: the least power density of theta in a bin that counts, relative to its peak
    power_threshold: float = 1e-3
    #: bins below this index are left out: the Hann window's main lobe is two bins wide each side, so
    #: they hold the segments' mean and drift (a slowly drifting platform), not the transfer
    lowest_bin: int = 2

    def __post_init__(self) -> None:
        if not 0.0 <= self.overlap < 1.0:
            raise ValueError(f"overlap = {self.overlap!r}: valid is 0 <= overlap < 1")
        if not (isinstance(self.segments, int) and self.segments >= 1):
            raise ValueError(f"segments = {self.segments!r}: valid is a whole number >= 1")
        if not 0.0 < self.coherence_threshold <= 1.0:
            raise ValueError(f"coherence_threshold = {self.coherence_threshold!r}: valid is 0 < x <= 1")
        if not 0.0 <= self.power_threshold < 1.0:
            raise ValueError(f"power_threshold = {self.power_threshold!r}: valid is 0 <= x < 1")


@dataclass
class TransferEstimate:
    """Welch's H1 estimate of y/x with its coherence and the bins that count (``valid``)."""

    f: np.ndarray  # Hz
    H: np.ndarray  # complex, NaN where x has no power
    coherence: np.ndarray
    Pxx: np.ndarray
    valid: np.ndarray
    nperseg: int
    noverlap: int
    fs: float
    settings: WelchSettings
    samples: int = 0  # of the steady state

    @property
    def averages(self) -> int:
        """The segments averaged (scipy's count: the last partial segment is dropped)."""
        return 1 + max(0, (self.samples - self.nperseg) // (self.nperseg - self.noverlap))

    @property
    def resolution_hz(self) -> float:
        return self.fs / self.nperseg

    def valid_bands(self) -> list[list[float]]:
        """The runs of adjacent valid bins [f_lo, f_hi] [Hz]."""
        return bands(self.f, self.valid, self.valid)

    def describe(self) -> dict:
        """The settings and what they gave, for the JSON."""
        s = self.settings
        return {"estimator": "Welch H1 = S_theta,phi / S_theta,theta", **asdict(s),
                "detrend": "constant (each segment's mean)", "nperseg": self.nperseg,
                "noverlap": self.noverlap, "averages": self.averages, "sample_rate_hz": self.fs,
                "resolution_hz": self.resolution_hz, "lowest_frequency_hz": s.lowest_bin * self.resolution_hz,
                "valid_bands_hz": self.valid_bands()}

    def sentence(self) -> str:
        s = self.settings
        return (f"Welch H1 estimate ({s.window} window, {self.nperseg} samples = "
                f"{self.nperseg / self.fs:.4g} s a segment, {100 * s.overlap:.0f} % overlap, "
                f"{self.averages} averages, resolution {self.resolution_hz:.3g} Hz); a bin counts where "
                f"the coherence is >= {s.coherence_threshold:g}, theta's power density is >= "
                f"{s.power_threshold:g} of its peak and f >= {s.lowest_bin * self.resolution_hz:.3g} Hz "
                f"({s.lowest_bin} bins: the window's main lobe about 0 Hz)")


def transfer_estimate(t, x, y, settings: WelchSettings | None = None) -> TransferEstimate:
    """Welch's H1 estimate y/x over the steady state (the second half of t) [Hz]."""
    s = settings or WelchSettings()
    t = np.asarray(t, dtype=float)
    ss = steady(t)
    x, y = np.asarray(x, dtype=float)[ss], np.asarray(y, dtype=float)[ss]
    dt = float(np.mean(np.diff(t[ss])))
    fs = 1.0 / dt
    n = x.size
    nperseg = int(min(n, max(s.min_segment, 2 ** int(math.floor(math.log2(max(n / s.segments, 2)))))))
    noverlap = int(round(s.overlap * nperseg))
    kw = dict(fs=fs, window=s.window, nperseg=nperseg, noverlap=noverlap, detrend="constant")
    f, Pxx = signal.welch(x, **kw)
    _, Pxy = signal.csd(x, y, **kw)
    _, coh = signal.coherence(x, y, **kw)
    with np.errstate(invalid="ignore", divide="ignore"):
        H = Pxy / Pxx  # scipy's csd(x, y) averages conj(X) Y: H1 = S_xy/S_xx = Y/X
    H = np.where(Pxx > 0, H, np.nan)
    valid = ((np.arange(f.size) >= s.lowest_bin) & (Pxx > s.power_threshold * Pxx.max())
             & (coh >= s.coherence_threshold) & np.isfinite(H))
    return TransferEstimate(f, H, coh, Pxx, valid, nperseg, noverlap, fs, s, samples=n)


def bands(f: np.ndarray, inside: np.ndarray, valid: np.ndarray) -> list[list[float]]:
    """Runs of adjacent bins where both ``inside`` and ``valid`` hold, as [f_lo, f_hi] [Hz]: a bin
    that is not valid ends a run like one that is not inside, so no run spans a gap."""
    ok = np.asarray(inside, dtype=bool) & np.asarray(valid, dtype=bool)
    out: list[list[float]] = []
    start = None
    for i, good in enumerate(ok):
        if good and start is None:
            start = i
        elif not good and start is not None:
            out.append([float(f[start]), float(f[i - 1])])
            start = None
    if start is not None:
        out.append([float(f[start]), float(f[len(ok) - 1])])
    return out


# ------------------------------------------------------------------------------------------ tones

def _sine_fit(t: np.ndarray, x: np.ndarray, f: float) -> tuple[complex, float, float]:
    """Least squares x ~ m + Re(X e^{i 2 pi f t}): (X, m, residual sum of squares)."""
    w = 2.0 * math.pi * f
    A = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    r = x - A @ coef
    return complex(coef[0], -coef[1]), float(coef[2]), float(r @ r)


def tone_frequency(t, x, fraction: float = TONE_FRACTION) -> tuple[float, float] | None:
    """(f [Hz], explained share) of the one sinusoid that explains at least ``fraction`` of x's
    variance over the steady state, or None (no tone: a sea, a chirp, a signal at rest). The
    frequency is the periodogram's peak (zero-padded eight times), refined by least squares."""
    t = np.asarray(t, dtype=float)
    ss = steady(t)
    tt, xx = t[ss], np.asarray(x, dtype=float)[ss]
    xx = xx - xx.mean()
    var = float(xx @ xx)
    if xx.size < 8 or var <= 0.0:
        return None
    dt = float(np.mean(np.diff(tt)))
    nfft = 8 * int(2 ** math.ceil(math.log2(xx.size)))
    spec = np.abs(np.fft.rfft(xx * np.hanning(xx.size), nfft))
    k = int(np.argmax(spec[1:])) + 1
    f0, df = k / (nfft * dt), 1.0 / (nfft * dt)
    res = optimize.minimize_scalar(lambda f: _sine_fit(tt, xx, f)[2], bounds=(max(f0 - 2 * df, df), f0 + 2 * df),
                                   method="bounded", options={"xatol": 1e-9 * f0})
    f = float(res.x)
    share = 1.0 - _sine_fit(tt, xx, f)[2] / var
    return (f, share) if share >= fraction else None


def whole_periods(t, f: float) -> int:
    """The whole periods of 1/f [Hz] that end the run within its steady half (a window may begin up to
    one sample before the half: on a grid the half falls between two samples)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return 0
    ss = steady(t)
    dt = float(np.median(np.diff(t)))
    return int(math.floor((float(t[-1] - t[ss][0]) + dt) * f + 1e-9))


def tone_response(t, x, y, f: float) -> tuple[complex, int, tuple[float, float]]:
    """(Y_1/X_1, whole periods used, (t_from, t_to)): the complex first-harmonic ratio of y to x at
    the tone f [Hz], by least squares over the :func:`whole_periods` that end the run (0 periods: the
    steady half is shorter than one period, and the ratio is NaN)."""
    t = np.asarray(t, dtype=float)
    periods = whole_periods(t, f)
    if periods < 1:
        return complex(math.nan, math.nan), 0, (float(t[-1]), float(t[-1]))
    t_from = float(t[-1]) - periods / f
    m = t >= t_from - 1e-9 * max(1.0, abs(t_from))
    X, _, _ = _sine_fit(t[m], np.asarray(x, dtype=float)[m], f)
    Y, _, _ = _sine_fit(t[m], np.asarray(y, dtype=float)[m], f)
    return (Y / X if X != 0 else complex(math.nan, math.nan)), periods, (t_from, float(t[-1]))
