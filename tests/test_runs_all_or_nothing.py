"""A run's result set replaces --out whole or not at all; its
temporary folders go on SIGINT and SIGTERM, stale ones of killed runs are removed by the next run
(never one a live run holds); a full disk is one line; a second Ctrl-C does not end in a traceback."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cosim_helpers import fmu_env, probe_fmu, scenario_fmus, with_probe  # noqa: F401
from rockiso import files
from rockiso.engines import ENGINES
from rockiso.errors import RockisoError
from rockiso.run import prepare, run_to_folder

REPO = Path(__file__).resolve().parent.parent


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith((".part", ".lock")))


@pytest.fixture
def old_set(tmp_path, scenario_fmus):
    out = tmp_path / "out"
    run_to_folder(prepare("paper-T3-A3", stop_time=1.0, fmus=scenario_fmus), out)
    return out, _snapshot(out)


@pytest.mark.parametrize("exchange", [True, False])
def test_a_failing_rename_leaves_the_complete_old_set(exchange, old_set, scenario_fmus, monkeypatch):
    # When the last rename failed, results.csv was the new run's while summary.json and
    # plot.png were the old one's. Every rename of the swap is made to fail in turn.
    out, before = old_set
    new_bound = prepare("paper-T3-A3", stop_time=2.0, fmus=scenario_fmus)
    if not exchange:
        monkeypatch.setattr(files, "_exchange", lambda a, b: False)  # no renameat2: two renames
    real_replace = os.replace
    for failing in range(1, 4):
        calls = [0]

        def replace(a, b, _failing=failing):
            calls[0] += 1
            if calls[0] == _failing:
                raise OSError(5, "Input/output error", str(b))
            return real_replace(a, b)

        monkeypatch.setattr(os, "replace", replace)
        if exchange:
            monkeypatch.setattr(files, "_exchange",
                                lambda a, b: (_ for _ in ()).throw(OSError(5, "Input/output error", str(b))))
        try:
            run_to_folder(new_bound, out)
        except RockisoError as exc:
            assert "cannot write the results" in str(exc)
            assert _snapshot(out) == before, failing  # the complete old set
        else:
            now = _snapshot(out)  # or the complete new one
            assert now["results.csv"].count(b"\n") == 202 and b'"stop_time": 2.0' in now["summary.json"]
        monkeypatch.setattr(os, "replace", real_replace)
        assert _leftovers(out.parent) == [], failing
    monkeypatch.undo()
    run_to_folder(new_bound, out)
    assert _snapshot(out)["results.csv"].count(b"\n") == 202  # and then the new set, whole


def test_a_failure_while_writing_the_figures_leaves_the_old_set(old_set, scenario_fmus, monkeypatch):
    from rockiso.results import ResultsFile

    out, before = old_set
    monkeypatch.setattr(ResultsFile, "plot_png", lambda self: (_ for _ in ()).throw(OSError(28, "No space left on device")))
    with pytest.raises(RockisoError, match="No space left on device"):
        run_to_folder(prepare("paper-T3-A3", stop_time=2.0, fmus=scenario_fmus), out)
    assert _snapshot(out) == before and _leftovers(out.parent) == []


def test_out_holding_other_files_is_refused_before_the_run(tmp_path, scenario_fmus):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(RockisoError, match=r"holds other files than a result set \(notes.txt\)"):
        run_to_folder(prepare("paper-T3-A3", stop_time=1.0, fmus=scenario_fmus), out)
    assert (out / "notes.txt").read_text() == "keep me"


# ------------------------------------------------------------------------ signals and leftovers

_CHILD = textwrap.dedent("""
    import os, signal, sys, threading
    import rockiso.progress
    from rockiso.cli import console

    plan = [(float(d), getattr(signal, s)) for d, s in (x.split(":") for x in os.environ["SIGNALS"].split(","))]

    def printer(total, unit="steps"):
        started = []
        def show(n):
            if not started:  # stepping has begun
                for delay, sig in plan:
                    t = threading.Timer(delay, os.kill, (os.getpid(), sig))
                    t.daemon = True
                    t.start()
                started.append(1)
        return show

    rockiso.progress.progress_bar = printer
    sys.argv = ["rockiso"] + sys.argv[1:]
    console()
