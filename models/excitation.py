"""Deterministic base (deck) motions theta(t) with exact first and second derivatives.

Every excitation is a callable ``e(t) -> (theta, theta_dot, theta_ddot)`` in rad, rad/s, rad/s^2,
evaluated analytically so that it is identical on any time grid. A C2-smooth start ramp
``w(s) = 10 s^3 - 15 s^4 + 6 s^5`` (s = t / ramp_time) multiplies the signal: it has zero first and
second derivatives at both ends, so theta'' does not jump (a cosine ramp would leave a jump in theta'').

The ramp functions accept floats (the FMU hot path, plain ``math``) and, as ``smooth_ramp_array``,
numpy arrays (batch evaluation of :class:`rockiso.models.sea_wave.IrregularSea`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .validation import DerivedValueError, check_value, spec, validate_dataclass

# Physically meaningful bounds instead of open ones (a period of 5e-324 s made omega infinite and
# theta NaN): a deck's rocking is slower than 10 Hz and its angle (amplitude, offset) below 90 deg.
MIN_PERIOD = 0.1  # s
MAX_FREQUENCY = 1.0 / MIN_PERIOD  # Hz
MAX_ANGLE = math.pi / 2  # rad
MIN_SWEEP_TIME = 1.0  # s


def smooth_ramp(t: float, ramp_time: float) -> tuple[float, float, float]:
    """C2 quintic ramp from 0 to 1 over [0, ramp_time] and its two derivatives (1, 0, 0 after)."""
    if ramp_time <= 0.0 or t >= ramp_time:
        return 1.0, 0.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    s = t / ramp_time
    w = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
    dw = 30.0 * s * s * (1.0 - s) * (1.0 - s) / ramp_time
    ddw = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (ramp_time * ramp_time)
    return w, dw, ddw


def smooth_ramp_array(t: np.ndarray, ramp_time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`smooth_ramp` on an array of times (same values, element by element)."""
    t = np.asarray(t, dtype=float)
    if ramp_time <= 0.0:
        one = np.ones_like(t)
        return one, np.zeros_like(t), np.zeros_like(t)
    s = np.clip(t / ramp_time, 0.0, 1.0)
    w = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
    dw = 30.0 * s * s * (1.0 - s) * (1.0 - s) / ramp_time
    ddw = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (ramp_time * ramp_time)
    return w, dw, ddw


def ramped(t: float, ramp_time: float, f: float, df: float, ddf: float) -> tuple[float, float, float]:
    """Product rule: the ramp times a signal (f, f', f'') at time t."""
    w, dw, ddw = smooth_ramp(t, ramp_time)
    return w * f, dw * f + w * df, ddw * f + 2.0 * dw * df + w * ddf


@dataclass(frozen=True)
class Harmonic:
    """theta = offset + ramp(t) * amplitude * sin(2 pi t / period + phase)."""

    amplitude: float
    period: float
    phase: float = 0.0
    offset: float = 0.0
    ramp_time: float = 0.0

    def __post_init__(self) -> None:
        check_value("amplitude", self.amplitude, unit="rad")
        check_value("period", self.period, 0.0, None, lo_open=True, unit="s")
        check_value("phase", self.phase, unit="rad")
        check_value("offset", self.offset, unit="rad")
        check_value("ramp_time", self.ramp_time, 0.0, None, unit="s")
        if not math.isfinite(self.amplitude * self.omega * self.omega):
            raise DerivedValueError("theta_ddot", "amplitude and period",
                                    "amplitude (2 pi / period)^2 is not finite",
                                    f"amplitude = {self.amplitude!r} rad, period = {self.period!r} s")

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period

    def __call__(self, t: float) -> tuple[float, float, float]:
        w = self.omega
        a = w * t + self.phase
        s, c = math.sin(a), math.cos(a)
        A = self.amplitude
        th, thd, thdd = ramped(t, self.ramp_time, A * s, A * w * c, -A * w * w * s)
        return self.offset + th, thd, thdd


@dataclass(frozen=True)
class Chirp:
    """Linear chirp: theta = offset + ramp(t) * amplitude * sin(psi(t)).

    psi = 2 pi (f_start t + c t^2 / 2) with c = (f_end - f_start) / sweep_time for 0 <= t <= sweep_time.
    After ``sweep_time`` the signal holds ``f_end``: psi continues linearly with slope 2 pi f_end from
    its value at sweep_time, so theta and theta' stay continuous; theta'' jumps there by
    -amplitude 2 pi c cos(psi(sweep_time)) (the sweep's own psi'' term, small for slow sweeps, e.g.
    0.1 % of amplitude for 1/12 -> 1/3 Hz over 600 s). For t < 0 the chirp is extended the same way with
    f_start (irrelevant with a ramp, which is zero there). A downward sweep (f_end < f_start) is allowed.
    """

    amplitude: float = spec(math.radians(10.0), "rad", "chirp/harmonic amplitude (paper: 3-15 deg)",
                            -MAX_ANGLE, MAX_ANGLE)
    f_start: float = spec(1.0 / 12.0, "Hz", "chirp start frequency (paper: 12 s rocking period)",
                          0.0, MAX_FREQUENCY, lo_open=True)
    f_end: float = spec(1.0 / 3.0, "Hz", "chirp end frequency (paper: 3 s rocking period)",
                        0.0, MAX_FREQUENCY, lo_open=True)
    sweep_time: float = spec(600.0, "s", "duration of the linear sweep f_start -> f_end",
                             MIN_SWEEP_TIME, None)
    offset: float = spec(0.0, "rad", "constant added to theta (not ramped)", -MAX_ANGLE, MAX_ANGLE)
    ramp_time: float = spec(10.0, "s", "C2 start ramp duration, 0 = none", 0.0, None)

    def __post_init__(self) -> None:
        validate_dataclass(self)

    @property
    def sweep_rate(self) -> float:
        """c = (f_end - f_start) / sweep_time in Hz/s."""
        return (self.f_end - self.f_start) / self.sweep_time

    def phase_and_rates(self, t: float) -> tuple[float, float, float]:
        """(psi, psi', psi'') in rad, rad/s, rad/s^2 at time t."""
        two_pi = 2.0 * math.pi
        T = self.sweep_time
        if t < 0.0:
            return two_pi * self.f_start * t, two_pi * self.f_start, 0.0
        c = self.sweep_rate
        if t <= T:
            return two_pi * (self.f_start * t + 0.5 * c * t * t), two_pi * (self.f_start + c * t), two_pi * c
        psi_T = two_pi * (self.f_start * T + 0.5 * c * T * T)
        return psi_T + two_pi * self.f_end * (t - T), two_pi * self.f_end, 0.0

    def __call__(self, t: float) -> tuple[float, float, float]:
        psi, dpsi, ddpsi = self.phase_and_rates(t)
        s, c = math.sin(psi), math.cos(psi)
        A = self.amplitude
        th, thd, thdd = ramped(t, self.ramp_time, A * s, A * dpsi * c, A * (ddpsi * c - dpsi * dpsi * s))
        return self.offset + th, thd, thdd
