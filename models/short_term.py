"""Short-term statistics of a stationary response (one sea state), physics-free (numpy/scipy).

What offshore practice states of a motion over one sea state (DNV-RP-C205 sec. 3.5.5 and 3.9;
Ochi, *Ocean Waves*, 1998, ch. 3), for a zero-mean Gaussian process x(t) of standard deviation
sigma (m0 = sigma^2, m_n = the n-th moment of its one-sided spectrum):

- **rms**: sqrt(mean x^2) over the window (about zero; ``sigma`` is about the mean);
- **significant amplitude** 2 sigma: half the significant height H_s = 4 sqrt(m0) of a narrow-band
  process (the mean of the highest third of Rayleigh amplitudes is 2.003 sigma; the counted
  figure, the mean of the highest third of the window's half-heights, is kept beside it);
- **zero-up-crossing period** T_z = 2 pi sqrt(m0/m2) (Rice), counted here as the window's length
  over its number of zero-up-crossings (the rate Rice's formula gives for a Gaussian process;
  :func:`zero_upcrossing_period` is the spectral form);
- **most probable maximum** over a duration T: sigma sqrt(2 ln N), N = T/T_z the number of
  zero-up-crossings (cycles) in T (Longuet-Higgins 1952; Cartwright and Longuet-Higgins 1956: the
  mode of the largest of N Rayleigh amplitudes, asymptotically in N for any bandwidth). It is the
  largest one-sided excursion: P(the maximum of x over T stays below it) = 1/e for large N. The
  maximum of |x| has about 2N extremes, so its MPM is sigma sqrt(2 ln 2N) (4 % higher at N = 1350).

:class:`ShortTerm` accumulates these from a signal streamed in chunks (memory independent of the
duration); :func:`pooled` combines the figures of several realisations of one sea state (equal
windows: sigma^2 averaged, T_z as the total window over the total crossings).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

__all__ = ["significant_amplitude", "most_probable_maximum", "zero_upcrossing_period",
           "spectral_moments", "count_upcrossings", "ShortTerm", "ShortTermStats", "pooled",
           "RAYLEIGH_TOP_THIRD"]

#: The mean of the highest third of Rayleigh amplitudes, in sigma: sqrt(2 ln 3) + 3 sqrt(pi/2)
#: erfc(sqrt(ln 3)).
RAYLEIGH_TOP_THIRD = math.sqrt(2.0 * math.log(3.0)) + 3.0 * math.sqrt(math.pi / 2.0) * math.erfc(
    math.sqrt(math.log(3.0)))


def significant_amplitude(sigma: float) -> float:
    """2 sigma: half of H_s = 4 sqrt(m0), the significant amplitude of a narrow-band Gaussian process."""
    return 2.0 * float(sigma)


def most_probable_maximum(sigma: float, n_cycles: float) -> float:
    """sigma sqrt(2 ln N): the most probable largest amplitude of N cycles (zero-up-crossings) of a
    Gaussian process of standard deviation ``sigma``. NaN for N < 1 (no cycle: no maximum to state)."""
    n = float(n_cycles)
    if not (math.isfinite(n) and n >= 1.0) or not math.isfinite(sigma):
        return float("nan")
    return float(sigma) * math.sqrt(2.0 * math.log(n))


def zero_upcrossing_period(m0: float, m2: float) -> float:
    """T_z = 2 pi sqrt(m0/m2) (Rice), from the moments of a one-sided spectrum in omega (rad/s).
    NaN when m2 is not positive."""
    if not (m2 > 0 and m0 >= 0):
        return float("nan")
    return 2.0 * math.pi * math.sqrt(m0 / m2)


def spectral_moments(omega, s, orders=(0, 2)) -> tuple[float, ...]:
    """m_n = integral of omega^n S(omega) d omega (trapezoidal rule on the given points) for each
    n in ``orders``; ``s`` one-sided, in units^2 s/rad."""
    w = np.asarray(omega, dtype=float)
    p = np.asarray(s, dtype=float)
    return tuple(float(trapezoid(w ** n * p, w)) for n in orders)


def count_upcrossings(x, level: float = 0.0) -> int:
    """The number of up-crossings of ``level`` in the samples ``x``: x[i-1] < level <= x[i]."""
    v = np.asarray(x, dtype=float) - level
    return int(np.count_nonzero((v[:-1] < 0.0) & (v[1:] >= 0.0)))


@dataclass(frozen=True)
class ShortTermStats:
    """One signal's short-term figures over one window, and the duration its maximum is stated for."""

    mean: float
    rms: float
    sigma: float             # about the mean
    significant: float       # 2 sigma
    significant_counted: float  # mean of the highest third of the cycles' half-heights
    tz: float                # s: window / zero-up-crossings (NaN without a crossing)
    upcrossings: int
    window: float            # s: the length the moments and crossings were taken over
    duration: float          # s: what the most probable maximum is over
    mpm: float               # sigma sqrt(2 ln(duration / tz))
    max_abs: float           # the largest |x| seen in the window

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


