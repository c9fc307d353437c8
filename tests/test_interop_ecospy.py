"""ecospy 0.7 (PyPI: Vico's ecos co-simulation engine, made by others) runs an exported scenario
from its .ssp and matches ``rockiso run --jacobi``, its algorithm, to 1e-12.

What a user needs, measured: the ``tbb`` package from PyPI and its folder on LD_LIBRARY_PATH
(ecos's libecosc.so needs libtbb.so.12, and ecospy does not load it), and
``init(parameter_set="rockiso")``: without the parameter set's name ecos silently applies none
of the .ssv values. ecos steps on the accumulated t += h (rockiso on t0 + n h): communication
points an ulp apart, which isolator.phi_ddot (from the extrapolated base motion) amplifies; it is
held to 5e-10 (as in test_interop_container.py), every other output to 1e-12.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import numpy as np
import pytest

from cosim_helpers import export_scenario, fmu_env, read_exported, rockiso_run, scenario_fmus  # noqa: F401

DRIVER = Path(__file__).resolve().parent / "python_hosts" / "ecospy_driver.py"
SCENARIO, STOP = "paper-T3-A15", 3.0
TOL, TOL_EXTRAPOLATED = 1e-12, 5e-10


def tbb_folder() -> Path:
    """Where the ``tbb`` wheel put libtbb.so.12 (``<venv>/lib`` in a venv)."""
    try:
        dist = distribution("tbb")
    except PackageNotFoundError:
        pytest.fail("the tbb package is missing: pip install -e '.[test]' installs it (ecospy needs it)")
    lib = next(f for f in dist.files if f.name == "libtbb.so.12")
    return Path(dist.locate_file(lib)).resolve().parent


def test_ecospy_runs_an_exported_scenario_like_rockiso_jacobi(fmu_env, tmp_path):  # noqa: F811
    archive, folder = export_scenario(SCENARIO, tmp_path)
    system = read_exported(folder)
    step, n = system["step"], int(round(STOP / system["step"]))
    names = [e.replace(".", "::") for e in system["outputs"]]
    env = dict(os.environ, TMPDIR=str(tmp_path), LD_LIBRARY_PATH=os.pathsep.join(
        p for p in (str(tbb_folder()), os.environ.get("LD_LIBRARY_PATH")) if p))
    proc = subprocess.run([sys.executable, str(DRIVER), str(archive), repr(step), repr(STOP),
                           str(tmp_path / "ecos.json"), *names], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    got = json.loads((tmp_path / "ecos.json").read_text())
    assert got["version"].startswith("v0.7")
    # the .ssv values of every type were applied (mode 1 and seed 1 are not the FMUs' defaults)
    wanted = {f"{c}::{p}": v for c, params in system["parameters"].items() for p, _, v in params}
    assert {k: wanted[k] for k in got["held"]} == got["held"]

    ecos = np.array(got["rows"])
    names_ref, ref = rockiso_run(SCENARIO, tmp_path / "run", "jacobi", STOP)
    assert ecos.shape == (n + 1, len(names) + 1) and len(ref) == n + 1
    np.testing.assert_allclose(ecos[:, 0], ref[:, 0], rtol=0, atol=1e-12)
    ref_cols = ref[:, [names_ref.index(e) for e in system["outputs"]]]
    tol = np.array([TOL_EXTRAPOLATED if e == "isolator.phi_ddot" else TOL for e in system["outputs"]])
    err = np.abs(ecos[:, 1:] - ref_cols).max(axis=0)
    assert (err <= tol).all(), dict(zip(system["outputs"], err))
    assert np.ptp(ref_cols[:, system["outputs"].index("sensor.phi_measured")]) > 1e-2  # it moved
    # ... and it is Jacobi: Gauss-Seidel differs by far more
    names_gs, gs = rockiso_run(SCENARIO, tmp_path / "gs", "gauss-seidel", STOP)
    phi = system["outputs"].index("isolator.phi")
    assert np.abs(ecos[:, 1 + phi] - gs[:, names_gs.index("isolator.phi")]).max() > 1e-4


def test_ecospy_applies_no_ssv_value_unless_the_set_is_named(fmu_env, tmp_path):  # noqa: F811
    """Why the driver names the parameter set: ecos (src/ecos/simulation.cpp, init) applies a set
    only when one is named, and no name or layout of the export changes that. If a later ecospy
    applies the values by itself, this fails, and README/docs/scenarios.md must be updated."""
    archive, folder = export_scenario(SCENARIO, tmp_path)
    env = dict(os.environ, TMPDIR=str(tmp_path), ROCKISO_ECOS_PARAMETER_SET="", LD_LIBRARY_PATH=os.pathsep.join(
        p for p in (str(tbb_folder()), os.environ.get("LD_LIBRARY_PATH")) if p))
    proc = subprocess.run([sys.executable, str(DRIVER), str(archive), "0.01", "0.1", str(tmp_path / "e.json"),
                           "isolator::phi"], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    held = json.loads((tmp_path / "e.json").read_text())["held"]
    wanted = {f"{c}::{p}": v for c, params in read_exported(folder)["parameters"].items() for p, _, v in params}
    assert all(held[k] != wanted[k] for k in held), (held, {k: wanted[k] for k in held})
