"""cofmpy 0.2 / cofmupy 1.0 (PyPI, made by others) as a host of the three FMUs, without patches.

cofmupy pins pythonfmu 0.6.3 and fmpy 0.3.20, so it runs in a venv of its own
(tests/venv_cache.py, made once into ``$ROCKISO_CACHE/venvs/cofmpy``) with only what it imports;
the FMUs are the session's build and the configuration is written from an exported scenario, as a
user would write it (cofmupy reads no SSP). What the tests show, against ``rockiso run``:

- **setReal on every start value.** cofmupy's ``Fmu2Handler._set_variable`` calls fmi2SetReal
  whatever the variable's type, so an Integer or Boolean parameter (the scenario's ``wave.mode``)
  is refused by the FMU with fmi2Error and a message, fmpy raises, and ``Coordinator.start``
  aborts: cofmupy cannot run a scenario that sets an Integer or Boolean parameter.
- **Gauss-Seidel whatever cosim_method says.** Given the Real parameters only (the others keep
  their start values), it runs; its master steps the FMUs in graph order and passes each one's
  outputs on at once, so "jacobi" (its default) and "gauss_seidel" give the same numbers, those of
  ``rockiso run --gauss-seidel``; ``cosim_method`` acts only inside an algebraic loop.
- **Its results are one step late and one step long.** ``get_results()`` labels the outputs
  after the step from t to t + h with t; and ``run_simulation(h, stop)`` loops while the
  accumulated ``t += h`` is below ``stop``, one step more than stop / h for h = 0.01.
- **The host's pythonfmu serves the FMUs' code** when the host imported it first (pythonfmu puts
  the FMU's resources first on ``sys.path``, but a module already imported is not imported again):
  the slaves then run on pythonfmu 0.6.3, with the same results bit for bit.
"""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from cosim_helpers import export_scenario, read_exported, rockiso_run, scenario_fmus  # noqa: F401
from venv_cache import cached_venv

HERE = Path(__file__).resolve().parent
DRIVER = HERE / "python_hosts" / "cofmupy_driver.py"
# a sea state: its wave mode (an Integer) is the FMU's default, so without the Integer and Boolean
# values cofmupy cannot set only the seeds and use_rate_inputs differ from the scenario
SCENARIO, STOP = "sea-state-7", 3.0
# cofmupy's own pins (its metadata) for what it imports; it is installed without its other
# dependencies (streamlit, pyarrow, scikit-learn, flask...: 950 MB, none imported by a co-simulation)
COFMUPY = [["--no-deps", "cofmpy==0.2.0", "cofmupy==1.0.0"],
           ["fmpy==0.3.20", "pythonfmu==0.6.3", "networkx==3.2.1", "numpy", "scipy", "pandas",
            "matplotlib", "plotly", "confluent-kafka"]]
# cofmupy's t += h gives communication points an ulp off ours (t0 + n h); isolator.phi_ddot comes
# from the extrapolated base motion, which amplifies that (as in test_interop_container.py)
TOL, TOL_EXTRAPOLATED = 1e-12, 5e-10


@pytest.fixture(scope="session")
def cofmupy_python():
    return cached_venv("cofmpy", COFMUPY)


