"""TiltSensor: a MEMS inclinometer on the platform as an FMI 2.0 co-simulation slave.

The error model is rockiso.models.tilt_sensor (TiltSensorStepper): samples on the sensor's own grid
k / sample_rate, noise from a counter-based stream keyed by ``seed``, output held between samples.
The inputs (phi, phi_dot, phi_ddot) set before fmi2DoStep(t, H) refer to t; the samples inside
(t, t + H] see their quadratic Taylor extrapolation. See readme.md.
"""
from __future__ import annotations

import dataclasses

# Only modules at the top level, no class but the slave's: pythonfmu 0.7 runs this file again at
# every fmi2Instantiate and leaks a list and two strings per class-valued name and base class it
# finds here (rockiso.fmu_src.pythonfmu_compat, 14).

from rockiso.fmu_src import base as _base
from rockiso.fmu_src import compiled_sensor as _compiled_sensor
from rockiso.fmu_src import fmi_layer as _fmi
from rockiso.fmu_src import fmu_state as _fmu_state
from rockiso.models import tilt_sensor as _tilt_sensor
from rockiso.models import validation as _validation

PARAMETER_NAMES = _validation.parameter_names(_tilt_sensor.TiltSensorParameters)
MAX_SAMPLES_PER_STEP = 100_000  # ~0.2 s of sampling per fmi2DoStep


class TiltSensor(_base.RockisoSlave):
    """Measured platform angle from the true one: noise, low-pass, biases, quantisation, saturation."""

    description = ("MEMS inclinometer (Murata SCL3300-like defaults): white noise, first-order "
                   "low-pass, Gauss-Markov and random-walk bias, quantisation, saturation, lever arm, "
                   "on its own sample grid independent of the communication step")
    default_experiment = _fmi.DefaultExperiment(start_time=0.0, stop_time=60.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_input("phi", 0.0, "rad", "true platform angle")
        self.declare_input("phi_dot", 0.0, "rad/s",
                           "true platform rate (places samples inside a step; lever-arm coupling)")
        self.declare_input("phi_ddot", 0.0, "rad/s2",
                           "true platform acceleration (places samples inside a step; lever-arm coupling)")
        self.declare_output("phi_measured", "rad", "sensor output, held between samples")
        self.declare_parameters(_tilt_sensor.TiltSensorParameters)
        self.sensor = None
        # None when the binary carries the compiled sample loop, else why the Python loop runs
        self.why_python_step = _compiled_sensor.available(self.binary)

    def _stepper(self):
        params = _tilt_sensor.TiltSensorParameters(**self.parameter_values(PARAMETER_NAMES))
        if self.why_python_step is None:
            return _compiled_sensor.CompiledSensor(self.binary, params, MAX_SAMPLES_PER_STEP)
        return _tilt_sensor.TiltSensorStepper(params)

    def thin_step(self):
        if not isinstance(self.sensor, _compiled_sensor.CompiledSensor):
            return None
        return self.sensor.thin_step(self.vrs(("phi", "phi_dot", "phi_ddot")), self.vrs(("phi_measured",))[0])

    def step_runs(self) -> str:
        if self.why_python_step is None:
            return "compiled (sensor_step.c in the FMU's binary)"
        return f"in Python ({self.why_python_step})"

    def initialize(self) -> None:
        self.sensor = self._stepper()
        self.phi_measured = self.sensor.start(self.start_time, self.phi, self.phi_dot, self.phi_ddot)

    def step(self, current_time: float, step_size: float) -> bool:
        n = self.sensor.samples_until(current_time + step_size)
        if n > MAX_SAMPLES_PER_STEP:  # keeps every fmi2DoStep short: no step can hang the host
            return self.discard(
                f"a step of {step_size!r} s holds {float(n):.6g} samples at {self.sample_rate!r} Hz; at most "
                f"{MAX_SAMPLES_PER_STEP} per fmi2DoStep: use communication steps <= "
                f"{MAX_SAMPLES_PER_STEP / self.sample_rate:g} s")
        self.phi_measured = self.sensor.advance_to(current_time + step_size, self.phi, self.phi_dot,
                                                   self.phi_ddot, current_time)
        return True

    def dynamic_state(self):
        state = self.sensor.get_state() if self.sensor is not None else _tilt_sensor.TiltSensorState()
        return {f"sensor.{f.name}": getattr(state, f.name) for f in dataclasses.fields(state)}

    def restore_dynamic_state(self, values) -> None:
        state = _tilt_sensor.TiltSensorState(**{k[7:]: v for k, v in values.items()})
        if not self.initialized:
            if state != _tilt_sensor.TiltSensorState():
                raise _fmu_state.StateFormatError("the state is of an instance before initialization, which has "
                                       "no sensor state, but its sensor entries are not the initial ones")
            self.sensor = None
            return
        sensor = self._stepper()
        try:
            sensor.check_state(state, self.start_time, self.next_time,
                               (MAX_SAMPLES_PER_STEP + 1) / self.sample_rate)
        except _validation.ParameterError as exc:
            raise _fmu_state.StateFormatError(f"the state's {exc}") from None
        if self.phi_measured != state.output:
            raise _fmu_state.StateFormatError(f"the state's phi_measured = {self.phi_measured!r} rad is not its "
                                   f"sensor's output {state.output!r} rad")
        sensor.set_state(state)
        self.sensor = sensor


_base.finding_class(TiltSensor)  # last: pythonfmu reads the class next (pythonfmu_compat, 15)
