"""Deterministic base (deck) motions theta(t) with exact first and second derivatives.

Every excitation is a callable ``e(t) -> (theta, theta_dot, theta_ddot)`` in rad, rad/s, rad/s^2,
evaluated analytically so that it is identical on any time grid. A C2-smooth start ramp
``w(s) = 10 s^3 - 15 s^4 + 6 s^5`` (s = t / ramp_time) multiplies the signal: it has zero first and
second derivatives at both ends, so theta'' does not jump (a cosine ramp would leave a jump in theta'').
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .validation import check_value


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
