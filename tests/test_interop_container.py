"""fmu-manipulation-toolbox (PyPI, made by others) builds a container FMU of the three FMUs from an
exported scenario; the container, itself a native FMI host of the three, runs in fmpy and in our C
host (no preload, no Python on PATH) and matches ``rockiso run``: its parallel schedule our Jacobi,
its ``sequential`` one our Gauss-Seidel.

The container's SSP reader takes only the routing and ignores ``.ssv`` bindings, so the test turns
the exported SSP into the toolbox's JSON description itself: FMUs in dependency order, the SSD's
connections as links, the ``.ssv`` values as start values, every output exposed as
``component.variable``.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from cosim_helpers import export_scenario, fmu_env, read_exported, scenario_fmus  # noqa: F401
from cosim_helpers import rockiso_run as run_scenario
from test_native_host import AWKWARD, host, no_python_env, outputs, run_host, uri_forms  # noqa: F401

SCENARIO, STOP = "paper-T3-A15", 3.0
TOL_EXTRAPOLATED = 5e-10


def _exported(tmp_path: Path) -> Path:
    return export_scenario(SCENARIO, tmp_path)[1]


def container_spec(ssp: Path, sequential: bool) -> tuple[dict, float, list[str]]:
    """The toolbox's JSON for the exported scenario, its step size and the exposed outputs."""
    system = read_exported(ssp)
    fmu_of = {name: path.name for name, path in system["components"].items()}
    starts = [[fmu_of[name], p, value] for name, params in system["parameters"].items()
              for p, _, value in params]
    exposed = system["outputs"]
    links = [[fmu_of[se], sc, fmu_of[ee], ec] for se, sc, ee, ec in system["connections"]]
    spec = {"name": "rockiso_container.fmu", "step_size": system["step"], "sequential": sequential,
            "auto_link": False, "auto_input": False, "auto_output": False,
            "fmu": list(fmu_of.values()),  # the SSD's order: wave, isolator, sensor (dependencies)
            "link": links, "start": starts,
            "output": [[fmu_of[e.split(".")[0]], e.split(".")[1], e] for e in exposed]}
    return spec, system["step"], exposed


def build_container(ssp: Path, work: Path, sequential: bool):
    spec, step, exposed = container_spec(ssp, sequential)
    work.mkdir()
    for fmu in spec["fmu"]:
        shutil.copy(ssp / "resources" / fmu, work / fmu)
    (work / "spec.json").write_text(json.dumps(spec, indent=1))
    tool = Path(sys.executable).with_name("fmucontainer")
    proc = subprocess.run([str(tool), "-container", "spec.json", "-fmu-directory", str(work)],
                          cwd=work, capture_output=True, text=True, timeout=300)
    fmu = work / spec["name"]
    assert proc.returncode == 0 and fmu.is_file(), proc.stdout + proc.stderr
    return fmu, step, exposed


def rockiso_run(tmp_path: Path, algorithm: str) -> np.ndarray:
    return run_scenario(SCENARIO, tmp_path / f"run-{algorithm}", algorithm, STOP)


def fmpy_run(fmu: Path, step: float, exposed: list[str], out: Path) -> np.ndarray:
    """simulate_fmu in a Python process of its own, as a user would run it. (In this process, after
    the engine's runs, fmpy's C logging proxy crashes on the container's first message: fmpy keeps a
    callback from an earlier FMU.)"""
    script = ("import sys, numpy as np; from fmpy import simulate_fmu\n"
              "fmu, step, stop, out, *names = sys.argv[1:]\n"
              "r = simulate_fmu(fmu, stop_time=float(stop), output_interval=float(step), output=names)\n"
              "np.save(out, np.column_stack([r[n] for n in names]))\n")
    proc = subprocess.run([sys.executable, "-c", script, str(fmu), repr(step), repr(STOP), str(out),
                           *exposed], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(out)


@pytest.mark.parametrize("sequential, algorithm", [(False, "jacobi"), (True, "gauss-seidel")])
def test_container_matches_rockiso_run_in_fmpy_and_a_native_host(fmu_env, host, tmp_path,  # noqa: F811
                                                                  sequential, algorithm):
    ssp = _exported(tmp_path)
    fmu, step, exposed = build_container(ssp, tmp_path / "container", sequential)
    names, ref = rockiso_run(tmp_path, algorithm)
    ref_cols = ref[:, [names.index(e) for e in exposed]]
    n = int(round(STOP / step))
    assert len(ref) == n + 1

    got = fmpy_run(fmu, step, exposed, tmp_path / "fmpy.npy")
    assert got.shape == ref_cols.shape
    # The container steps its FMUs on t += h, our master on t0 + n h: the communication points
    # differ by an ulp, and so do theta (a closed form of t) and the inputs. isolator.phi_ddot is the
    # acceleration at the end of the step from the base motion *extrapolated* by the quintic Hermite
    # fit, whose top coefficient divides input differences by H^5: 1e-16 in theta becomes ~1e-10
    # (measured 1.2e-10). Every other output agrees to 1e-12.
    tol = np.array([TOL_EXTRAPOLATED if e == "isolator.phi_ddot" else 1e-12 for e in exposed])
    assert (np.abs(got - ref_cols).max(axis=0) <= tol).all(), np.abs(got - ref_cols).max(axis=0)
    assert np.ptp(ref_cols[:, exposed.index("sensor.phi_measured")]) > 1e-3

    # the same container in the C host, unpacked under an awkward folder
    folder = tmp_path / AWKWARD / "container"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    for so in folder.rglob("*.so"):
        so.chmod(0o755)
    md = read_model_description(str(folder))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    name = md.coSimulation.modelIdentifier
    args = [str(folder / "binaries" / "linux64" / f"{name}.so"), name, md.guid,
            uri_forms(folder / "resources")[0], str(n), repr(step), "0", "1",
            "out=" + ",".join(str(vr[e]) for e in exposed)]
    proc = run_host(host, args, no_python_env(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    native = outputs(proc)
    np.testing.assert_allclose(native[:, 1:], got[1:], rtol=0, atol=1e-12)  # the same container
