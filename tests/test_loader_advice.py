"""The native loader's advice, followed literally in a fresh venv, gives a working FMU for each of
the three, and on the oldest Python the loader accepts (3.8) where one is installed.

The loader, given no usable Python, says: install numpy and scipy into a Python ("pythonfmu deploy
-f <Model>.fmu run by that Python") and set ROCKISO_PYTHON to its executable. So, per FMU: a new
venv (of Python 3.8 when ``python3.8`` or ``$ROCKISO_PYTHON38`` is found, else of this Python's
base), where the loader refuses the venv's Python and gives that advice; ``pip install pythonfmu``
and ``pythonfmu deploy -f <Model>.fmu`` in it (which installs the FMU's requirements.txt); then the
C host (no Python on PATH) with ROCKISO_PYTHON set to the venv runs the FMU with fmpy's outputs to
1e-12 (a 3.8 venv gets older numpy and scipy wheels: their last bits may differ).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from test_native_host import host, host_args, no_python_env, outputs, run_fmpy, run_host, unpacked, uri_forms  # noqa: F401
from venv_cache import OFFLINE

pytestmark = pytest.mark.slow


def python38() -> str | None:
    """The executable of a Python 3.8 on this machine, or None."""
    given = os.environ.get("ROCKISO_PYTHON38") or shutil.which("python3.8")
    if not given:
        return None
    proc = subprocess.run([given, "-c", "import sys; print(sys.version_info[:2] == (3, 8), sys.executable)"],
                          capture_output=True, text=True, timeout=60)  # a pyenv shim is a script: ask it
    ok, _, exe = proc.stdout.strip().partition(" ")
    return exe if proc.returncode == 0 and ok == "True" else None


def _pip(python: Path, *args: str) -> None:
    proc = subprocess.run([str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check", *args],
                          capture_output=True, text=True, timeout=1200)
    if proc.returncode != 0:
        text = proc.stdout + proc.stderr
        if any(word in text for word in OFFLINE):
            pytest.skip(f"PyPI is unreachable (pip install {' '.join(args)}): {text.strip().splitlines()[-1]}")
        pytest.fail(f"pip install {' '.join(args)} failed:\n{text[-3000:]}")


@pytest.mark.parametrize("name", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_the_loaders_advice_followed_literally_gives_a_working_fmu(name, host, unpacked, built_fmus, tmp_path):  # noqa: F811
    base = python38() or getattr(sys, "_base_executable", sys.executable)
    venv = tmp_path / "fresh venv"
    subprocess.run([base, "-m", "venv", str(venv)], check=True, capture_output=True, timeout=300)
    python = venv / "bin" / "python"
    folder = unpacked[name]
    args = host_args(folder, name, uri_forms(folder / "resources")[0], 100)
    env = no_python_env(tmp_path, ROCKISO_PYTHON=str(python))

    proc = run_host(host, args, env)  # the fresh venv has no numpy: refused, with the advice
    assert proc.returncode == 4, proc.stderr
    assert f"pythonfmu deploy -f {name}.fmu" in proc.stderr and "No module named" in proc.stderr

    _pip(python, "pythonfmu==0.7.0")
    deploy = subprocess.run([str(venv / "bin" / "pythonfmu"), "deploy", "-f", str(built_fmus[name])],
                            capture_output=True, text=True, timeout=1200)
    if deploy.returncode != 0 and any(word in deploy.stdout + deploy.stderr for word in OFFLINE):
        pytest.skip(f"PyPI is unreachable (pythonfmu deploy): {deploy.stderr.strip().splitlines()[-1]}")
    assert deploy.returncode == 0, deploy.stdout + deploy.stderr

    proc = run_host(host, args, env)
    assert proc.returncode == 0, proc.stderr
    ref = run_fmpy(folder, name)[:100]
    assert np.ptp(ref[:, 1]) > 1e-4
    np.testing.assert_allclose(outputs(proc), ref, rtol=0, atol=1e-12)
    version = subprocess.run([str(python), "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                             capture_output=True, text=True).stdout.strip()
    assert version == ("3.8" if python38() else "%d.%d" % sys.version_info[:2])
