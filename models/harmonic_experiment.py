"""The harmonic experiment of the paper's section 4 as one protocol (docs/derivation.md section 5).

The base rocks as theta = A sin(2 pi t / T), started by a C2-smooth ramp over the first
``RAMP_PERIODS`` periods; the run lasts ``periods`` periods (or ``stop_time``) and the platform's
amplitude is half the peak-to-peak of phi over the last ``MEASURED_PERIODS`` periods (or what is
left after the ramp when the run is shorter), sampled ``SAMPLES_PER_PERIOD`` times a period from
the solver's dense output. The reduction is 1 - |phi| / A.
"""
from __future__ import annotations

from dataclasses import dataclass

from .excitation import Harmonic
from .qzs_dynamics import half_peak_to_peak, simulate
from .validation import ParameterError

__all__ = ["HarmonicResponse", "harmonic_response", "RAMP_PERIODS", "MEASURED_PERIODS",
           "SAMPLES_PER_PERIOD", "DEFAULT_PERIODS"]

RAMP_PERIODS = 3
MEASURED_PERIODS = 5
SAMPLES_PER_PERIOD = 200
DEFAULT_PERIODS = 40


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
    if not period > 0:
        raise ParameterError("period", period, "period > 0 s", "s")
    if not amplitude > 0:
        raise ParameterError("amplitude", amplitude, "amplitude > 0 rad", "rad")
    stop = periods * period if stop_time is None else stop_time
    if not stop > RAMP_PERIODS * period:
        raise ParameterError("stop_time", stop, f"more than the {RAMP_PERIODS}-period ramp, "
                             f"> {RAMP_PERIODS * period:g} s", "s")
    excitation = Harmonic(amplitude, period, ramp_time=RAMP_PERIODS * period)
    res = simulate(model, excitation, stop, dt_out=period / SAMPLES_PER_PERIOD, rtol=rtol, atol=atol)
    t_from = max(stop - MEASURED_PERIODS * period, RAMP_PERIODS * period)
    return HarmonicResponse(period, amplitude, half_peak_to_peak(res.window(t_from).phi),
                            (t_from, stop), stop)
