"""Fixed-step integrators for the second-order models phi'' = a(phi, phi', theta, theta', theta'').

Hand-written rather than scipy because the FMU advances by one communication step at a time with a
base motion known only through an extrapolation, and must do so in plain floats with no allocation
(a scipy solver call per step costs ~100x more).
"""
from __future__ import annotations

from typing import Callable


def rk4_step(acc: Callable, base: Callable, t: float, phi: float, phi_dot: float,
             h: float) -> tuple[float, float]:
    """One classical Runge-Kutta step (order 4) from t to t + h.

    ``acc(phi, phi_dot, theta, theta_dot, theta_ddot)`` is the model's acceleration and
    ``base(t) -> (theta, theta_dot, theta_ddot)`` the base motion (evaluated at t, t+h/2, t+h).
    """
    h2 = 0.5 * h
    b0 = base(t)
    bm = base(t + h2)
    b1 = base(t + h)
    k1v = phi_dot
    k1a = acc(phi, phi_dot, *b0)
    k2v = phi_dot + h2 * k1a
    k2a = acc(phi + h2 * k1v, k2v, *bm)
    k3v = phi_dot + h2 * k2a
    k3a = acc(phi + h2 * k2v, k3v, *bm)
    k4v = phi_dot + h * k3a
    k4a = acc(phi + h * k3v, k4v, *b1)
    h6 = h / 6.0
    return (phi + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
            phi_dot + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a))


def integrate_fixed(acc: Callable, base: Callable, t_end: float, h: float, phi0: float = 0.0,
                    phi_dot0: float = 0.0):
    """RK4 with a fixed step h from 0 to t_end; returns (t, phi, phi_dot) lists at every step.

    Time is n*h from an integer counter, so no rounding drift accumulates."""
    n = int(round(t_end / h))
    ts, phis, rates = [0.0], [phi0], [phi_dot0]
    phi, phi_dot = phi0, phi_dot0
    for i in range(n):
        phi, phi_dot = rk4_step(acc, base, i * h, phi, phi_dot, h)
        ts.append((i + 1) * h)
        phis.append(phi)
        rates.append(phi_dot)
    return ts, phis, rates
