"""The reference results beside the FMUs (fmu_src/make_reference.py, as Reference-FMUs keeps
``<Model>_out.csv`` beside each model): the script writes the committed files (they are what it
computes from the pure models), and each case run as a scenario by ``rockiso run`` through the real
FMUs gives the same numbers: the independent check that what a user compares an import against is
what the FMUs do."""
from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim_helpers import copy_scenario, edit_text, fmu_env, scenario_fmus  # noqa: F401
from rockiso.cli import main
from rockiso.scenario import SSD_NAME

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "fmu_src" / "make_reference.py"
MODELS = ("QzsIsolator", "SeaWave", "TiltSensor")


def _load(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        names = next(csv.reader(f))
    return names, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _reference(model: str):
    return _load(REPO / "fmu_src" / model / f"{model}_out.csv")


def _rockiso_run(tmp_path: Path, scenario, *args: str) -> dict[str, np.ndarray]:
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), *args]) == 0
    names, rows = _load(out / "results.csv")
    return {n: rows[:, i] for i, n in enumerate(names)}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    done = subprocess.run([sys.executable, str(SCRIPT), "--out", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.parametrize("model", MODELS)
def test_the_committed_reference_is_what_the_script_writes(written, model):
    names, rows = _load(written / f"{model}_out.csv")
    ref_names, ref = _reference(model)
    assert names == ref_names and rows.shape == ref.shape and rows.shape[0] > 100
    # (the same numbers but for the last bits of another scipy's DOP853)
    np.testing.assert_allclose(rows, ref, rtol=0, atol=1e-12)


def test_an_unknown_model_is_one_line_and_writes_nothing(tmp_path):
    done = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path), "QzsIsolator", "Qzs"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr == "make_reference: unknown model 'Qzs': valid are QzsIsolator, SeaWave, TiltSensor\n"
    assert list(tmp_path.iterdir()) == []


def test_the_isolator_reference_is_rockiso_run_of_paper_T12_A15(tmp_path, fmu_env):
    names, ref = _reference("QzsIsolator")
    ref = dict(zip(names, ref.T))
    run = _rockiso_run(tmp_path, "paper-T12-A15", "--stop-time", "120")
    k = np.rint(ref["time"] / 0.01).astype(int)  # the run's 10 ms grid at the reference's 0.5 s
    np.testing.assert_allclose(run["time"][k], ref["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(run["wave.theta"][k], ref["theta"], rtol=0, atol=1e-15)
    # the co-simulated isolator (rates connected, 10 ms, its default error-controlled integrator)
    # against DOP853 on the exact motion: measured 4.4e-12 rad, 5.0e-12 rad/s, 4.4e-12 rad
    for col, ref_col, tol in (("isolator.phi", "phi", 1e-10), ("isolator.phi_dot", "phi_dot", 1e-10),
                              ("isolator.psi", "psi", 1e-10)):
        assert np.max(np.abs(run[col][k] - ref[ref_col])) <= tol, col
    assert np.max(np.abs(ref["phi"])) > 0.05


def test_the_sea_wave_reference_is_rockiso_run_of_a_sea_state_at_the_defaults(tmp_path, fmu_env):
    from rockiso.models.sea_wave import SeaWaveParameters
    from rockiso.run import load

    defaults = SeaWaveParameters()
    sets = []
    for name in load("sea-state-5").component("wave").parameters:  # the sea state's own values undone
        value = getattr(defaults, name)
        sets += ["--set", f"wave.{name}={str(value).lower() if isinstance(value, bool) else repr(value)}"]
    names, ref = _reference("SeaWave")
    run = _rockiso_run(tmp_path, "sea-state-5", "--stop-time", "60", "--step", "0.05", *sets)
    assert len(run["time"]) == len(ref)
    np.testing.assert_allclose(run["time"], ref[:, 0], rtol=0, atol=1e-12)
    for j, name in enumerate(names[1:], start=1):
        np.testing.assert_allclose(run[f"wave.{name}"], ref[:, j], rtol=0, atol=1e-12, err_msg=name)
    assert 0.02 < np.std(ref[:, 1]) < 0.3


def test_the_tilt_sensor_reference_is_rockiso_run_of_the_sensor_on_the_wave(tmp_path, fmu_env):
    # paper-T3-A3 with the sensor fed by the wave (5 deg, 8 s, no ramp) instead of the isolator:
    # the reference's motion and its rates, set before each 10 ms step
    from rockiso.models.tilt_sensor import TiltSensorParameters

    folder = copy_scenario("paper-T3-A3", tmp_path)
    for src, dst in (("phi", "theta"), ("phi_dot", "theta_dot"), ("phi_ddot", "theta_ddot")):
        edit_text(folder / SSD_NAME, f'startElement="isolator" startConnector="{src}" endElement="sensor"',
                  f'startElement="wave" startConnector="{dst}" endElement="sensor"')
    names, ref = _reference("TiltSensor")
    run = _rockiso_run(tmp_path, folder, "--stop-time", "20", "--set", f"wave.amplitude={math.radians(5.0)!r}",
                       "--set", "wave.period=8.0", "--set", "wave.phase=0.0", "--set", "wave.ramp_time=0.0",
                       "--set", f"sensor.seed={TiltSensorParameters().seed}")
    assert len(run["time"]) == len(ref)
    np.testing.assert_allclose(run["wave.theta"], ref[:, 1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(run["sensor.phi_measured"], ref[:, 4], rtol=0, atol=1e-12)
    assert np.std(ref[:, 4]) > math.radians(3.0)
