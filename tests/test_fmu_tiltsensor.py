"""TiltSensor.fmu run with fmpy: variables, output vs the pure model and the reference CSV, step-size
independence, bad parameters (validation, units, ranges, state save/restore, reset: the contract every
FMU keeps, tests/test_fmu_contract.py).

The reference result is written by ``python fmu_src/make_reference.py TiltSensor`` (after a
deliberate change of the model; tests/test_make_reference.py checks it against ``rockiso run``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from fmu_harness import FmuInstance, rejected_messages
from rockiso.fmu_src.make_reference import TILT_SENSOR_CASE, tilt_sensor_motion, tilt_sensor_reference
from rockiso.models.tilt_sensor import TiltSensorParameters, TiltSensorStepper, measure_samples

REFERENCE = Path(__file__).resolve().parents[1] / "fmu_src" / "TiltSensor" / "TiltSensor_out.csv"
REFERENCE_STEP, REFERENCE_END = TILT_SENSOR_CASE["step"], TILT_SENSOR_CASE["t_end"]
INPUTS = ("phi", "phi_dot", "phi_ddot")
NOISY = dict(bias_instability=1e-4, bias_tau=5.0, random_walk=1e-5, bias=2e-3, seed=21)


@pytest.fixture(scope="module")
def fmu(built_fmus):
    return built_fmus["TiltSensor"]


reference_motion = tilt_sensor_motion  # the reference run's platform motion: 5 deg at 8 s


def run(path, step, t_end, motion=lambda t: (0.0, 0.0, 0.0), **params):
    """Drive TiltSensor with the motion at t_k = k step; returns (t, phi_measured) rows."""
    # the inputs at t = 0 are set in initialization mode, with the parameters
    f = FmuInstance(path).initialize(0.0, **params, **dict(zip(INPUTS, motion(0.0))))
    try:
        return f.run_grid(["phi_measured"], step, t_end, inputs=INPUTS, motion=motion)
    finally:
        f.free()


def test_variables_are_the_contract(fmu):
    md = read_model_description(str(fmu))
    assert md.coSimulation.modelIdentifier == "TiltSensor"
    v = {x.name: x for x in md.modelVariables}
    for name, unit in zip(INPUTS, ("rad", "rad/s", "rad/s2")):
        assert v[name].causality == "input" and v[name].unit == unit
    assert v["phi_measured"].causality == "output" and v["phi_measured"].unit == "rad"
    expected = dict(sample_rate="Hz", noise_density="rad/sqrt(Hz)", bandwidth="Hz", bias="rad",
                    bias_instability="rad", bias_tau="s", random_walk="rad/sqrt(s)", resolution="rad",
                    range="rad", lever_arm="m")
    for name, unit in expected.items():
        assert v[name].causality == "parameter" and v[name].type == "Real" and v[name].unit == unit
    assert v["seed"].type == "Integer" and v["seed"].causality == "parameter"
    assert set(v) == set(expected) | set(INPUTS) | {"phi_measured", "seed"}
    # SCL3300-like defaults
    assert float(v["sample_rate"].start) == 100.0 and float(v["bandwidth"].start) == 10.0
    assert math.degrees(float(v["noise_density"].start)) == pytest.approx(0.001)
    assert math.degrees(float(v["resolution"].start)) == pytest.approx(0.0055)
    assert math.degrees(float(v["range"].start)) == pytest.approx(90.0)
    assert [u.variable.name for u in md.initialUnknowns] == ["phi_measured"]


def test_zero_input_output_equals_the_pure_model_for_steps_1ms_10ms_250ms(fmu):
    n = 2100  # 21 s at 100 Hz: crosses two random blocks
    ref = measure_samples(TiltSensorParameters(**NOISY), n + 1)
    for h in (0.001, 0.01, 0.25):
        out = run(fmu, h, 21.0, **NOISY)
        k = np.floor(out[:, 0] * 100.0 + 1e-6).astype(int)  # the last sample at or before t
        np.testing.assert_array_equal(out[:, 1], ref[k])


def test_moving_input_same_output_for_steps_1ms_10ms_250ms(fmu):
    # A quadratic motion is extrapolated exactly inside any step (no quantisation: no level flips).
    quad = lambda t: (0.01 + 0.02 * t - 0.003 * t * t, 0.02 - 0.006 * t, -0.006)
    runs = {h: run(fmu, h, 10.0, quad, resolution=0.0, lever_arm=0.5, **NOISY)
            for h in (0.001, 0.01, 0.25)}
    common = {h: r[::int(round(0.25 / h)), 1] for h, r in runs.items()}
    np.testing.assert_allclose(common[0.001], common[0.25], rtol=0, atol=1e-14)
    np.testing.assert_allclose(common[0.01], common[0.25], rtol=0, atol=1e-14)


def test_output_equals_the_stepper_and_the_batch_model(fmu):
    out = run(fmu, 0.01, 20.0, reference_motion, lever_arm=1.0, **NOISY)
    s = TiltSensorStepper(TiltSensorParameters(lever_arm=1.0, **NOISY))
    s.start(0.0, *reference_motion(0.0))
    ref = [s.output] + [s.advance_to((i + 1) * 0.01, *reference_motion(i * 0.01)) for i in range(2000)]
    np.testing.assert_array_equal(out[:, 1], ref)
    # The batch model with the exact motion at the sample instants: the same samples but for the
    # quadratic Taylor placement inside a 10 ms step, A w^3 H^3 / 6 ~ 1e-8 rad (no lever arm here: it
    # sees phi_ddot held over the step, an error of h dphi_ddot/dt H / g).
    out = run(fmu, 0.01, 20.0, reference_motion, resolution=0.0, **NOISY)
    t = np.arange(2001) / 100.0
    m = np.array([reference_motion(x) for x in t]).T
    batch = measure_samples(TiltSensorParameters(resolution=0.0, **NOISY), 2001, *m)
    np.testing.assert_allclose(out[:, 1], batch, rtol=0, atol=2e-8)
    assert np.max(np.abs(out[:, 1] - batch)) > 0.0  # (the placement is not exact, as said)


def test_reference_result(fmu):
    ref = np.loadtxt(REFERENCE, delimiter=",", skiprows=1)
    # Inputs from the file's columns, set at t_k before the step t_k -> t_k + H.
    from_file = lambda t: tuple(ref[int(round(t / REFERENCE_STEP)), 1:4])
    out = run(fmu, REFERENCE_STEP, REFERENCE_END, from_file)
    np.testing.assert_allclose(out[:, 0], ref[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], ref[:, 4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tilt_sensor_reference()[1], ref, rtol=0, atol=1e-12)
    # It measures the motion: the first-order filter's response plus white noise (0.0071 deg rms)
    # and quantisation (0.0016 deg rms).
    a, w, fc = math.radians(5.0), 2 * math.pi / 8.0, 10.0
    r = 1.0 / 8.0 / fc
    filtered = a / math.sqrt(1 + r * r) * np.sin(w * ref[:, 0] - math.atan(r))
    err = ref[:, 4] - filtered
    assert np.std(err) < math.radians(0.01) and np.std(ref[:, 4]) > math.radians(3.0)


@pytest.mark.parametrize("params, text", [
    (dict(sample_rate=0.0), "sample_rate = 0.0 Hz is out of range: valid is 0 Hz < sample_rate <= 100000 Hz"),
    (dict(sample_rate=-100.0), "sample_rate = -100.0 Hz is out of range"),
    (dict(noise_density=-1e-5),
     "noise_density = -1e-05 rad/sqrt(Hz) is out of range: valid is 0 rad/sqrt(Hz) <= noise_density <= 1 rad/sqrt(Hz)"),
    (dict(random_walk=-1e-6),
     "random_walk = -1e-06 rad/sqrt(s) is out of range: valid is 0 rad/sqrt(s) <= random_walk <= 1 rad/sqrt(s)"),
    (dict(bias_instability=-1e-3),
     "bias_instability = -0.001 rad is out of range: valid is 0 rad <= bias_instability <= 3.14159 rad"),
    (dict(bias_tau=0.0), "bias_tau = 0.0 s is out of range: valid is bias_tau > 0 s"),
    (dict(range=-1.0), "range = -1.0 rad is out of range: valid is 0 rad < range <= 3.14159 rad"),
    (dict(seed=-5), "seed = -5 is out of range: valid is 0 <= seed <= 2147483647"),
])
def test_bad_parameters_rejected_with_message(fmu, params, text):
    assert text in rejected_messages(fmu, **params)


