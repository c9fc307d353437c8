"""SeaWave: the ship deck's rocking angle theta(t) as an FMI 2.0 co-simulation slave.

The signal is rockiso.models.sea_wave (harmonic, linear chirp or irregular sea, selected by ``mode``),
a closed form in t: every output is evaluated analytically at the end of each communication step,
so it is the same on any step grid. The FMU has no inputs; see readme.md. Where the FMU's binary
carries the signal compiled (sea_step.c beside this file, rockiso.fmu_src.compiled_sea), the
harmonic and the chirp are computed there to the same numbers, and the irregular sea by a phasor
recurrence on the communication grid, within compiled_sea.bound of the closed form; where that
recurrence is (its seed time, steps since, step size) is then the FMU's dynamic state.
With ``roll_model = 2`` the ship's roll comes from a roll RAO table, the file ``rao_file`` inside the
FMU's resources folder (never outside it: rockiso.models.rao_table refuses absolute paths and ``..``).
"""
from __future__ import annotations


# Only modules at the top level, no class but the slave's: pythonfmu 0.7 runs this file again at
# every fmi2Instantiate and leaks a list and two strings per class-valued name and base class it
# finds here (rockiso.fmu_src.pythonfmu_compat, 14).

from rockiso.fmu_src import base as _base
from rockiso.fmu_src import compiled_sea as _compiled_sea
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
        self.sea: _compiled_sea.CompiledSea | None = None  # the signal compiled, when the binary has it
        # None when the binary carries the compiled signal, else why Python computes it
        self.why_python_step = _compiled_sea.available(self.binary)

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

    def _sea(self, excitation):
        if self.why_python_step is None:
            return _compiled_sea.CompiledSea(self.binary, excitation)
        return None

    def initialize(self) -> None:
        self.excitation = self._excitation()
        self.sea = self._sea(self.excitation)
        self.theta, self.theta_dot, self.theta_ddot = self.excitation(self.start_time)

    def dynamic_state(self):
        seed_time, steps, step = self.sea.place() if self.sea is not None else _compiled_sea.EMPTY
        return {"sea.seed_time": seed_time, "sea.steps": steps, "sea.step": step}

    def restore_dynamic_state(self, values) -> None:
        # The signal is a closed form of t and the parameters (seed included); the compiled
        # irregular sea's recurrence is rebuilt from its place, with the same operations. So the
        # outputs of a state are those of its parameters at its next communication point.
        place = (values["sea.seed_time"], values["sea.steps"], values["sea.step"])
        try:
            _compiled_sea.check_place(*place, self.next_time)
        except _validation.ParameterError as exc:
            raise _fmu_state.StateFormatError(f"the state's {exc}") from None
        self.excitation = self._excitation() if self.initialized else None
        if self.excitation is None:
            if place != _compiled_sea.EMPTY:
                raise _fmu_state.StateFormatError("the state is of an instance before initialization, whose sea "
                                                  f"recurrence holds nothing, not {place!r}")
            self.sea = None
            return
        sea = self._sea(self.excitation)
        expected = sea.rebuild(*place, self.next_time) if sea is not None else tuple(self.excitation(self.next_time))
        outputs = (self.theta, self.theta_dot, self.theta_ddot)
        if sea is None and place != _compiled_sea.EMPTY:  # a compiled sea's state, here in Python: within its bound
            same = all(abs(o - e) <= b for o, e, b in zip(outputs, expected, _compiled_sea.bound(self.excitation,
                                                                                                   self.next_time)))
        else:
            same = outputs == expected
        if not same:
            raise _fmu_state.StateFormatError(f"the state's outputs (theta, theta_dot, theta_ddot) = {outputs!r} "
                                              f"are not the signal's at its time {self.next_time!r} s")
        self.sea = sea

    def step(self, current_time: float, step_size: float) -> bool:
        if self.sea is not None:
            self.theta, self.theta_dot, self.theta_ddot = self.sea.step(current_time, step_size)
        else:
            self.theta, self.theta_dot, self.theta_ddot = self.excitation(current_time + step_size)
        return True

    def thin_step(self):
        return self.sea.thin_step(self.vrs(("theta", "theta_dot", "theta_ddot"))) if self.sea is not None else None

    def step_runs(self) -> str:
        if self.why_python_step is None:
            return "compiled (sea_step.c in the FMU's binary)"
        return f"in Python ({self.why_python_step})"


_base.finding_class(SeaWave)  # last: pythonfmu reads the class next (pythonfmu_compat, 15)
