"""``rockiso run``, ``export`` and ``list`` as a user meets them: files written, the printed summary,
one-line errors with no partial results, and the README's main command on a fresh clone."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim_helpers import SCENARIOS, copy_scenario, fmu_env, scenario_fmus  # noqa: F401
from rockiso.cli import main
from rockiso.engines import ENGINES
from rockiso.scenario import SSD_NAME, scenarios_dir

REPO = Path(__file__).resolve().parent.parent


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_run_writes_results_summary_and_plot(tmp_path, capsys, fmu_env):
    out = tmp_path / "res"
    code, stdout, _ = run_cli(capsys, "run", "paper-fig12", "--stop-time", "24", "--set", "isolator.k=150",
                              "--out", str(out))
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["plot.png", "results.csv", "summary.json"]
    res = read_csv(out / "results.csv")
    assert res.dtype.names[0] == "time" and "isolator.phi" in res.dtype.names
    assert res["time"][-1] == 24.0 and len(res) == 2401
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "paper-fig12" and summary["engine"] == "fmpy"
    assert "scenario paper-fig12" in stdout and "isolator.phi" in stdout and "reduction" in stdout
    # the --set took effect: k = 150 differs from the scenario's k = 200
    out200 = tmp_path / "res200"
    assert run_cli(capsys, "run", "paper-fig12", "--stop-time", "24", "--out", str(out200))[0] == 0
    assert not np.array_equal(read_csv(out200 / "results.csv")["isolator.phi"], res["isolator.phi"])


def test_a_very_short_run_plots_without_warnings(tmp_path, capsys, fmu_env, recwarn):
    assert run_cli(capsys, "run", "paper-T3-A3", "--stop-time", "0.05", "--out", str(tmp_path))[0] == 0
    assert (tmp_path / "plot.png").stat().st_size > 0
    assert [str(w.message) for w in recwarn] == []


def test_run_with_libcosim_and_gauss_seidel_and_step(tmp_path, capsys, fmu_env):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert run_cli(capsys, "run", "paper-T3-A3", "--stop-time", "2", "--engine", "libcosim", "--out", str(a))[0] == 0
    assert run_cli(capsys, "run", "paper-T3-A3", "--stop-time", "2", "--jacobi", "--out", str(b))[0] == 0
    ra, rb = read_csv(a / "results.csv"), read_csv(b / "results.csv")
    for name in ra.dtype.names:
        assert np.max(np.abs(ra[name] - rb[name])) <= 1e-12
    assert run_cli(capsys, "run", "paper-T3-A3", "--stop-time", "2", "--step", "0.005", "--gauss-seidel",
                   "--out", str(c))[0] == 0
    rc = read_csv(c / "results.csv")
    assert len(rc) == 401
    assert json.loads((c / "summary.json").read_text())["algorithm"] == "gauss-seidel"


def test_export_then_run_the_ssp_anywhere(tmp_path, capsys, fmu_env, monkeypatch):
    ssp = tmp_path / "fig12.ssp"
    code, stdout, _ = run_cli(capsys, "export", "paper-fig12", "--set", "isolator.k=120", "--stop-time", "6",
                              "--out", str(ssp))
    assert code == 0 and ssp.is_file() and "wrote" in stdout
    # the archive is self-contained: no FMU folder needed to run it
    monkeypatch.setenv("ROCKISO_FMU_DIR", str(tmp_path / "nothing-here"))
    out = tmp_path / "r"
    assert run_cli(capsys, "run", str(ssp), "--engine", "libcosim", "--out", str(out))[0] == 0
    res = read_csv(out / "results.csv")
    assert res["time"][-1] == 6.0
    assert not (tmp_path / "nothing-here").exists()


def test_list_prints_one_line_per_scenario(capsys):
    code, stdout, _ = run_cli(capsys, "list")
    assert code == 0
    lines = stdout.strip().splitlines()
    assert len(lines) == len(list(scenarios_dir().glob(f"*/{SSD_NAME}")))
    for name in SCENARIOS:
        assert sum(line.split()[0] == name for line in lines) == 1
    assert any("(default)" in line and line.startswith("sea-state-5") for line in lines)


ERRORS = {
    # case: (arguments, fragments expected in the one-line message)
    "unknown-scenario": (["run", "no-such-scenario"], ["unknown scenario 'no-such-scenario'", "sea-state-5"]),
    "bad-set-syntax": (["run", "paper-T3-A3", "--set", "isolator.k"], ["--set 'isolator.k'", "component.parameter=value"]),
    "unknown-component": (["run", "paper-T3-A3", "--set", "isolater.k=1"], ["unknown component 'isolater'", "wave, isolator, sensor"]),
    "unknown-parameter": (["run", "paper-T3-A3", "--set", "isolator.spring=1"], ["no parameter 'spring'", "QzsIsolator.fmu"]),
    "set-an-input": (["run", "paper-T3-A3", "--set", "isolator.theta=0.1"],
                     ["QzsIsolator.fmu (component 'isolator') has 'theta' as an input, not a parameter"]),
    "set-an-output": (["run", "paper-T3-A3", "--set", "sensor.phi_measured=0"], ["'phi_measured' as an output"]),
    "bad-value": (["run", "paper-T3-A3", "--set", "isolator.k=soft"], ["'soft' is not a finite number", "Real"]),
    "bad-integer": (["run", "paper-T3-A3", "--set", "wave.mode=1.5"], ["'1.5' is not an integer"]),
    "out-of-range": (["run", "paper-T3-A3", "--set", "isolator.k=-5"],
                     ["--set 'isolator.k=-5': k = -5.0 N/m is out of range: valid is 0 N/m <= k <= 1e+08 N/m",
                      "QzsIsolator.fmu, component 'isolator'"]),
    # Iz4 = 0 passes the modelDescription's min = 0; the FMU's own check (Iz4 > 0) rejects it
    "rejected-by-fmu": (["run", "paper-T3-A3", "--set", "isolator.Iz4=0"],
                        ["component 'isolator'", "Iz4 = 0.0 (--set isolator.Iz4=0)", "out of range"]),
    "off-grid-stop": (["run", "paper-T3-A3", "--stop-time", "1.234567"], ["not start time 0 s plus a whole number"]),
    "results-too-large": (["run", "paper-T3-A3", "--stop-time", "1e9"], ["--stop-time", "1e+11 steps, more than the limit of 1e+08 steps a run"]),
    "bad-step": (["run", "paper-T3-A3", "--step", "-1"], ["--step -1.0"]),
    "gauss-seidel-in-libcosim": (["run", "paper-T3-A3", "--engine", "libcosim", "--gauss-seidel"], ["Jacobi"]),
    "export-suffix": (["export", "paper-T3-A3", "--out", "x.zip"], ["must end in .ssp"]),
    "tolerance-without-auto": (["run", "paper-T3-A3", "--tolerance", "1e-5"],
                               ["--tolerance 1e-05: only with --step auto"]),
    "auto-on-libcosim": (["run", "paper-T3-A3", "--step", "auto", "--engine", "libcosim"],
                         ["--step auto runs on our master's Jacobi algorithm only"]),
    "bad-tolerance": (["run", "paper-T3-A3", "--step", "auto", "--tolerance", "0"],
                      ["--tolerance 0.0: valid is 1e-15 <= tolerance <= 1"]),
    "bad-output-interval": (["run", "paper-T3-A3", "--output-interval", "0.015"],
                            ["--output-interval 0.015: must be a whole number of communication steps"]),
}


@pytest.mark.parametrize("case", sorted(ERRORS))
def test_errors_are_one_line_with_no_partial_results(case, tmp_path, capsys, fmu_env):
    argv, fragments = ERRORS[case]
    out = tmp_path / "out"
    if argv[0] == "run":
        argv = argv + ["--stop-time", "1"] if "--stop-time" not in argv else argv
        argv = argv + ["--out", str(out)]
    code, stdout, stderr = run_cli(capsys, *argv)
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"rockiso {argv[0]}: error: ")
    for f in fragments:
        assert f in lines[0], f"{f!r} not in {lines[0]!r}"
    assert not out.exists() or list(out.iterdir()) == []


def test_malformed_and_missing_fmu_scenarios_on_the_command_line(tmp_path, capsys, fmu_env):
    bad = copy_scenario("paper-T3-A3", tmp_path)
    ssd = bad / SSD_NAME
    ssd.write_text(ssd.read_text().replace('source="resources/SeaWave.fmu"', 'source="resources/SeaWav.fmu"'))
    out = tmp_path / "out"
    code, _, stderr = run_cli(capsys, "run", str(bad), "--out", str(out))
    assert code == 2
    assert str(ssd) in stderr and "<ssd:Component name=\"wave\"" in stderr and "missing FMU" in stderr
    ssv = bad / "resources" / "isolator.ssv"  # a value the FMU rejects names the .ssv and its element
    ssv.write_text(ssv.read_text().replace('<ssv:Real value="200.0"/>', '<ssv:Real value="-200.0"/>'))
    ssd.write_text(ssd.read_text().replace('source="resources/SeaWav.fmu"', 'source="resources/SeaWave.fmu"'))
    code, _, stderr = run_cli(capsys, "run", str(bad), "--out", str(out))
    assert code == 2 and str(ssv) in stderr and '<ssv:Parameter name="k">' in stderr and "0 N/m <= k" in stderr
    ssd.write_text(ssd.read_text().replace("<ssd:Connections>", "<ssd:Connections><oops>"))
    code, _, stderr = run_cli(capsys, "run", str(bad), "--out", str(out))
    assert code == 2 and str(ssd) in stderr and "not well-formed" in stderr
    assert not out.exists()


def test_readme_main_command_on_a_fresh_clone(tmp_path):
    """``rockiso run`` with nothing prepared: a clean clone of the committed tree, installed from the
    clone (its own code, FMU sources and scenarios, not this working tree's), an empty FMU cache (the
    FMUs are built on the way), a new working folder."""
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    assert (clone / "scenarios" / "sea-state-5" / SSD_NAME).is_file()
    assert not list(clone.glob("scenarios/**/*.fmu"))
    lib = tmp_path / "lib"  # what a (non-editable) pip install of the clone puts in site-packages
    subprocess.run([sys.executable, "-c", "import sys, setuptools; sys.argv = ['setup.py', '-q', 'build_py', "
                    f"'--build-lib', {str(lib)!r}]; setuptools.setup()"], cwd=clone, check=True,
                   capture_output=True)
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROCKISO_")}
    env.update(PYTHONPATH=str(lib), ROCKISO_FMU_DIR=str(tmp_path / "fmus"),
               ROCKISO_CACHE=str(tmp_path / "cache"))  # a cold build cache too
    where = subprocess.run([sys.executable, "-c", "import rockiso.fmu_src as f, rockiso.scenario as s; "
                            "print(f.__file__); print(s.scenarios_dir())"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout.split()
    assert all(Path(w).is_relative_to(lib) for w in where), where  # the clone's code, not this tree's
    proc = subprocess.run([sys.executable, "-m", "rockiso", "run"], cwd=work, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "scenario sea-state-5" in proc.stdout and "isolator.phi" in proc.stdout
    assert "[" not in proc.stderr  # no progress bar when stderr is not a terminal
    out = work / "results" / "sea-state-5"
    assert sorted(p.name for p in out.iterdir()) == ["plot.png", "results.csv", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_time"] == 600.0
    assert 0.3 < summary["outputs"]["isolator.phi"]["rms_reduction"] < 1.0
    assert sorted(p.name for p in (tmp_path / "fmus").glob("*.fmu")) == ["QzsIsolator.fmu", "SeaWave.fmu",
                                                                        "TiltSensor.fmu"]
    print(proc.stdout)


def test_progress_bar_only_on_a_terminal(tmp_path, fmu_env):
    import pty

    master, slave = pty.openpty()
    try:
        proc = subprocess.run([sys.executable, "-m", "rockiso", "run", "paper-T3-A3", "--stop-time", "2",
                               "--out", str(tmp_path / "tty")], stdout=subprocess.PIPE, stderr=slave,
                              env=dict(os.environ), timeout=120)
        os.close(slave)
        slave = None
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
    finally:
        if slave is not None:
            os.close(slave)
        os.close(master)
    assert proc.returncode == 0
    shown = b"".join(chunks).decode()
    assert "\r[" in shown and "100.0% (200/200 steps)" in shown
    assert "%" not in proc.stdout.decode().split("\n")[0]  # the bar goes to stderr, not stdout


_INTERRUPT_CHILD = """
import os, signal, sys, threading
import rockiso.progress
from rockiso.cli import console