@pytest.fixture(scope="module")
def module_fmu_env(scenario_fmus):  # noqa: F811
    """fmu_env for the whole module: export and ``rockiso run`` use the session's build."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROCKISO_FMU_DIR", str(Path(next(iter(scenario_fmus.values()))).parent))
        yield


@pytest.fixture(scope="module")
def exported(module_fmu_env, tmp_path_factory):
    return read_exported(export_scenario(SCENARIO, tmp_path_factory.mktemp("export"))[1])


def config(system: dict, types=("Real", "Integer", "Boolean")) -> dict:
    """cofmupy's configuration of an exported scenario: its FMUs (in the SSD's order), the .ssv
    values of the given SSP types as ``initialization``, its connections."""
    return {
        "fmus": [{"id": name, "path": str(fmu),
                  "initialization": {p: v for p, kind, v in system["parameters"][name] if kind in types}}
                 for name, fmu in system["components"].items()],
        "connections": [{"source": {"id": se, "variable": sc}, "target": [{"id": ee, "variable": ec}]}
                        for se, sc, ee, ec in system["connections"]],
    }


def run_cofmupy(python: Path, cfg: dict, step: float, work: Path, *flags: str):
    work.mkdir(exist_ok=True)
    (work / "config.json").write_text(json.dumps(cfg, indent=1))
    # cofmupy unpacks each FMU into a temporary folder it never removes: keep them in ``work``
    env = dict(os.environ, TMPDIR=str(work))
    proc = subprocess.run([str(python), str(DRIVER), str(work / "config.json"), repr(step), repr(STOP),
                           str(work / "out.json"), *flags], capture_output=True, text=True,
                          timeout=600, cwd=work, env=env)
    return proc, (json.loads((work / "out.json").read_text()) if proc.returncode == 0 else None)


def test_cofmupy_sets_integer_and_boolean_start_values_with_set_real_and_aborts(
        cofmupy_python, exported, tmp_path):
    proc, _ = run_cofmupy(cofmupy_python, config(exported), exported["step"], tmp_path / "full")
    assert proc.returncode != 0
    text = proc.stdout + proc.stderr
    # the first start value that is not a Real, in cofmupy's order (the configuration's)
    comp, name, kind, value = next((c, p, k, v) for c, params in exported["parameters"].items()
                                   for p, k, v in params if k != "Real")
    fmu = exported["components"][comp].name
    article = "an" if kind[0] in "AEIOU" else "a"
    # the FMU's answer, passed to fmpy's logger although cofmupy instantiates with logging off
    assert (f"fmi2SetReal on {name} = {float(value)!r}: {name} is {article} {kind} variable "
            f"(fmi2Set{kind} and fmi2Get{kind} are its calls)") in text, text[-3000:]
    assert f"'{fmu}'" in text  # cofmupy names the instance after the file
    # cofmupy's call, and how it ends: fmpy raises on fmi2Error and nothing catches it
    assert "in _set_variable\n    self.fmu.setReal([variable.valueReference], value)" in text
    assert "in initialize_values_from_config" in text and "in start" in text
    assert text.rstrip().endswith("FMICallException: fmi2SetReal failed with status 3 (error).")


@pytest.fixture(scope="module")
def real_only_run(cofmupy_python, exported, tmp_path_factory):
    """cofmupy with the Real parameters only, "jacobi" and "gauss_seidel" in one process; and
    ``rockiso run`` of the same scenario with the other parameters at the FMUs' start values."""
    tmp_path = tmp_path_factory.mktemp("cofmupy")
    cfg = dict(config(exported, types=("Real",)), methods=["jacobi", "gauss_seidel"])
    proc, out = run_cofmupy(cofmupy_python, cfg, exported["step"], tmp_path / "real")
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    starts = {}
    for comp, params in exported["parameters"].items():
        md = read_model_description(str(exported["components"][comp]))
        start = {v.name: v.start for v in md.modelVariables}
        starts.update({f"{comp}.{p}": start[p] for p, kind, _ in params if kind != "Real"})
    assert starts  # the scenario does set Integer or Boolean parameters
    refs = {alg: rockiso_run(SCENARIO, tmp_path / alg, alg, STOP, starts)
            for alg in ("gauss-seidel", "jacobi")}
    return out, refs


def test_cofmupy_runs_gauss_seidel_even_when_set_to_jacobi(exported, real_only_run):
    out, refs = real_only_run
    step, n = exported["step"], int(round(STOP / exported["step"]))
    runs = out["runs"]
    assert runs["jacobi"] == runs["gauss_seidel"]  # bit for bit: no loop, so no difference
    got = runs["jacobi"]

    # run_simulation: while t < stop: step, t += h
    t, steps = 0.0, 0
    while t < STOP:
        t, steps = t + step, steps + 1
    assert steps == n + 1 == len(got["time"])  # 301 steps for 3 s of 0.01 s
    # row i is labelled with the step's start time, and holds the outputs at its end
    names, gs = refs["gauss-seidel"]
    np.testing.assert_allclose(got["time"][:n], gs[:n, 0], rtol=0, atol=1e-12)
    exposed = [e for e in exported["outputs"] if e in got]
    assert len(exposed) == len(exported["outputs"])
    mine = np.column_stack([got[e][:n] for e in exposed])
    ref = gs[1:n + 1, [names.index(e) for e in exposed]]
    tol = np.array([TOL_EXTRAPOLATED if e == "isolator.phi_ddot" else TOL for e in exposed])
    err = np.abs(mine - ref).max(axis=0)
    assert (err <= tol).all(), dict(zip(exposed, err))
    phi = exposed.index("isolator.phi")
    swing = np.ptp(ref[:, phi])
    assert swing > 1e-4 and np.ptp(ref[:, exposed.index("sensor.phi_measured")]) > 1e-4  # it moved

    # ... and not Jacobi's (the isolator would see the wave's outputs of the step before): at the
    # start of the ramp the difference is about 1 % of phi's swing, 1e8 times the tolerance
    jnames, jac = refs["jacobi"]
    assert np.abs(mine[:, phi] - jac[1:n + 1, jnames.index("isolator.phi")]).max() > 1e-3 * swing
    # ... nor the same outputs labelled with the time they belong to
    assert np.abs(mine[:, phi] - gs[:n, names.index("isolator.phi")]).max() > 1e-3 * swing


def test_a_host_that_imported_pythonfmu_063_serves_it_to_the_fmus(cofmupy_python, exported,
                                                                  real_only_run, tmp_path):
    out, _ = real_only_run
    # alone, the FMUs' Python code imports the pythonfmu 0.7.0 that each FMU carries
    assert out["pythonfmu"]["version"] == "0.7.0"
    assert Path(out["pythonfmu"]["file"]).parts[-3:] == ("resources", "pythonfmu", "__init__.py")
    cfg = dict(config(exported, types=("Real",)), methods=["jacobi"])
    proc, pre = run_cofmupy(cofmupy_python, cfg, exported["step"], tmp_path / "pre",
                            "--import-pythonfmu-first")
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    assert pre["pythonfmu"]["version"] == "0.6.3"
    assert "site-packages" in Path(pre["pythonfmu"]["file"]).parts
    assert pre["runs"]["jacobi"] == out["runs"]["jacobi"]  # bit for bit
