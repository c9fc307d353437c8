"""How long a run ``rockiso linear`` compares must be, known before the run where the base motion
comes from a SeaWave, and counted after it otherwise.

The comparison is made over the steady half of the run (the second half, as ``rockiso run``'s
summary). What it needs there depends on the base motion:

* a **tone** (SeaWave's harmonic, or any theta one sinusoid explains): :data:`MIN_TONE_PERIODS`
  whole periods, over which the first harmonics are taken (a whole number of periods makes the
  other harmonics and the mean orthogonal to it);
* a **broadband** motion (a chirp, an irregular sea): :data:`MIN_STEADY_PERIODS` periods (upward
  crossings of theta's mean), since Welch's estimate averages segments of a third of the steady
  state, each of which must span a period of the motion.

A run too short is refused with the shortest stop time that works: exact for a tone and a chirp
(whose cycles over the steady half follow from their parameters), and for an irregular sea the
least its highest component frequency allows (before the run) or the crossing rate the run had
(after it). The message names ``--stop-time`` only when the user gave one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import RockisoError
from .linear_spectra import steady, whole_periods
from ..models.excitation import Chirp
from ..models.sea_wave import CHIRP, HARMONIC, SeaWaveParameters

__all__ = ["MIN_STEADY_PERIODS", "MIN_TONE_PERIODS", "BaseMotion", "base_motion", "most_steady_periods",
           "check_run_length", "check_steady_periods"]

#: the fewest periods of a broadband base motion in the steady half of the run
MIN_STEADY_PERIODS = 8
#: the fewest whole periods of a tone in the steady half of the run
MIN_TONE_PERIODS = 4


@dataclass(frozen=True)
class BaseMotion:
    """A SeaWave's base motion as far as the run length goes."""

    kind: str  # "tone", "chirp" or "sea"
    why: str  # in words, for messages
    period: float = math.nan  # s, a tone's
    chirp: object = None  # rockiso.models.excitation.Chirp
    omega_max: float = math.nan  # rad/s, the sea's highest component frequency

    def most_periods(self, start: float, stop: float, step: float = 0.0) -> int:
        """The most periods (upward crossings of the mean; whole periods for a tone, whose window may
        begin a ``step`` before the half, as :func:`~.linear_spectra.whole_periods` counts them) the
        steady half of a run from ``start`` to ``stop`` can hold."""
        mid, half = 0.5 * (start + stop), 0.5 * (stop - start)
        if self.kind == "tone":
            return int(math.floor((half + step) / self.period + 1e-9))
        if self.kind == "chirp":
            return int(math.floor(self._chirp_cycles(mid, stop))) + 1
        return int(math.floor(half * self.omega_max / (2.0 * math.pi))) + 1

    def _chirp_cycles(self, t0: float, t1: float) -> float:
        return abs(self.chirp.phase_and_rates(t1)[0] - self.chirp.phase_and_rates(t0)[0]) / (2.0 * math.pi)

    @property
    def needed(self) -> int:
        return MIN_TONE_PERIODS if self.kind == "tone" else MIN_STEADY_PERIODS

    def shortest_stop_time(self, start: float, stop: float) -> tuple[float, bool]:
        """(the shortest stop time [s] that gives the steady half ``needed`` periods, exact?): a
        tone's whole periods and a chirp's cycles (one more than needed, so that a crossing the
        window's ends cut is not missed) are exact; an irregular sea's is the least its highest
        frequency allows (a necessary length, not a sufficient one)."""
        n = self.needed
        if self.kind == "tone":
            return start + 2.0 * n * self.period, True
        if self.kind == "chirp":
            c = self.chirp
            f_low = min(c.f_start, c.f_end)
            hi = start + 2.0 * (n + 1) / f_low  # the slowest frequency alone gives n + 1 cycles
            grid = np.linspace(max(stop, start), hi, 2001)
            ok = [s for s in grid if self._chirp_cycles(0.5 * (start + s), s) >= n + 1]
            return (float(ok[0]) if ok else hi), True
        return start + 2.0 * (n - 1) * 2.0 * math.pi / self.omega_max, False


def base_motion(bound, source: str) -> BaseMotion | None:
    """The base motion of output ``source`` (``component.output``) of ``bound`` if a SeaWave gives it,
    else None (then only the count after the run applies)."""
    name = source.split(".", 1)[0]
    comp = next((c for c in bound.components if c.name == name), None)
    if comp is None or comp.md.coSimulation.modelIdentifier != "SeaWave":
        return None
    given = {n: p.value for n, p in comp.component.parameters.items()}
    defaults = SeaWaveParameters()

    def value(n):
        return float(given.get(n, getattr(defaults, n)))

    mode = int(value("mode"))
    if mode == HARMONIC:
        return BaseMotion("tone", f"a harmonic of period {value('period'):g} s", period=value("period"))
    if mode == CHIRP:
        chirp = Chirp(f_start=value("f_start"), f_end=value("f_end"), sweep_time=value("sweep_time"))
        return BaseMotion("chirp", f"a chirp of {chirp.f_start:g} to {chirp.f_end:g} Hz over "
                          f"{chirp.sweep_time:g} s", chirp=chirp)
    return BaseMotion("sea", f"an irregular sea of components up to omega_max = {value('omega_max'):g} rad/s",
                      omega_max=value("omega_max"))


