"""``rockiso build`` on a machine without a C compiler: it says so in one line and falls back to
pythonfmu's plain binary, which fmpy still runs; that build and a loader build are cached apart
(neither is ever handed out for the other), with a private ``ROCKISO_CACHE``.

The compiler is made unavailable as a user's machine would lack it: PATH holding no cc, gcc or
clang and CC unset; or CC naming a file that does not exist.
"""
from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

MODEL = "SeaWave"  # the quickest to build; the fallback is the same for every FMU
WARNING = (f"rockiso build: warning: no C compiler found ({{why}}): {MODEL}.fmu has pythonfmu's plain "
           f"linux64 binary, which only Python hosts (fmpy, libcosimpy) can load; install gcc (or fix "
           f"CC) and build again to get the native loader")


def build(out: Path, env: dict) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "rockiso", "build", "--out", str(out), MODEL],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc


def linux_binaries(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {n.rsplit("/", 1)[1]: z.read(n) for n in z.namelist() if n.startswith("binaries/linux64/")}


def fmpy_outputs(fmu: Path) -> np.ndarray:
    """simulate_fmu in a process of its own, as a user would run it."""
    script = ("import sys, numpy as np; from fmpy import simulate_fmu\n"
              "def log(env, name, status, category, message):\n"
              "    if b'communication step runs' in message: print(message.decode())\n"
              "r = simulate_fmu(sys.argv[1], stop_time=2.0, output_interval=0.01, debug_logging=True, logger=log, "
              "start_values={'mode': 1, 'amplitude': 0.2}, output=['theta', 'theta_dot'])\n"
              "np.save(sys.argv[2], np.column_stack([r['time'], r['theta'], r['theta_dot']]))\n")
    out = fmu.with_suffix(".npy")
    proc = subprocess.run([sys.executable, "-c", script, str(fmu), str(out)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(out), proc.stdout


def test_build_without_a_compiler_warns_falls_back_and_keeps_its_own_cache_entry(tmp_path):
    cache = tmp_path / "cache"
    (tmp_path / "no-compiler-bin").mkdir()
    base = {k: v for k, v in os.environ.items() if k != "CC"}
    base["ROCKISO_CACHE"] = str(cache)
    no_compiler = dict(base, PATH=str(tmp_path / "no-compiler-bin"))
    missing_cc = dict(base, CC=str(tmp_path / "no-such-cc"))

    # a loader build first: nothing to warn about
    proc = build(tmp_path / "loader", base)
    assert "warning" not in proc.stderr
    loader = linux_binaries(tmp_path / "loader" / f"{MODEL}.fmu")
    assert set(loader) == {f"{MODEL}.so", f"{MODEL}.pythonfmu.so", f"{MODEL}.startlock.so", f"{MODEL}.python"}

    # no compiler on PATH: one line, and pythonfmu's own binary as <model>.so; the loader build in
    # the cache is not handed out
    proc = build(tmp_path / "plain", no_compiler)
    assert proc.stderr.splitlines() == [WARNING.format(why="none of cc, gcc, clang on PATH")]
    assert "(cached)" not in proc.stdout
    plain = linux_binaries(tmp_path / "plain" / f"{MODEL}.fmu")
    assert plain == {f"{MODEL}.so": loader[f"{MODEL}.pythonfmu.so"]}
    entries = sorted((cache / "fmu").glob(f"{MODEL}-*.fmu"))
    assert len(entries) == 2  # same sources, two keys
    assert sorted(len(linux_binaries(e)) for e in entries) == [1, 4]

    # CC naming a missing file: the plain build again, from the cache, and still said
    proc = build(tmp_path / "plain-cc", missing_cc)
    assert proc.stdout.strip().endswith("(cached)")
    assert proc.stderr.splitlines() == [WARNING.format(
        why=f"CC={missing_cc['CC']}: {missing_cc['CC']} is not an executable file or on PATH")]
    assert linux_binaries(tmp_path / "plain-cc" / f"{MODEL}.fmu") == plain

    # with the compiler back, the loader build again (cached), never the plain one
    proc = build(tmp_path / "loader-again", base)
    assert proc.stdout.strip().endswith("(cached)") and "warning" not in proc.stderr
    assert linux_binaries(tmp_path / "loader-again" / f"{MODEL}.fmu") == loader
    assert len(list((cache / "fmu").glob(f"{MODEL}-*.fmu"))) == 2

    # the plain FMU runs in fmpy (a Python host) and gives the loader FMU's outputs
    # and says that its step runs in Python (the loader FMU's runs compiled, to the same numbers)
    (got, said), (ref, said_ref) = fmpy_outputs(tmp_path / "plain" / f"{MODEL}.fmu"), \
        fmpy_outputs(tmp_path / "loader" / f"{MODEL}.fmu")
    assert got.shape == ref.shape == (201, 3) and np.ptp(got[:, 1]) > 1e-3
    np.testing.assert_array_equal(got, ref)
    assert "the communication step runs in Python (the FMU's binary is pythonfmu's own: it was built without a C compiler)" in said, said
    assert "the communication step runs compiled (sea_step.c in the FMU's binary)" in said_ref, said_ref
