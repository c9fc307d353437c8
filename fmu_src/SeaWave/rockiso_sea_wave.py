"""SeaWave: the ship deck's rocking angle theta(t) as an FMI 2.0 co-simulation slave.

The signal is rockiso.models.sea_wave (harmonic, linear chirp or irregular sea, selected by ``mode``),
a closed form in t: every output is evaluated analytically at the end of each communication step,
so it is the same on any step grid. The FMU has no inputs and no dynamic state; see readme.md.
With ``roll_model = 2`` the ship's roll comes from a roll RAO table, the file ``rao_file`` inside the
FMU's resources folder (never outside it: rockiso.models.rao_table refuses absolute paths and ``..``).
"""
from __future__ import annotations

# Only modules at the top level, no class but the slave's: pythonfmu 0.7 runs this file again at
# every fmi2Instantiate and leaks a list and two strings per class-valued name and base class it
# finds here (rockiso.fmu_src.pythonfmu_compat, 14).

from rockiso.fmu_src import base as _base
from rockiso.fmu_src import fmi_layer as _fmi
from rockiso.fmu_src import fmu_state as _fmu_state
from rockiso.models import sea_wave as _sea_wave
from rockiso.models import validation as _validation

PARAMETER_NAMES = _validation.parameter_names(_sea_wave.SeaWaveParameters)


class SeaWave(_base.RockisoSlave):
    """Deck rocking angle and its exact rates: harmonic, linear chirp or irregular sea."""

    description = ("Ship deck rocking angle theta(t) with exact rates: harmonic, linear chirp, or an "
                   "irregular sea (PM/JONSWAP spectrum through a 1-DOF roll filter or a roll RAO "
                   "table in the FMU's resources)")
    default_experiment = _fmi.DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_output("theta", "rad", "deck rocking angle")
        self.declare_output("theta_dot", "rad/s", "deck angular rate")
        self.declare_output("theta_ddot", "rad/s2", "deck angular acceleration")
        self.declare_parameters(_sea_wave.SeaWaveParameters)
        self.excitation = None
        self._built = None  # (the parameters, the excitation built from them)

    def _excitation(self):
        # The dataclass repeats the range checks and adds the cross-field ones (omega_min < omega_max).
        # rao_file is relative to the resources folder fmi2Instantiate named (pythonfmu's kwarg).
        # An irregular sea takes about 0.9 ms to build and a run asked for it three times (each
        # read of the outputs in initialization mode, then fmi2ExitInitializationMode), a kept
        # instance's next run again: the last one is reused while the parameters are the same (it
        # is a closed form of t and the parameters, seed included; the resources are the FMU's own).
        values = self.parameter_values(PARAMETER_NAMES)
        key = tuple((k, repr(v)) for k, v in values.items())  # repr: -0.0 is not 0.0
        if self._built is not None and self._built[0] == key:
            return self._built[1]
        excitation = _sea_wave.SeaWaveParameters(**values).excitation(self.resources)
        self._built = (key, excitation)
        return excitation

    def initialize(self) -> None:
        self.excitation = self._excitation()
        self.theta, self.theta_dot, self.theta_ddot = self.excitation(self.start_time)

    def restore_dynamic_state(self, values) -> None:
        # no dynamic state: the signal is a closed form of t and the parameters (seed included), so
        # the outputs of a state are those of its parameters at its next communication point
        self.excitation = self._excitation() if self.initialized else None
        if self.excitation is not None:
            outputs = (self.theta, self.theta_dot, self.theta_ddot)
            if outputs != tuple(self.excitation(self.next_time)):
                raise _fmu_state.StateFormatError(f"the state's outputs (theta, theta_dot, theta_ddot) = {outputs!r} "
                                       f"are not the signal's at its time {self.next_time!r} s")

    def step(self, current_time: float, step_size: float) -> bool:
        self.theta, self.theta_dot, self.theta_ddot = self.excitation(current_time + step_size)
        return True


_base.finding_class(SeaWave)  # last: pythonfmu reads the class next (pythonfmu_compat, 15)