def most_steady_periods(bound, source: str) -> tuple[int, str] | None:
    """(the most periods the steady half of ``bound``'s run can hold, what bounds them) for a SeaWave
    source, known before the run (a signal of no frequency above f_max crosses its mean upwards at
    most f_max L + 1 times in a time L); None for another source."""
    motion = base_motion(bound, source)
    if motion is None:
        return None
    scn = bound.scenario
    return motion.most_periods(scn.start_time, scn.stop_time, scn.step_size), motion.why


def _subject(stop_time_given: bool, scenario: str, start: float, stop: float) -> str:
    span = stop - start
    if stop_time_given:
        return f"--stop-time {stop:g}: the steady half of the run ({0.5 * span:g} s of {span:g} s)"
    return (f"{scenario}: its stop time leaves the run a steady half of {0.5 * span:g} s (of {span:g} s), "
            f"which")


def check_run_length(bound, source: str, theta_name: str = "theta", stop_time_given: bool = True) -> None:
    """Refuse, before the run, a run whose steady half cannot hold the periods its base motion needs
    (see the module docstring), with the shortest stop time that works."""
    motion = base_motion(bound, source)
    if motion is None:
        return
    scn = bound.scenario
    start, stop = scn.start_time, scn.stop_time
    most = motion.most_periods(start, stop, scn.step_size)
    if most >= motion.needed:
        return
    shortest, exact = motion.shortest_stop_time(start, stop)
    what = "whole periods" if motion.kind == "tone" else "periods"
    raise RockisoError(
        f"{_subject(stop_time_given, scn.name or str(scn.ssd_path), start, stop)} holds at most "
        f"{most} {what[:-1] if most == 1 else what} of {theta_name} ({motion.why}); comparing with the linear models "
        f"needs at least {motion.needed}: the shortest stop time that works is "
        + (f"{_round_up(shortest, scn.step_size):g} s" if exact else
           f"at least {_round_up(shortest, scn.step_size):g} s (the sea's crossings of its mean are "
           f"counted after the run)"))


def _round_up(t: float, step: float) -> float:
    """t rounded up to a whole number of the scenario's steps (a stop time its grid holds)."""
    if step and step > 0:
        t = math.ceil(t / step - 1e-9) * step
    return float(f"{t:.10g}")


def check_steady_periods(t, theta, theta_name: str = "theta", tone_hz: float | None = None,
                         stop_time_given: bool = True, scenario: str = "") -> int:
    """The periods of theta in the steady half of the recorded run (whole periods of ``tone_hz`` for a
    tone, upward crossings of theta's mean otherwise); RockisoError, with the stop time that would
    do, below what the comparison needs."""
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    start, stop = (float(t[0]), float(t[-1])) if t.size else (0.0, 0.0)
    ss = steady(t) if t.size else np.zeros(0, dtype=bool)
    span_ss = float(t[ss][-1] - t[ss][0]) if ss.any() else 0.0
    if tone_hz is not None:
        n = whole_periods(t, tone_hz)
        need = MIN_TONE_PERIODS
        shortest = start + 2.0 * need / tone_hz
        what = "whole periods"
        how = f"a tone of {tone_hz:.4g} Hz"
    else:
        x = theta[ss] - float(np.mean(theta[ss])) if ss.any() else np.zeros(0)
        n = int(np.count_nonzero((x[:-1] < 0) & (x[1:] >= 0)))
        need = MIN_STEADY_PERIODS
        rate = n / span_ss if span_ss > 0 else 0.0
        shortest = start + 2.0 * (need + 1) / rate if rate > 0 else math.inf
        what = "periods"
        how = "upward crossings of its mean"
    if n >= need:
        return n
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    tail = (f"the shortest stop time that works is {_round_up(shortest, step):g} s" if tone_hz is not None else
            f"at this run's rate of crossings the shortest stop time that works is about "
            f"{_round_up(shortest, step):g} s" if math.isfinite(shortest) else
            "theta does not cross its mean: no stop time will do")
    raise RockisoError(
        f"{_subject(stop_time_given, scenario or 'the scenario', start, stop)} holds {n} "
        f"{what[:-1] if n == 1 else what} of {theta_name} ({how}); comparing with the linear models needs at "
        f"least {need}: {tail}")