""")


def _run_child(tmp_path, signals_plan: str, *argv, tmpdir: Path | None = None, reuse: bool = True):
    tmpdir = tmpdir or tmp_path / "tmp"
    tmpdir.mkdir(exist_ok=True)
    env = dict(os.environ, SIGNALS=signals_plan, TMPDIR=str(tmpdir),
               ROCKISO_REUSE_FMUS="1" if reuse else "0")  # 0: the FMUs unpacked in TMPDIR per run
    return subprocess.run([sys.executable, "-c", _CHILD, *argv], capture_output=True, text=True,
                          env=env, timeout=300, cwd=tmp_path), tmpdir


@pytest.mark.parametrize("reuse", [False, True])
@pytest.mark.parametrize("sig, code, word", [("SIGINT", 130, "interrupted"), ("SIGTERM", 143, "terminated")])
def test_sigterm_cleans_up_as_sigint_does(sig, code, word, reuse, tmp_path, fmu_env):
    # SIGTERM left rockiso-run-* (2-5 MB) in $TMPDIR and .part files beside --out
    out = tmp_path / "out"
    proc, tmpdir = _run_child(tmp_path, f"0.2:{sig}", "run", "sea-state-5", "--out", str(out), reuse=reuse)
    assert proc.returncode == code, proc.stderr
    assert proc.stderr.strip() == f"rockiso run: {word}"
    assert list(tmpdir.iterdir()) == []
    assert not out.exists() and _leftovers(tmp_path) == []


@pytest.mark.parametrize("engine", sorted(ENGINES))  # every engine in the registry
def test_a_second_and_third_ctrl_c_during_cleanup_do_not_end_in_a_traceback(engine, tmp_path, fmu_env):
    # A double Ctrl-C was clean in 7 of 16 runs (measured: 10 of 16 with
    # libcosim, where the second one landed inside FMU code); later signals are now ignored
    out = tmp_path / "out"
    proc, tmpdir = _run_child(tmp_path, "0.2:SIGINT,0.21:SIGINT,0.25:SIGINT,0.3:SIGTERM", "run", "sea-state-5",
                              "--engine", engine, "--out", str(out))
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == "rockiso run: interrupted"
    assert list(tmpdir.iterdir()) == [] and not out.exists() and _leftovers(tmp_path) == []


def test_stale_temporaries_of_a_killed_run_are_removed_by_the_next_run(tmp_path, fmu_env, old_set):
    out, before = old_set
    # SIGKILL mid-run: nothing can clean up (the FMUs unpacked in TMPDIR for this run: reuse off)
    proc, tmpdir = _run_child(tmp_path, "0.3:SIGKILL", "run", "sea-state-5", "--out", str(out), reuse=False)
    assert proc.returncode == -signal.SIGKILL
    assert [p.name for p in tmpdir.iterdir() if p.name.startswith("rockiso-run-")]  # left behind
    assert any(n.endswith(".part") for n in _leftovers(out.parent))
    assert _snapshot(out) == before  # the old set is still whole
    # the next run removes them (their locks died with the killed process), with reuse on or off
    env = dict(os.environ, TMPDIR=str(tmpdir), ROCKISO_REUSE_FMUS="1")
    done = subprocess.run([sys.executable, "-m", "rockiso", "run", "paper-T3-A3", "--stop-time", "1",
                           "--out", str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert list(tmpdir.iterdir()) == [] and _leftovers(out.parent) == []


# ------------------------------------------------------------------------ a full disk

@pytest.fixture
def small_disk(tmp_path):
    """A 512 kB tmpfs (needs root and mount: skipped where the system has neither)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.mark.parametrize("engine, full, advice", [
    ("fmpy", "TMPDIR", "set TMPDIR"),              # ROCKISO_REUSE_FMUS=0: unpacked in TMPDIR per run
    ("fmpy", "ROCKISO_CACHE", "ROCKISO_CACHE"),  # reuse: the cache (built FMUs, unpacked ones) full
    ("libcosim", "TMPDIR", "set TMPDIR"),          # the scenario's .ssp, and libcosim's own unpacking
])
def test_a_full_tmpdir_is_one_line(engine, full, advice, small_disk, tmp_path, fmu_env):
    # A full $TMPDIR was a traceback (the FMUs are unpacked there: about 2 MB)
    env = dict(os.environ, ROCKISO_REUSE_FMUS="0" if full == "TMPDIR" else "1")
    env[full] = str(small_disk)
    proc = subprocess.run([sys.executable, "-m", "rockiso", "run", "paper-T3-A3", "--stop-time", "1",
                           "--engine", engine, "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], lines
    assert advice in lines[0] or (full == "ROCKISO_CACHE" and str(small_disk) in lines[0]), lines
    assert not (tmp_path / "out").exists()
    if full == "TMPDIR":
        assert list(small_disk.iterdir()) == []


def test_a_full_out_disk_is_one_line_and_leaves_nothing(small_disk, scenario_fmus, capsys, fmu_env):
    from rockiso.cli import main

    out = small_disk / "out"
    # up front: the CSV's size bound (600 s: 60001 rows) does not fit in 512 kB
    code = main(["run", "paper-T3-A3", "--stop-time", "600", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "MiB for the results on disk, more than the" in err[0], err
    # during the run: the disk fills while results.csv grows
    import rockiso.run as run_module

    filler = small_disk / "filler"
    filler.write_bytes(b"x" * 200_000)
    original = run_module.check_disk
    run_module.check_disk = lambda *a, **k: None
    try:
        code = main(["run", "paper-T3-A3", "--stop-time", "60", "--out", str(out)])
    finally:
        run_module.check_disk = original
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot write the results: No space left on device" in err[0], err
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler"]  # no staging, no .part, no out


def test_a_build_in_a_full_tmpdir_is_one_line(small_disk, tmp_path):
    # found when a run had to rebuild its FMUs with TMPDIR full: pythonfmu's traceback (11 lines)
    # instead of one line naming the folder
    env = dict(os.environ, TMPDIR=str(small_disk), ROCKISO_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-m", "rockiso", "build", "QzsIsolator", "--force",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], lines
    assert str(small_disk) in lines[0] and "TMPDIR" in lines[0], lines
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out" / "QzsIsolator.fmu").exists()
    assert list(small_disk.iterdir()) == []  # the build's temporary folder went with the failure


def test_a_nan_run_leaves_the_out_folder_as_it_was(tmp_path, scenario_fmus, probe_fmu, fmu_env):
    from rockiso.run import prepare, run_to_folder

    out = tmp_path / "out"
    run_to_folder(prepare("paper-T3-A3", stop_time=1.0, fmus=scenario_fmus), out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bound = prepare(with_probe(tmp_path, True), stop_time=2.0,
                    fmus={**scenario_fmus, "RockisoTestProbe": probe_fmu})
    with pytest.raises(RockisoError, match="output y became nan"):
        run_to_folder(bound, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "paper-T3-A3"]  # no staging left
