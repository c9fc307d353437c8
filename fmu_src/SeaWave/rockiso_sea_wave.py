"""SeaWave: the ship deck's rocking angle theta(t) as an FMI 2.0 co-simulation slave.

The signal is rockiso.models.sea_wave (harmonic, linear chirp or irregular sea, selected by ``mode``),
a closed form in t: every output is evaluated analytically at the end of each communication step,
so it is the same on any step grid. The FMU has no inputs and no dynamic state; see readme.md.
"""
from __future__ import annotations

from pythonfmu.default_experiment import DefaultExperiment

from rockiso.fmu_src.base import RockisoSlave
from rockiso.models.validation import parameter_names
from rockiso.models.sea_wave import SeaWaveParameters

PARAMETER_NAMES = parameter_names(SeaWaveParameters)


class SeaWave(RockisoSlave):
    """Deck rocking angle and its exact rates: harmonic, linear chirp or irregular sea."""

    description = ("Ship deck rocking angle theta(t) with exact rates: harmonic, linear chirp, or an "
                   "irregular sea (PM/JONSWAP spectrum through a 1-DOF roll RAO)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_output("theta", "rad", "deck rocking angle")
        self.declare_output("theta_dot", "rad/s", "deck angular rate")
        self.declare_output("theta_ddot", "rad/s2", "deck angular acceleration")
        self.declare_parameters(SeaWaveParameters)
        self.excitation = None

    def _excitation(self):
        # The dataclass repeats the range checks and adds the cross-field ones (omega_min < omega_max).
        return SeaWaveParameters(**self.parameter_values(PARAMETER_NAMES)).excitation()

    def initialize(self) -> None:
        self.excitation = self._excitation()
        self.theta, self.theta_dot, self.theta_ddot = self.excitation(self.start_time)

    def restore_dynamic_state(self, values) -> None:
        # no dynamic state: the signal is a closed form of t and the parameters (seed included)
        self.excitation = self._excitation() if self.initialized else None

    def step(self, current_time: float, step_size: float) -> bool:
        self.theta, self.theta_dot, self.theta_ddot = self.excitation(current_time + step_size)
        return True
