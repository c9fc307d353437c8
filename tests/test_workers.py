"""The worker processes of ``sweep``, ``frf`` and ``calibrate`` (rockiso.workers):
no worker outlives its parent however the parent dies, no traceback at any moment of Ctrl-C or
SIGTERM, exit codes 130 and 143, and every temporary item removed on the way out (or by the next run
when the parent was killed with SIGKILL).

Real commands as subprocesses, each with a TMPDIR of its own (so "nothing left" is an empty folder).
Signals are sent when a condition holds (the worker processes exist; a worker's temporary folder has
appeared; a case is in sweep.csv), never after a fixed sleep; every wait has a generous bound."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

pytestmark = pytest.mark.slow

STOP = 72.0  # s of paper-fig12 per sweep case: about half a second each


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


def _wait_for(predicate, what: str, timeout: float = 180.0, every: float = 0.02):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _alive(procs) -> list[psutil.Process]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def _workers(pid: int) -> list[psutil.Process]:
    """The spawned worker processes under ``pid`` (not multiprocessing's resource tracker)."""
    out = []
    for p in _descendants(pid):
        try:
            cmd = " ".join(p.cmdline())
        except psutil.Error:
            continue
        if "spawn_main" in cmd:
            out.append(p)
    return out


def _commands(fmu_dir, out: Path) -> dict[str, list[str]]:
    """A long and a short form of each command (the short one is "the next run")."""
    frf = ["frf", "--model", "reduced", "--amplitude", "2", "--eq18", "0.3", "--f-min", "0.5",
           "--f-max", "1.0", "--fmu-dir", str(fmu_dir)]
    cal = ["calibrate", "--params", "c_paper", "--target", "experiment", "--workers", "2"]
    sweep = ["sweep", "paper-fig12", "--stop-time", str(STOP), "--workers", "2", "--fmu-dir", str(fmu_dir)]
    ens = ["--duration", "60", "--workers", "2", "--fmu-dir", str(fmu_dir)]
    table = out.parent / "scatter.csv"
    table.write_text("Hs [m] \\ Tz [s],6,7\n1.5,10,20\n2.5,30,40\n")
    op = ["operability", "--limit", "phi_mpm_deg=3", "--scatter", str(table), "--run-duration", "60", *ens]
    return {
        "operability": (op + ["--seeds", "4", "--out", str(out)], op + ["--seeds", "1", "--out", str(out) + "-next"]),
        "assess": (["assess", *ens, "--seeds", "12", "--out", str(out)],
                   ["assess", *ens, "--seeds", "1", "--out", str(out) + "-next"]),
        "design": (["design", *ens, "--vary", "isolator.c_t=0.003:0.03:6", "--seeds", "2", "--out", str(out)],
                   ["design", *ens, "--vary", "isolator.c_t=0.003,0.01", "--seeds", "1", "--out", str(out) + "-next"]),
        "frf": (frf + ["--points", "60", "--out", str(out)], frf + ["--points", "2", "--out", str(out) + "-next"]),
        "calibrate": (cal + ["--periods", "40", "--out", str(out)],
                      cal + ["--periods", "8", "--out", str(out) + "-next"]),
        "sweep": (sweep + ["--param", "isolator.k=100:400:8", "--out", str(out)],
                  sweep + ["--param", "isolator.k=100,200", "--out", str(out) + "-next"]),
    }


def _start(tmp_path: Path, argv: list[str], tmpdir: Path, script: str | None = None) -> subprocess.Popen:
    env = dict(os.environ, TMPDIR=str(tmpdir))
    head = [sys.executable, "-c", script] if script else [sys.executable, "-m", "rockiso"]
    # stderr to a file, not a pipe: a worker that outlives its parent would hold a pipe open
    with open(tmp_path / "stderr.txt", "w") as err:
        p = subprocess.Popen(head + argv, stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=tmp_path,
                             start_new_session=True)
    p.stderr_path = tmp_path / "stderr.txt"
    return p


def _fmu_loaded(pid: int, model: str = "QzsIsolator") -> bool:
    """Whether a worker under ``pid`` has loaded ``model``'s FMU binary (it is stepping it)."""
    for w in _workers(pid):
        try:
            if any(model in m.path for m in w.memory_maps()):
                return True
        except psutil.Error:
            continue
    return False


def _busy(command: str, tmpdir: Path, out: Path, pid: int):
    """A condition that holds once the command's workers are doing its work (not just starting)."""
    if command == "frf":  # its FMUs come from the engine's reuse (the cache): nothing in TMPDIR
        return lambda: _fmu_loaded(pid)
    if command in ("sweep", "assess", "design", "operability"):
        return lambda: (out / "sweep.csv").is_file() and len((out / "sweep.csv").read_text().splitlines()) >= 2
    return None  # calibrate: its workers hold no file; started is all a test can see


def _finish(p: subprocess.Popen, procs) -> str:
    """The command's stderr once it has ended; every process it started must be gone (bounded)."""
    try:
        p.wait(timeout=180)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    try:
        _wait_for(lambda: not _alive(procs), "every worker process to leave with its parent", timeout=60)
    finally:
        for q in _alive(procs):  # never leave one behind for the next test
            q.kill()
    return p.stderr_path.read_text()


@pytest.mark.parametrize("command", ["frf", "calibrate", "sweep"])
def test_a_parent_killed_with_sigkill_leaves_no_process_and_the_next_run_no_temporary_item(
        command, fmu_dir, tmp_path):
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    out = tmp_path / "out"
    long, short = _commands(fmu_dir, out)[command]
    p = _start(tmp_path, long, tmpdir)
    _wait_for(lambda: len(_workers(p.pid)) >= 2, "two worker processes")
    busy = _busy(command, tmpdir, out, p.pid)
    if busy is not None:
        _wait_for(busy, "the workers at work")
    procs = _descendants(p.pid)  # the workers and multiprocessing's resource tracker
    assert procs
    p.kill()
    _finish(p, procs)
    # the next run of the same command removes whatever the killed one left in TMPDIR
    done = subprocess.run([sys.executable, "-m", "rockiso", *short], capture_output=True, text=True,
                          env=dict(os.environ, TMPDIR=str(tmpdir)), cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmpdir.iterdir()) == []


_WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("command, moment", [("frf", "starting"), ("frf", "busy"), ("calibrate", "starting"),
                                             ("sweep", "starting"), ("sweep", "busy"), ("assess", "busy"),
                                             ("design", "busy"), ("operability", "busy")])
def test_a_signal_at_any_moment_stops_cleanly_with_its_exit_code(command, moment, sig, fmu_dir, tmp_path):
    """SIGINT as a terminal sends it (to the whole process group: the workers get it too), SIGTERM
    to the parent only; "starting": as soon as a worker process exists (still importing), "busy": once
    the workers are at work. No traceback, 130 or 143, no process and no temporary item left."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    out = tmp_path / "out"
    long, _ = _commands(fmu_dir, out)[command]
    p = _start(tmp_path, long, tmpdir)
    _wait_for(lambda: _workers(p.pid), "a worker process")
    if moment == "busy":
        _wait_for(_busy(command, tmpdir, out, p.pid), "the workers at work")
    procs = _descendants(p.pid)
    if sig == signal.SIGINT:
        os.killpg(p.pid, signal.SIGINT)
    else:
        p.send_signal(signal.SIGTERM)
    err = _finish(p, procs)
    assert "Traceback" not in err and "Error" not in err, err
    assert p.returncode == (130 if sig == signal.SIGINT else 143), err
    assert err.strip().splitlines()[-1].startswith(f"rockiso {command}: "), err
    if command in ("sweep", "assess", "design", "operability") and moment == "busy":  # where the cases are
        assert err.strip().splitlines()[-1].startswith(f"rockiso {command}: {_WORDS[sig]}: "), err
        assert "run the same command again" in err.strip().splitlines()[-1], err
    elif command != "sweep":
        assert err.strip().splitlines()[-1] == f"rockiso {command}: {_WORDS[sig]}", err
    assert sorted(p.name for p in tmpdir.iterdir()) == []


# a signal at a precise point of the code: the child sends it to itself from a patched function
_SELF_SIGNAL = textwrap.dedent("""
    import os, signal, sys
    import multiprocessing.util
    import rockiso.cli as cli

    where, sig = sys.argv[1], getattr(signal, sys.argv[2])
    if where == "parser":  # while the command line is read (the command modules are imported)
        build = cli.build_parser
        def build_parser():
            os.kill(os.getpid(), sig)
            return build()
        cli.build_parser = build_parser
    else:  # a worker process has just been started, before it got its start-up data
        spawn = multiprocessing.util.spawnv_passfds
        def spawnv_passfds(*a, **k):
            pid = spawn(*a, **k)
            os.kill(os.getpid(), sig)
            return pid
        multiprocessing.util.spawnv_passfds = spawnv_passfds
    sys.argv[1:] = sys.argv[3:]
    cli.console()
""")


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("where, command", [("parser", "run"), ("spawn", "sweep"), ("spawn", "frf")])
def test_a_signal_at_a_precise_point_of_the_start_up(where, command, sig, fmu_dir, tmp_path):
    """Ctrl-C in the first second of ``run`` (the parser) gave a KeyboardInterrupt
    traceback; SIGTERM to ``sweep`` as a worker started gave an UnpicklingError traceback from it."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    out = tmp_path / "out"
    argv = {"run": ["run", "paper-T3-A3", "--out", str(out)]}.get(command) or _commands(fmu_dir, out)[command][0]
    p = _start(tmp_path, [where, sig, *argv], tmpdir, script=_SELF_SIGNAL)
    _wait_for(lambda: p.poll() is not None or _descendants(p.pid), "the command to start", timeout=60)
    procs = _descendants(p.pid)
    err = _finish(p, procs)
    # the workers started before the signal are gone too (found by their TMPDIR: an orphan is no
    # longer the command's child)
    assert "Traceback" not in err and "Error" not in err, err
    assert p.returncode == (130 if sig == "SIGINT" else 143), err
    assert err.strip().splitlines()[-1].startswith(f"rockiso {command}: " if where != "parser" else "rockiso"), err
    assert sorted(p.name for p in tmpdir.iterdir()) == []
    assert _wait_for(lambda: not _orphans(tmpdir), "the orphaned workers to leave", timeout=60)


def _orphans(tmpdir: Path) -> list[psutil.Process]:
    """Live worker processes started with this TMPDIR (found without their parent)."""
    out = []
    for q in psutil.process_iter():
        try:
            if "spawn_main" in " ".join(q.cmdline()) and q.environ().get("TMPDIR") == str(tmpdir) \
                    and q.status() != psutil.STATUS_ZOMBIE:
                out.append(q)
        except psutil.Error:
            pass
    return out


def test_a_sweep_on_a_local_dask_cluster_leaves_nothing_in_tmpdir(fmu_dir, tmp_path):
    """Dask's workers put dask-scratch-space/ into $TMPDIR and never remove it; it goes into a locked
    temporary folder of the sweep's, removed at its end (and by the next run after a kill)."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    r = subprocess.run([sys.executable, "-m", "rockiso", "sweep", "paper-T3-A3", "--param", "isolator.k=150,250",
                        "--stop-time", "1", "--executor", "dask", "--workers", "1", "--fmu-dir", str(fmu_dir),
                        "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, TMPDIR=str(tmpdir)), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmpdir.iterdir()) == []
