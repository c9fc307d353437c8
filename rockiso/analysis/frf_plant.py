"""The stepped-sine plant of a co-simulated frequency response: the frf scenario's SeaWave and
QzsIsolator on the fmpy engine, through :class:`rockiso.engines.session.FmpySession` (the master's
instances from its reuse pool, its ports, its initialization and its Jacobi step). No FMI call is
made here.

A plant (:class:`rockiso.models.stepped_sine.Plant`) has ``start(excitation, t0, step)`` and
``run(n)``. At the first frequency the session initializes both FMUs at t0, the wave with that
frequency's harmonic (mode 1); at each next one only the wave is restarted (fmi2Reset, the new
period and the phase that puts a peak of theta at t0: theta and theta' continuous) while the
isolator's state carries on. The communication points are t0 + i step, i counting on from the
frequency's start (so each period has the same whole number of samples and the first harmonic is
an exact projection); h = t_{i+1} - t_i.
"""
from __future__ import annotations

import numpy as np

from ..models.excitation import Harmonic

__all__ = ["EnginePlant"]


class EnginePlant:
    """The stepped-sine plant on an open :class:`~rockiso.engines.session.FmpySession` of the frf
    scenario (components ``wave`` and ``isolator``)."""

    def __init__(self, session):
        self.session = session
        self._theta = session.columns.index("wave.theta")
        self._phi = session.columns.index("isolator.phi")
        self._started = False
        self.excitation: Harmonic | None = None
        self.t0 = self.step = 0.0
        self.i = 0

    @staticmethod
    def wave_values(excitation: Harmonic) -> dict:
        """SeaWave's parameters for a harmonic (mode 1)."""
        return {"mode": 1, "amplitude": excitation.amplitude, "period": excitation.period,
                "phase": excitation.phase, "offset": excitation.offset,
                "ramp_time": excitation.ramp_time}

    def start(self, excitation: Harmonic, t0: float, step: float) -> None:
        values = self.wave_values(excitation)
        if self._started:
            self.session.restart("wave", values, t0)
        else:
            # the isolator's inputs are set before its initialization ends: its initial outputs
            # follow theta(t0)
            self.session.initialize(t0, values={"wave": values})
            self._started = True
        self.excitation, self.t0, self.step, self.i = excitation, t0, step, 0

    def run(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        t0, h, i = self.t0, self.step, self.i
        rows = self.session.advance([t0 + (i + j) * h for j in range(n + 1)])
        self.i += n
        return rows[:, self._theta].copy(), rows[:, self._phi].copy()
