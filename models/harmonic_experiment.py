"""The harmonic experiment of the paper's section 4 as one protocol (docs/derivation.md section 5).

The base rocks as theta = A sin(2 pi t / T), started by a C2-smooth ramp over the first
``RAMP_PERIODS`` periods; the run lasts ``periods`` periods (or ``stop_time``) and the platform's
amplitude is half the peak-to-peak of phi over the last ``MEASURED_PERIODS`` periods (or what is
left after the ramp when the run is shorter), sampled ``SAMPLES_PER_PERIOD`` times a period from
the solver's dense output. The reduction is 1 - |phi| / A.
"""
from __future__ import annotations

from dataclasses import dataclass

from .excitation import MAX_ANGLE, MIN_PERIOD, Harmonic
from .qzs_dynamics import half_peak_to_peak, simulate
from .validation import LimitError, ParameterError

__all__ = ["HarmonicResponse", "harmonic_response", "RAMP_PERIODS", "MEASURED_PERIODS",
           "SAMPLES_PER_PERIOD", "DEFAULT_PERIODS", "MIN_PERIOD", "MAX_PERIOD", "MAX_RUN_PERIODS", "MAX_ANGLE"]

RAMP_PERIODS = 3
MEASURED_PERIODS = 5
SAMPLES_PER_PERIOD = 200
DEFAULT_PERIODS = 40
#: s: the longest rocking period (2.8 h: a whole short-term sea state holds less than one); the
#: shortest is the excitation's MIN_PERIOD (0.1 s, 10 Hz), the largest amplitude its MAX_ANGLE (90 deg).
MAX_PERIOD = 1.0e4
#: the longest run in periods: 2,000 periods are 400,000 samples of each signal (a few MB).
MAX_RUN_PERIODS = 2000


@dataclass(frozen=True)
class HarmonicResponse:
    """The steady response to harmonic rocking: amplitudes in rad, times in s."""

    period: float
    amplitude_in: float
    amplitude: float          # half peak-to-peak of phi over the window
    window: tuple[float, float]
    stop_time: float

    @property
    def reduction(self) -> float:
        return 1.0 - self.amplitude / self.amplitude_in


def harmonic_response(model, amplitude: float, period: float, *, periods: int = DEFAULT_PERIODS,
                      stop_time: float | None = None, rtol: float = 1e-9,
                      atol: float = 1e-12) -> HarmonicResponse:
    """Run the protocol of the module docstring on ``model`` (FullMechanism or ReducedModel) with the
    monolithic solve_ivp reference; ``amplitude`` in rad, ``period`` in s."""
    if not MIN_PERIOD <= period <= MAX_PERIOD:
        raise ParameterError("period", period, f"{MIN_PERIOD:g} s <= period <= {MAX_PERIOD:g} s", "s")
    if not 0 < amplitude <= MAX_ANGLE:
        raise ParameterError("amplitude", amplitude, f"0 rad < amplitude <= {MAX_ANGLE:.6g} rad (90 deg)", "rad")
    stop = periods * period if stop_time is None else stop_time
    if not stop > RAMP_PERIODS * period:
        raise ParameterError("stop_time", stop, f"more than the {RAMP_PERIODS}-period ramp, "
                             f"> {RAMP_PERIODS * period:g} s", "s")
    if not stop <= MAX_RUN_PERIODS * period:
        raise LimitError("stop_time", f"stop_time = {stop:g} s is {stop / period:.4g} periods of {period:g} s, "
                         f"more than the limit of {MAX_RUN_PERIODS} periods ({MAX_RUN_PERIODS * period:g} s)")
    excitation = Harmonic(amplitude, period, ramp_time=RAMP_PERIODS * period)
    res = simulate(model, excitation, stop, dt_out=period / SAMPLES_PER_PERIOD, rtol=rtol, atol=atol)
    t_from = max(stop - MEASURED_PERIODS * period, RAMP_PERIODS * period)
    return HarmonicResponse(period, amplitude, half_peak_to_peak(res.window(t_from).phi),
                            (t_from, stop), stop)
