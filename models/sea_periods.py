"""The periods of a sea state's spectrum: the zero-up-crossing period T_z against the peak period
T_p, physics-free (numpy/scipy).

A scatter diagram states its sea states as (Hs, T_z) or (Hs, T_p); the SeaWave's spectra take T_p.
For a spectrum of a fixed shape T_z/T_p is a constant of the shape alone: T_z = 2 pi sqrt(m0/m2)
of the spectrum at T_p = 1 s (Rice), its moments integrated over all frequencies (not the band a
synthesis keeps). For Pierson-Moskowitz it is (5 pi/4)^(-1/4) = 0.7104 in closed form; for
JONSWAP it grows with the peak enhancement gamma (0.7104 at gamma 1, 0.7774 at 3.3, 0.8053 at 5:
DNV-RP-C205 sec. 3.5.5.4 gives the fit 0.6673 + 0.05037 gamma - 0.006230 gamma^2 + 0.0003341
gamma^3, which tests/test_sea_periods.py holds it to).
"""
from __future__ import annotations

import math
from functools import lru_cache

from .sea_wave import JONSWAP, PIERSON_MOSKOWITZ, wave_spectrum

__all__ = ["tz_over_tp", "tp_from_tz", "tz_from_tp"]


@lru_cache(maxsize=256)
def tz_over_tp(spectrum: int = JONSWAP, gamma: float = 3.3) -> float:
    """T_z/T_p of ``spectrum`` (1 Pierson-Moskowitz, 2 JONSWAP with ``gamma``), its moments over
    0 < omega < infinity (the omega^-5 tail: m2's integrand falls as omega^-3)."""
    from scipy.integrate import quad

    if spectrum == PIERSON_MOSKOWITZ:
        gamma = 1.0
    wp = 2.0 * math.pi  # T_p = 1 s

    def moment(n: int) -> float:
        f = lambda w: w ** n * float(wave_spectrum(w, 1.0, 1.0, spectrum, gamma))  # noqa: E731
        # the peak region, then the tail (substituting nothing: quad handles the infinite interval)
        parts = [quad(f, 0.0, 0.5 * wp, limit=200)[0], quad(f, 0.5 * wp, 3.0 * wp, limit=400, points=[wp])[0],
                 quad(f, 3.0 * wp, math.inf, limit=200)[0]]
        return sum(parts)

    return 2.0 * math.pi * math.sqrt(moment(0) / moment(2))  # T_z / T_p with T_p = 1 s


def tp_from_tz(tz: float, spectrum: int = JONSWAP, gamma: float = 3.3) -> float:
    """The peak period of the sea state whose zero-up-crossing period is ``tz`` (s)."""
    return float(tz) / tz_over_tp(spectrum, float(gamma))


def tz_from_tp(tp: float, spectrum: int = JONSWAP, gamma: float = 3.3) -> float:
    """The zero-up-crossing period of the sea state whose peak period is ``tp`` (s)."""
    return float(tp) * tz_over_tp(spectrum, float(gamma))