class ShortTerm:
    """Moments, zero-up-crossings and cycle heights of one signal streamed in chunks (``update``), in
    time order; ``result(duration)`` gives the :class:`ShortTermStats`. Crossings are of zero (the
    angles' and accelerations' equilibrium); the mean is reported, so a signal that does not move
    about zero shows it."""

    def __init__(self) -> None:
        self.n = 0
        self.s1 = 0.0
        self.s2 = 0.0
        self.up = 0
        self.peak = 0.0
        self.t_first = None
        self.t_last = None
        self._last = None        # the last sample seen (crossings across chunks)
        self._cycle_hi = -math.inf  # extremes of the cycle under way (since the last up-crossing)
        self._cycle_lo = math.inf
        self._in_cycle = False    # a first up-crossing has been seen
        self._heights: list[np.ndarray] = []  # half-heights of the finished cycles

    @property
    def cycles(self) -> int:
        """The finished zero-up-crossing cycles (between two crossings) seen so far."""
        return int(sum(len(h) for h in self._heights))

    def update(self, t, x) -> None:
        """Add the samples ``x`` at the times ``t`` (later than any added before)."""
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        if not len(x):
            return
        if self.t_first is None:
            self.t_first = float(t[0])
        self.t_last = float(t[-1])
        self.n += len(x)
        self.s1 += float(x.sum())
        self.s2 += float(np.dot(x, x))
        self.peak = max(self.peak, float(np.abs(x).max()))
        prev = np.concatenate(([self._last], x[:-1])) if self._last is not None else None
        if prev is None:
            ups = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0)) + 1
        else:
            ups = np.flatnonzero((prev < 0.0) & (x >= 0.0))
        self.up += len(ups)
        # cycles: the stretch before the first crossing closes the cycle under way
        bounds = np.concatenate(([0], ups, [len(x)]))
        his = np.maximum.reduceat(x, bounds[:-1]) if len(x) else np.array([])
        los = np.minimum.reduceat(x, bounds[:-1]) if len(x) else np.array([])
        # reduceat on equal neighbouring bounds returns the element itself; the empty first stretch
        # (a crossing at index 0) must count as nothing
        if bounds[0] == bounds[1]:
            his[0], los[0] = -math.inf, math.inf
        done = []
        hi, lo = max(self._cycle_hi, his[0]), min(self._cycle_lo, los[0])
        for k in range(1, len(bounds) - 1):  # each crossing closes one cycle and opens the next
            if self._in_cycle:
                done.append(0.5 * (hi - lo))
            self._in_cycle = True
            hi, lo = his[k], los[k]
        self._cycle_hi, self._cycle_lo = hi, lo
        if done:
            self._heights.append(np.asarray(done))
        self._last = float(x[-1])

    def result(self, duration: float | None = None) -> ShortTermStats:
        """The figures; the most probable maximum over ``duration`` s (default: the window)."""
        window = (self.t_last - self.t_first) if self.n > 1 else 0.0
        duration = window if duration is None else float(duration)
        mean = self.s1 / self.n if self.n else float("nan")
        ms = self.s2 / self.n if self.n else float("nan")
        sigma = math.sqrt(max(ms - mean * mean, 0.0)) if self.n else float("nan")
        tz = window / self.up if self.up else float("nan")
        h = np.concatenate(self._heights) if self._heights else np.array([])
        if len(h) >= 3:
            top = np.sort(h)[-max(1, len(h) // 3):]
            sig_c = float(top.mean())
        else:
            sig_c = float("nan")
        return ShortTermStats(mean, math.sqrt(ms) if self.n else float("nan"), sigma,
                              significant_amplitude(sigma), sig_c, tz, self.up, window, duration,
                              most_probable_maximum(sigma, duration / tz) if self.up else float("nan"),
                              self.peak)


def pooled(stats: list[ShortTermStats], duration: float | None = None) -> ShortTermStats:
    """The figures of several realisations of one sea state as one: means and mean squares averaged
    (weighted by window), T_z as the total window over the total crossings, the largest |x|, the
    counted significant amplitude averaged; the most probable maximum over ``duration`` (default:
    the realisations' own)."""
    ok = [s for s in stats if s.window > 0 and math.isfinite(s.rms)]
    if not ok:
        nan = float("nan")
        return ShortTermStats(nan, nan, nan, nan, nan, nan, 0, 0.0, duration or nan, nan, nan)
    w = np.array([s.window for s in ok])
    mean = float(np.dot(w, [s.mean for s in ok]) / w.sum())
    ms = float(np.dot(w, [s.rms ** 2 for s in ok]) / w.sum())
    sigma = math.sqrt(max(ms - mean * mean, 0.0))
    up = int(sum(s.upcrossings for s in ok))
    tz = float(w.sum() / up) if up else float("nan")
    duration = float(np.median([s.duration for s in ok])) if duration is None else float(duration)
    sc = [s.significant_counted for s in ok if math.isfinite(s.significant_counted)]
    return ShortTermStats(mean, math.sqrt(ms), sigma, significant_amplitude(sigma),
                          float(np.mean(sc)) if sc else float("nan"), tz, up, float(w.sum()), duration,
                          most_probable_maximum(sigma, duration / tz) if up else float("nan"),
                          float(max(s.max_abs for s in ok)))