def printer(total, unit='steps'):
    started = []
    def show(n):
        if not started:  # stepping has begun: Ctrl-C 0.2 s later, most likely inside an FMU's Python code
            started.append(threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)))
            started[0].start()
    return show

rockiso.progress.progress_bar = printer
console()  # the console command's entry point, as `rockiso run` runs
"""


@pytest.mark.parametrize("engine", sorted(ENGINES))  # every engine in the registry
def test_ctrl_c_during_a_run_exits_cleanly(engine, tmp_path, fmu_env):
    """Ctrl-C in a run: 'interrupted', exit code 130, no result files, and no crash (a KeyboardInterrupt
    raised inside pythonfmu's Python code used to end in a segmentation fault at exit)."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", _INTERRUPT_CHILD, "run", "sea-state-5", "--engine", engine,
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == "rockiso run: interrupted"
    assert not out.exists()


def test_an_unwritable_out_fails_before_the_run_in_one_line(tmp_path, capsys, fmu_env):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    for argv in (["run", "paper-T3-A3", "--stop-time", "1", "--out", str(blocker / "sub")],
                 ["export", "paper-T3-A3", "--out", str(blocker / "x.ssp")]):
        code, stdout, stderr = run_cli(capsys, *argv)
        assert code == 2 and stdout == ""
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and f"--out {blocker}" in lines[0] and "is not a folder" in lines[0], lines


def test_list_shows_a_broken_scenario_among_the_others(tmp_path, capsys, monkeypatch):
    copy_scenario("paper-T3-A3", tmp_path)
    bad = copy_scenario("chirp", tmp_path)
    (bad / SSD_NAME).write_text("<oops")
    monkeypatch.setenv("ROCKISO_SCENARIOS", str(tmp_path))
    code, stdout, stderr = run_cli(capsys, "list")
    assert code == 2
    assert [line.split()[0] for line in stdout.splitlines()] == ["chirp", "paper-T3-A3"]
    assert "unreadable" in stdout.splitlines()[0]
    assert len(stderr.splitlines()) == 1 and "chirp" in stderr and "not well-formed" in stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.setenv("ROCKISO_SCENARIOS", str(empty))
    code, stdout, stderr = run_cli(capsys, "list")
    assert code == 2 and stdout == "" and stderr.strip() == f"rockiso list: error: no scenarios in {empty} " \
                                                            f"(no */SystemStructure.ssd)"


def test_run_warns_of_a_coupling_error_and_runs_an_auto_step(tmp_path, capsys, fmu_env):
    # the paper's 3 s period at a 0.5 s step: the isolator's extrapolated base angle is far off
    code, stdout, _ = run_cli(capsys, "run", "paper-T3-A3", "--stop-time", "12", "--step", "0.5",
                              "--out", str(tmp_path / "coarse"))
    assert code == 0
    warnings = [line for line in stdout.splitlines() if line.startswith("warning: coupling error")]
    assert len(warnings) == 1 and "try --step" in warnings[0]
    summary = json.loads((tmp_path / "coarse" / "summary.json").read_text())
    assert summary["coupling"]["connections"]["wave.theta -> isolator.theta"]["flagged"]
    code, stdout, _ = run_cli(capsys, "run", "paper-T3-A3", "--stop-time", "12", "--step", "auto",
                              "--tolerance", "1e-4", "--output-interval", "0.5", "--out", str(tmp_path / "auto"))
    assert code == 0 and "h = auto (" in stdout
    res = read_csv(tmp_path / "auto" / "results.csv")
    assert len(res) == 25 and res["time"][-1] == 12.0
    summary = json.loads((tmp_path / "auto" / "summary.json").read_text())
    assert summary["adaptive_step"]["tolerance"] == 1e-4 and summary["adaptive_step"]["smallest_step"] < 0.5
    code, _, _ = run_cli(capsys, "run", "paper-T3-A3", "--stop-time", "12", "--output-interval", "0.1",
                         "--out", str(tmp_path / "every"))
    assert code == 0 and len(read_csv(tmp_path / "every" / "results.csv")) == 121
