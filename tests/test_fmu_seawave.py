"""SeaWave.fmu run with fmpy: variables, outputs vs the pure model and the reference CSV, step-grid
independence, bad parameters (validation, units, ranges, state save/restore, reset: the contract every
FMU keeps, tests/test_fmu_contract.py).

The reference result is written by ``python fmu_src/make_reference.py SeaWave`` (after a deliberate
change of the model; tests/test_make_reference.py checks it against ``rockiso run``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from fmu_harness import FmuInstance, rejected_messages
from rockiso import native_loader
from rockiso.fmu_src import compiled_sea
from rockiso.fmu_src.make_reference import SEA_WAVE_CASE, sea_wave_reference
from rockiso.models.sea_wave import make_excitation

REFERENCE = Path(__file__).resolve().parents[1] / "fmu_src" / "SeaWave" / "SeaWave_out.csv"
REFERENCE_STEP, REFERENCE_END = SEA_WAVE_CASE["step"], SEA_WAVE_CASE["t_end"]  # mode 3, default parameters
OUTPUTS = ("theta", "theta_dot", "theta_ddot")


@pytest.fixture(scope="module")
def fmu(built_fmus):
    return built_fmus["SeaWave"]


def run(path, step, t_end, t0=0.0, **params):
    """Initialise SeaWave with ``params``, step to t_end; rows (t, theta, theta_dot, theta_ddot)."""
    f = FmuInstance(path).initialize(t0, **params)
    try:
        return f.run_grid(OUTPUTS, step, t_end, t0)
    finally:
        f.free()


def test_variables_are_the_contract(fmu):
    md = read_model_description(str(fmu))
    assert md.coSimulation.modelIdentifier == "SeaWave"
    v = {x.name: x for x in md.modelVariables}
    for name, unit in zip(OUTPUTS, ("rad", "rad/s", "rad/s2")):
        assert v[name].causality == "output" and v[name].unit == unit
    expected = dict(mode=("Integer", None), amplitude=("Real", "rad"), period=("Real", "s"),
                    phase=("Real", "rad"), f_start=("Real", "Hz"), f_end=("Real", "Hz"),
                    sweep_time=("Real", "s"), offset=("Real", "rad"), ramp_time=("Real", "s"),
                    Hs=("Real", "m"), Tp=("Real", "s"), spectrum=("Integer", None),
                    gamma=("Real", None), roll_period=("Real", "s"), roll_damping=("Real", None),
                    slope_factor=("Real", None), n_components=("Integer", None),
                    omega_min=("Real", "rad/s"), omega_max=("Real", "rad/s"),
                    random_amplitudes=("Boolean", None), seed=("Integer", None),
                    roll_model=("Integer", None), heading=("Real", "deg"), rao_file=("String", None))
    for name, (typ, unit) in expected.items():
        assert v[name].causality == "parameter", name
        assert v[name].type == typ, name
        assert v[name].unit == unit, name
    assert set(v) == set(expected) | set(OUTPUTS)
    assert v["n_components"].min == "1" and v["mode"].max == "3"
    assert [u.variable.name for u in md.outputs] == list(OUTPUTS)
    assert [u.variable.name for u in md.initialUnknowns] == list(OUTPUTS)


@pytest.mark.parametrize("params", [
    dict(mode=1, amplitude=0.2, period=6.0, phase=0.3, offset=0.01, ramp_time=12.0),
    dict(mode=2, amplitude=0.1, f_start=0.1, f_end=0.3, sweep_time=20.0, ramp_time=5.0),
    dict(mode=3, Hs=4.0, Tp=10.0, spectrum=1, roll_period=10.0, roll_damping=0.05, n_components=80,
         omega_min=0.3, omega_max=2.5, random_amplitudes=True, seed=42, ramp_time=0.0),
], ids=["harmonic", "chirp", "irregular"])
@pytest.mark.parametrize("step", ["compiled", "python"])
def test_outputs_equal_the_pure_model(fmu, params, step, monkeypatch):
    """The same floats (the same expression of t), but for the compiled irregular sea, a phasor
    recurrence on the step grid, which stays within its stated bound (compiled_sea.bound)."""
    monkeypatch.setenv("ROCKISO_FMU_STEP", step if step == "python" else "")
    out = run(fmu, 0.01, 30.0, **params)
    e = make_excitation(**params)
    ref = np.array([e(float(t)) for t in out[:, 0]])
    if step == "compiled" and params["mode"] == 3 and native_loader.has_loader(fmu):
        bound = np.array([compiled_sea.bound(e, float(t)) for t in out[:, 0]])
        assert np.all(np.abs(out[:, 1:] - ref) <= bound)
    else:
        np.testing.assert_array_equal(out[:, 1:], ref)


def test_start_time_other_than_zero(fmu):
    out = run(fmu, 0.1, 12.0, t0=10.0, mode=1, amplitude=0.1, period=4.0, ramp_time=0.0)
    assert out[0, 1] == pytest.approx(0.1 * math.sin(2 * math.pi * 10.0 / 4.0), abs=1e-15)


def test_same_values_for_steps_1ms_10ms_250ms(fmu):
    runs = {h: run(fmu, h, 10.0, seed=3) for h in (0.001, 0.01, 0.25)}
    common = {h: r[::int(round(0.25 / h))] for h, r in runs.items()}
    for h in (0.001, 0.01):
        np.testing.assert_allclose(common[h][:, 0], common[0.25][:, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(common[h][:, 1:], common[0.25][:, 1:], rtol=0, atol=1e-12)


def test_reference_result(fmu):
    ref = np.loadtxt(REFERENCE, delimiter=",", skiprows=1)
    out = run(fmu, REFERENCE_STEP, REFERENCE_END)
    assert out.shape == ref.shape
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sea_wave_reference()[1], ref, rtol=0, atol=1e-12)
    # Not a flat line: the default sea state-5 roll of a few degrees.
    assert 0.02 < np.std(ref[:, 1]) < 0.3


@pytest.mark.parametrize("params, text", [
    (dict(period=0.0), "period = 0.0 s is out of range: valid is period >= 0.1 s"),
    (dict(period=-3.0), "period = -3.0 s is out of range: valid is period >= 0.1 s"),
    (dict(Tp=0.0), "Tp = 0.0 s is out of range: valid is 1 s <= Tp <= 40 s"),
    (dict(n_components=0), "n_components = 0 is out of range: valid is 1 <= n_components <= 100000"),
    (dict(omega_min=2.0, omega_max=2.0),
     "omega_min = 2.0 rad/s is out of range: valid is omega_min < omega_max = 2 rad/s"),
    (dict(mode=0), "mode = 0 is out of range: valid is 1 <= mode <= 3"),
    (dict(f_start=0.0), "f_start = 0.0 Hz is out of range: valid is 0 Hz < f_start <= 10 Hz"),
])
def test_bad_parameters_rejected_with_message(fmu, params, text):
    assert text in rejected_messages(fmu, **params)


