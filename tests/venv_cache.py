"""Virtual environments for tools that cannot share the test venv, cached in ``$ROCKISO_CACHE/venvs``.

:func:`cached_venv` builds a venv once and reuses it while it is complete and was made from the
same specification. A build goes into a temporary folder beside the target and takes the target's
name only when it is complete (a ``rockiso-venv.json`` marker written last, then one rename), so a
build that is killed never leaves a half venv to be reused; a file lock makes concurrent pytest
workers build it once. The venv is used only through ``bin/python -m ...`` (never its scripts,
whose ``#!`` lines name the temporary folder), which finds its ``site-packages`` from its own place.
"""
from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from rockiso.paths import cache_root

MARKER = "rockiso-venv.json"
# pip's words when it cannot reach the index (then the test is skipped, not failed)
OFFLINE = ("NewConnectionError", "Temporary failure in name resolution", "Network is unreachable",
           "Failed to establish a new connection", "ConnectTimeoutError", "ProxyError")


def cached_venv(name: str, installs: list[list[str]], timeout: float = 1200) -> Path:
    """The Python of the venv ``$ROCKISO_CACHE/venvs/<name>``, made from this interpreter's base
    Python by running ``pip install -q`` once per list of arguments in ``installs``. Skips the
    calling test when PyPI cannot be reached; fails on any other pip error."""
    spec = {"python": sys.version, "base": getattr(sys, "_base_executable", sys.executable),
            "installs": installs}
    root = cache_root() / "venvs"
    root.mkdir(parents=True, exist_ok=True)
    target = root / name
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if _complete(target, spec):
            return target / "bin" / "python"
        for stale in root.glob(f".{name}-*.part"):  # left by a killed build (we hold the lock)
            shutil.rmtree(stale, ignore_errors=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}-", suffix=".part", dir=root))
        tmp.chmod(0o755)  # mkdtemp makes it private; a venv is not
        try:
            subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp)], check=True,
                           capture_output=True, text=True, timeout=300)
            for args in installs:
                # this venv's pip installs into the new one (--python): no ensurepip, no 2nd pip
                cmd = [sys.executable, "-m", "pip", "--python", str(tmp / "bin" / "python"),
                       "install", "-q", "--disable-pip-version-check", *args]
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
                if proc.returncode != 0:
                    text = proc.stdout + proc.stderr
                    if any(word in text for word in OFFLINE):
                        pytest.skip(f"PyPI is unreachable, so the {name} venv cannot be made "
                                    f"(pip install {' '.join(args)}): {text.strip().splitlines()[-1]}")
                    pytest.fail(f"pip install {' '.join(args)} into the {name} venv failed:\n{text[-4000:]}")
            (tmp / MARKER).write_text(json.dumps(spec, indent=1))
            if target.exists():
                shutil.rmtree(target)  # an older specification, or incomplete
            os.rename(tmp, target)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return target / "bin" / "python"


def _complete(target: Path, spec: dict) -> bool:
    try:
        return json.loads((target / MARKER).read_text()) == spec and (target / "bin" / "python").exists()
    except (OSError, ValueError):
        return False
