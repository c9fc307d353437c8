"""Stepped-sine frequency sweeps: the protocol, harmonic extraction, jump detection, and a
direct-integration plant (scipy's solve_ivp, no FMU) to run it on.

Protocol (the same for any plant, so that two plants on the same frequencies land on the same
branches and can be compared point by point):

* the base motion is theta = A sin(2 pi f t + phase) with a whole number ``steps_per_period`` of
  equal samples per period; the first frequency starts at rest with a C2 ramp over
  ``ramp_periods`` periods (:class:`~.excitation.Harmonic`);
* each frequency is held for whole periods until it has *settled*: the first harmonic of phi over the
  last ``measure_periods`` periods differs by at most ``tolerance`` (relative) from that over each of
  the ``settle_windows - 1`` windows of ``measure_periods`` before it (:meth:`SweepProtocol.criterion`).
  That window is the measurement (held at least ``min_periods``, at most ``max_periods``; a frequency
  that never settles is flagged and measured over its last window, and the jump detection leaves it
  out). Three windows rather than two: a decaying transient beating against the drive can make two
  windows agree by chance at one beat; measured on the isolator's sweeps (direct integration, 15 deg,
  both models), two windows agreeing to 1e-3 left errors of up to 2.7e-3 against the value after 300
  periods, three windows 1.1e-3. A free oscillation that never decays (an undamped neutral platform)
  keeps the windows apart, and such a point stays flagged: it has no steady state to measure. (One
  that decays slowly leaves in every window a bias of about its amplitude over W |f_n - f|/f, which
  consecutive windows share while it lasts: the test bounds the change, not that bias);
* every frequency starts at a peak of theta (phase pi/2) and lasts whole periods, so the next one
  starts at a peak too: theta and theta' are continuous through each frequency change (only theta''
  jumps, by A (w_new^2 - w_old^2)), and the plant's state carries on.

A *plant* has two methods: ``start(excitation, t0, step)`` begins a new frequency at time t0 [s] with
the sampling step [s], and ``run(n)`` advances n samples and returns (theta, phi) [rad] at
t0 + (i + 1) step, i counting on from the previous call. :class:`DirectPlant` integrates a model of
:mod:`.qzs_dynamics` with solve_ivp; ``rockiso.analysis.frf`` drives the FMUs the same way.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
from scipy.integrate import odeint, solve_ivp

from .excitation import Harmonic
from .qzs_dynamics import make_rhs
from .validation import ParameterError, check_value, spec, validate_dataclass

__all__ = ["SweepProtocol", "SteppedSine", "Plant", "DirectPlant", "first_harmonic",
           "peak_phase", "stepped_sine", "find_jumps"]


@dataclass(frozen=True)
class SweepProtocol:
    """How long each frequency of a stepped-sine sweep is held and measured."""

    steps_per_period: int = spec(100, "1", "samples per period of the base motion", 8, 100000,
                                 kind="integer")
    ramp_periods: int = spec(5, "1", "C2 start ramp at the first frequency, periods", 0, 1000,
                             kind="integer")
    min_periods: int = spec(0, "1", "periods held at least (the test needs 2 measure_periods anyway)",
                            0, 100000, kind="integer")
    max_periods: int = spec(300, "1", "periods held at most before a frequency is given up as "
                            "not settled (and measured over its last measure_periods)", 1, 1000000,
                            kind="integer")
    tolerance: float = spec(1e-3, "1", "largest relative difference between the first harmonic of "
                            "phi over the last measure_periods window and each of the settle_windows - 1 "
                            "windows before it (1e-3: 0.009 dB)", 0.0, 1.0, lo_open=True)
    measure_periods: int = spec(10, "1", "whole periods of a measurement window", 1, 100000,
                                kind="integer")
    settle_windows: int = spec(3, "1", "consecutive measure_periods windows that must agree within "
                               "tolerance", 2, 100, kind="integer")

    def __post_init__(self) -> None:
        validate_dataclass(self)
        if self.max_periods < self.least_periods:
            raise ParameterError("max_periods", self.max_periods,
                                 f"max_periods >= {self.least_periods} (min_periods and "
                                 f"{self.settle_windows} measure_periods windows)")

    @property
    def least_periods(self) -> int:
        """The fewest periods a frequency is held (the settling test needs its windows)."""
        return max(self.min_periods, self.settle_windows * self.measure_periods)

    def criterion(self) -> str:
        """The settling criterion in words."""
        W, k = self.measure_periods, self.settle_windows
        return (f"a frequency has settled when the first harmonic of phi over its last {W} periods is within "
                f"{self.tolerance:g} (relative) of that over each of the {k - 1} windows of {W} periods "
                f"before it; held {self.least_periods} to {self.max_periods} periods, a point that does "
                f"not settle is flagged and left out of the jump detection")


class Plant(Protocol):
    def start(self, excitation: Harmonic, t0: float, step: float) -> None: ...

    def run(self, n: int) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class SteppedSine:
    """One sweep, in the order it was run. ``response`` is the complex first-harmonic ratio
    phi_1/theta_1; ``periods`` counts every period held at the frequency (ramp included)."""

    frequency_hz: np.ndarray
    response: np.ndarray
    settled: np.ndarray
    periods: np.ndarray
    phi_mean: np.ndarray  # rad, mean of phi over the measured periods (drift of a neutral platform)
    info: dict = field(default_factory=dict)

    @property
    def transmissibility(self) -> np.ndarray:
        return np.abs(self.response)

    @property
    def phase_deg(self) -> np.ndarray:
        return np.degrees(np.angle(self.response))

    def sorted(self) -> "SteppedSine":
        """The same points in ascending frequency."""
        o = np.argsort(self.frequency_hz, kind="stable")
        return SteppedSine(self.frequency_hz[o], self.response[o], self.settled[o], self.periods[o],
                           self.phi_mean[o], dict(self.info))


def first_harmonic(x: np.ndarray, steps_per_period: int) -> complex:
    """Complex amplitude X of the fundamental, x ~ Re(X e^{i 2 pi n/N}) + ..., over the whole periods
    of x (len(x) a multiple of N = steps_per_period; sample n = 1..len(x)). Exact projection: whole
    periods of equally spaced samples make the other harmonics orthogonal to it."""
    x = np.asarray(x, dtype=float)
    N = steps_per_period
    if x.size == 0 or x.size % N:
        raise ValueError(f"first_harmonic needs whole periods: {x.size} samples, {N} per period")
    n = np.arange(1, x.size + 1)
    return complex(2.0 * np.mean(x * np.exp(-2j * math.pi * n / N)))


def peak_phase(period: float, t: float) -> float:
    """The phase [rad] that puts a peak of A sin(2 pi t'/period + phase) at t' = t, in [-3pi/2, pi/2)."""
    return 0.5 * math.pi - 2.0 * math.pi * math.fmod(t / period, 1.0)


def stepped_sine(plant: Plant, frequencies_hz, amplitude: float, protocol: SweepProtocol | None = None,
                 progress: Callable[[int, float, int, bool], None] | None = None,
                 check: Callable[[], None] | None = None) -> SteppedSine:
    """Run the sweep over ``frequencies_hz`` in the given order (ascending: an up sweep).

    ``amplitude`` [rad] of theta. ``progress(index, f_hz, periods, settled)`` after each frequency;
    ``check()`` once per period (raise from it to stop)."""
    proto = protocol or SweepProtocol()
    check_value("amplitude", amplitude, 0.0, None, lo_open=True, unit="rad")
    freqs = np.asarray(frequencies_hz, dtype=float)
    if freqs.ndim != 1 or freqs.size == 0:
        raise ParameterError("frequencies_hz", frequencies_hz, "a non-empty list of frequencies")
    for f in freqs:
        check_value("frequency", float(f), 0.0, None, lo_open=True, unit="Hz")
    N = proto.steps_per_period
    t = 0.0
    resp, settled, periods, means = [], [], [], []
    for k, f in enumerate(freqs):
        T = 1.0 / float(f)
        step = T / N
        if k == 0:
            ex = Harmonic(amplitude, T, phase=0.5 * math.pi, ramp_time=proto.ramp_periods * T)
        else:
            ex = Harmonic(amplitude, T, phase=peak_phase(T, t))
        plant.start(ex, t, step)
        n_steps = 0
        if k == 0 and proto.ramp_periods:
            plant.run(proto.ramp_periods * N)
            n_steps += proto.ramp_periods * N
        W = proto.measure_periods
        ph_tail: list[float] = []  # mean of phi in the last W periods
        P: list[complex] = []  # first harmonic of phi, period by period
        Q: list[complex] = []  # and of theta
        ok = False
        scale = 1e-9 * amplitude  # below this a harmonic counts as zero (a platform at rest)
        for j in range(1, proto.max_periods + 1):
            if check is not None:
                check()
            th, ph = plant.run(N)
            n_steps += N
            ph_tail.append(float(ph.mean()))
            del ph_tail[:-W]
            P.append(first_harmonic(ph, N))
            Q.append(first_harmonic(th, N))
            if j >= proto.least_periods:
                a = np.mean(P[-W:])
                limit = proto.tolerance * max(abs(a), scale)
                if all(abs(a - np.mean(P[-(q + 1) * W:-q * W])) <= limit
                       for q in range(1, proto.settle_windows)):
                    ok = True
                    break
        W = min(W, len(P))
        phi_1, theta_1 = complex(np.mean(P[-W:])), complex(np.mean(Q[-W:]))
        resp.append(phi_1 / theta_1)
        settled.append(ok)
        periods.append(n_steps // N)
        means.append(float(np.mean(ph_tail)))
        t = t + n_steps * step
        if progress is not None:
            progress(k, float(f), n_steps // N, ok)
    return SteppedSine(freqs, np.array(resp), np.array(settled), np.array(periods), np.array(means),
                       {"amplitude": amplitude, "protocol": proto})


def find_jumps(frequency_hz, up_response, down_response, tolerance: float = 0.05, settled=None):
    """Where an up and a down sweep over the same ascending frequencies part.

    The two sweeps *part* at a frequency where their complex responses differ by more than
    ``tolerance`` relative to the larger, both having settled there (``settled``: a boolean mask,
    default all; a point that did not settle may differ for want of a steady state, and it takes no
    part: neither as a parted point nor as the point a jump lands on). Returns
    ``(up_sweep_jump_hz, down_sweep_jump_hz, parted)``: the first settled frequency above the parted
    band where the sweeps agree again (the up sweep has jumped back onto the down sweep's branch),
    and the last settled one below it (where the down sweep has jumped onto the up sweep's); None
    where there is no such frequency in the grid (that sweep never jumps within it) or when the
    sweeps never part. The fold itself lies between the returned frequency and its neighbour in the
    band.
    """
    f = np.asarray(frequency_hz, dtype=float)
    u, d = np.asarray(up_response), np.asarray(down_response)
    ok = np.ones(f.size, dtype=bool) if settled is None else np.asarray(settled, dtype=bool)
    big = np.maximum(np.abs(u), np.abs(d))
    with np.errstate(invalid="ignore"):
        apart = np.abs(u - d) > tolerance * np.where(big > 0, big, 1.0)
    parted = apart & ok
    idx = np.flatnonzero(parted)
    if idx.size == 0:
        return None, None, parted
    hi, lo = idx[-1], idx[0]
    above = [i for i in range(hi + 1, f.size) if ok[i] and not apart[i]]
    below = [i for i in range(lo - 1, -1, -1) if ok[i] and not apart[i]]
    up_jump = float(f[above[0]]) if above else None
    down_jump = float(f[below[0]]) if below else None
    return up_jump, down_jump, parted


class DirectPlant:
    """A model of :mod:`.qzs_dynamics` (``acceleration(phi, phi', theta, theta', theta'')``)
    integrated directly, no FMU: scipy's ``odeint`` (LSODA, adaptive, its steps in compiled code; 4-5
    times faster here than solve_ivp's Python stepping, which ``method`` = "DOP853" etc. selects),
    restarted at every frequency change so that the jump in theta'' there is exact; the state
    (phi, phi') carries on."""

    def __init__(self, model, phi0: float = 0.0, phi_dot0: float = 0.0, rtol: float = 1e-10,
                 atol: float = 1e-12, method: str = "odeint"):
        self.model = model
        self.y = np.array([phi0, phi_dot0], dtype=float)
        self.rtol, self.atol, self.method = rtol, atol, method
        self.excitation: Harmonic | None = None
        self.t0 = self.step = 0.0
        self.i = 0

    def start(self, excitation: Harmonic, t0: float, step: float) -> None:
        self.excitation, self.t0, self.step, self.i = excitation, t0, step, 0

    def run(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if self.excitation is None:
            raise RuntimeError("DirectPlant.run before start")
        ts = self.t0 + (self.i + np.arange(0, n + 1)) * self.step  # ts[0]: the current state
        rhs = make_rhs(self.model, self.excitation)
        if self.method == "odeint":
            y, info = odeint(rhs, self.y, ts, rtol=self.rtol, atol=self.atol, tfirst=True,
                             full_output=True)
            if info["message"] != "Integration successful.":
                raise RuntimeError(f"odeint failed at t = {ts[0]:g} s: {info['message']}")
            phi, self.y = y[1:, 0], y[-1].copy()
        else:
            sol = solve_ivp(rhs, (float(ts[0]), float(ts[-1])), self.y, method=self.method,
                            t_eval=ts[1:], rtol=self.rtol, atol=self.atol)
            if not sol.success:
                raise RuntimeError(f"solve_ivp failed at t = {ts[0]:g} s: {sol.message}")
            phi, self.y = sol.y[0], sol.y[:, -1].copy()
        self.i += n
        theta = np.array([self.excitation(t)[0] for t in ts[1:]])
        return theta, phi
