"""QzsIsolator.fmu imported by a native (C) FMI 2.0 host, as a system tool would, against fmpy.

pythonfmu's binary is not linked to libpython: a native host must load it globally first (README,
"Using the FMUs in other tools"). The host here is ``native_host/fmi2_host.c``, compiled with the
machine's C compiler against the FMI 2 headers that fmpy ships.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

HERE = Path(__file__).resolve().parent
STEPS, H, A, T = 500, 0.01, math.radians(10), 3.0


def _libpython() -> Path | None:
    name = sysconfig.get_config_var("LDLIBRARY") or ""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for candidate in (Path(libdir) / (name + ".1.0"), Path(libdir) / name):
        if candidate.suffix != ".a" and candidate.is_file():
            return candidate
    return None


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler on this machine")
    import fmpy

    include = Path(fmpy.__file__).parent / "c-code"
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run([cc, "-O2", "-o", str(exe), str(HERE / "native_host" / "fmi2_host.c"), f"-I{include}",
                    "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return exe


def _vrs(md):
    return {v.name: v.valueReference for v in md.modelVariables}


def _run_native(host, fmu: Path, tmp_path: Path, *extra: str):
    lib = _libpython()
    if lib is None:
        pytest.skip("this Python has no shared libpython to preload")
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    unzip = Path(extract(str(fmu), unzipdir=str(tmp_path / "unzipped"))).resolve()
    env = dict(os.environ, LD_PRELOAD=str(lib),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    env.pop("PYTHONHOME", None)
    args = [str(host), str(unzip), "QzsIsolator", md.guid, str(STEPS), repr(H), repr(A), repr(T),
            *(str(vr[n]) for n in ("theta", "theta_dot", "theta_ddot", "phi", "use_rate_inputs")), *extra]
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=300), vr


def _run_fmpy(fmu: Path) -> np.ndarray:
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="QzsIsolator",
                  instanceName="ref")
    s.instantiate()
    s.setBoolean([vr["use_rate_inputs"]], [True])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    w, out = 2 * math.pi / T, []
    for n in range(STEPS):
        t = n * H
        s.setReal([vr["theta"], vr["theta_dot"], vr["theta_ddot"]],
                  [A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)])
        s.doStep(t, H)
        out.append(s.getReal([vr["phi"]])[0])
    s.terminate()
    s.freeInstance()
    return np.array(out)


def test_native_host_runs_the_fmu_like_fmpy(host, built_fmus, tmp_path):
    fmu = built_fmus["QzsIsolator"]
    proc, _ = _run_native(host, fmu, tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = np.loadtxt(proc.stdout.splitlines())
    assert data.shape == (STEPS, 2)
    assert data[-1, 0] == pytest.approx(STEPS * H)
    ref = _run_fmpy(fmu)
    assert np.max(np.abs(data[:, 1] - ref)) == 0.0  # the same code on the same inputs: bit-identical
    assert np.max(np.abs(ref)) > 1e-3  # and it moved


def test_native_host_gets_a_clear_rejection(host, built_fmus, tmp_path):
    fmu = built_fmus["QzsIsolator"]
    md = read_model_description(str(fmu))
    proc, vr = _run_native(host, fmu, tmp_path, str(_vrs(md)["k"]), "-5")
    # fmi2SetReal of k = -5 is refused with a non-OK status and a message; the host goes on
    first = proc.stdout.splitlines()[0]
    assert first.startswith("rejected ") and int(first.split()[1]) >= 3  # fmi2Error or fmi2Fatal
    assert "k = -5.0 N/m is out of range: valid is k >= 0 N/m" in proc.stderr
    assert proc.returncode >= 0, proc.stderr  # ended by itself, not by a signal: the host never crashes
