"""Sweeps that keep their work: checks before the first case, sweep.csv kept case by case,
resume, retries of cases whose worker died (a local pool worker and a Dask worker killed with SIGKILL),
an unreachable scheduler, no worker at all. Real processes only: the sweep as a subprocess, a Dask
scheduler and two workers on 127.0.0.1, kills decided by what the sweep and the scheduler report, with
bounded waits (never a sleep that decides the outcome)."""
from __future__ import annotations

import csv
import json
import multiprocessing
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from cosim_helpers import scenario_fmus, sweep  # noqa: F401
from rockiso.errors import RockisoError
from rockiso.run import run_scenario
from rockiso.scenario import scenarios_dir
from rockiso.sweep import METRICS, parse_axis

STOP = 72.0  # s: 7200 steps of paper-fig12, about half a second a case


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


def _serial(ks, stop, fmus) -> list[dict]:
    """The figures of each case run one after the other in this process: the reference."""
    rows = []
    for k in ks:
        s = run_scenario("paper-fig12", stop_time=stop, sets=[f"isolator.k={k}"], fmus=fmus).summary()
        rows.append({f"{o}:{m}": f[m] for o, f in s["outputs"].items() for m in METRICS if f.get(m) is not None})
    return rows


def _csv_rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _figures(row: dict) -> dict:
    """A sweep.csv row's figures as floats (not us_per_step, which is a timing)."""
    return {k: float(v) for k, v in row.items() if ":" in k and v != ""}


def _wait_for(predicate, what: str, timeout: float = 180.0, every: float = 0.02):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def _data_rows(path: Path) -> int:
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except OSError:
        return 0


def _sweep_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "rockiso", "sweep", *map(str, args)]


# --------------------------------------------------------------------------- checked up front

def test_bad_out_and_metric_are_refused_before_any_case_runs(fmu_dir, tmp_path):
    events = []
    axes = [parse_axis("isolator.k=100,400")]
    afile = tmp_path / "a-file"
    afile.write_text("x")
    (tmp_path / "has-folder" / "sweep.csv").mkdir(parents=True)
    bad = {
        "out": (dict(out=afile), f"--out {afile}: exists and is not a folder"),
        "out-under-a-file": (dict(out=afile / "sub"), f"--out {afile / 'sub'}: {afile} exists and is not a folder"),
        "csv-is-a-folder": (dict(out=tmp_path / "has-folder"), "sweep.csv is a folder"),
        "figure": (dict(metric="isolator.phi:amplitude"),
                   "--metric 'isolator.phi:amplitude': 'amplitude' is not a figure of isolator.phi (valid: "
                   "steady_amplitude, steady_rms, rms, peak, reduction, rms_reduction)"),
        "output": (dict(metric="isolator.theta:rms"), "'isolator.theta' is not an output of the scenario"),
        "no-reduction": (dict(metric="wave.theta:reduction"), "'reduction' is not a figure of wave.theta"),
        "no-colon": (dict(metric="reduction"), "a metric is OUTPUT:FIGURE, e.g. wave.theta:steady_amplitude"),
        "timeout": (dict(worker_timeout=0), "--worker-timeout 0: valid is a number of seconds, 0 < S <= 86400"),
    }
    for case, (kw, message) in bad.items():
        kw = {"out": tmp_path / f"out-{case}", **kw}
        with pytest.raises(RockisoError) as exc:
            sweep("paper-fig12", axes, stop_time=1.0, fmu_dir=fmu_dir, on_event=events.append, **kw)
        assert message in str(exc.value), (case, str(exc.value))
        assert "\n" not in str(exc.value)
    assert events == []  # no worker took a case
    assert not any(p.name.startswith("out-") for p in tmp_path.iterdir())


def test_cli_bad_metric_is_one_line_and_writes_nothing(fmu_dir, tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(_sweep_cmd("paper-fig12", "--param", "isolator.k=100,400", "--metric", "isolator.phi:x",
                                  "--fmu-dir", fmu_dir, "--out", out), capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "--metric 'isolator.phi:x'" in r.stderr
    assert not out.exists()


def test_an_unreachable_scheduler_is_one_line(fmu_dir, tmp_path):
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"}
    r = subprocess.run(_sweep_cmd("paper-fig12", "--param", "isolator.k=100,400", "--executor", "dask",
                                  "--scheduler", f"tcp://127.0.0.1:{port}", "--fmu-dir", fmu_dir, "--out", out),
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"rockiso sweep: error: --scheduler tcp://127.0.0.1:{port}: cannot reach the "
                               f"Dask scheduler within 1 s")
    assert not out.exists()


def test_no_worker_alive_stops_the_sweep_and_keeps_what_it_has(fmu_dir, tmp_path):
    from distributed import LocalCluster

    out = tmp_path / "out"
    with LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=":0") as cluster:
        with pytest.raises(RockisoError) as exc:
            sweep("paper-fig12", [parse_axis("isolator.k=100,400")], stop_time=1.0, executor="dask",
                  scheduler=cluster.scheduler_address, fmu_dir=fmu_dir, out=out, worker_timeout=2)
    assert str(exc.value) == (f"no Dask worker alive for 2 s: stopped with 0 of 2 cases done "
                              f"({out / 'sweep.csv'}; run the same command again to resume)")
    assert (out / "sweep.csv").read_text() == "case,isolator.k,figures,check,error\n"
    assert json.loads((out / "sweep.json").read_text())["definition"]["axes"] == {"isolator.k": ["100", "400"]}


# ---------------------------------------------------------------------------- lost workers

def test_a_killed_pool_worker_loses_only_its_case(fmu_dir, scenario_fmus):
    """SIGKILL to the worker process as it takes a case (the sweep reports which process took it):
    case 0 is killed once and then runs on another worker, case 1 is killed both times and is recorded
    as failed; neither stops the other."""
    kills: dict[int, int] = {}

    def kill_on_start(event):
        if event.kind == "started" and (event.case == 1 or event.attempt == 1):
            kills[event.case] = kills.get(event.case, 0) + 1
            os.kill(event.pid, signal.SIGKILL)

    events = []
    res = sweep("paper-fig12", [parse_axis("isolator.k=100,400")], stop_time=STOP, workers=2,
                fmu_dir=fmu_dir, on_event=lambda e: (events.append(e), kill_on_start(e)))
    assert kills == {0: 1, 1: 2}
    assert sorted(res.info["retried"]) == [0, 1]
    ok, lost = res.rows
    assert ok["error"] == ""
    assert {k: v for k, v in ok.items() if ":" in k} == _serial(["100"], STOP, scenario_fmus)[0]
    assert lost["error"].startswith("WorkerLost: its worker process (pid ") and "killed by SIGKILL" in lost["error"]
    assert [e.kind for e in events if e.case == 1] == ["started", "retry", "started", "failed"]
    # the pool is gone with the sweep
    assert [p for p in multiprocessing.active_children() if p.name == "rockiso-sweep-worker"] == []


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_to_the_same_csv(fmu_dir, tmp_path):
    """A 6-case pool sweep killed with SIGKILL, resumed and interrupted with SIGINT, resumed again,
    ends with the sweep.csv of an uninterrupted run (timings aside)."""
    args = ["paper-fig12", "--param", "isolator.k=100:400:6", "--stop-time", STOP, "--workers", 2,
            "--fmu-dir", fmu_dir]
    whole = tmp_path / "whole"
    r = subprocess.run(_sweep_cmd(*args, "--out", whole), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "resumed"
    csv_path = out / "sweep.csv"

    # 1. SIGKILL once a case is in sweep.csv: the file stays a valid CSV of the finished cases, and the
    #    workers leave with their sweep
    p = subprocess.Popen(_sweep_cmd(*args, "--out", out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True)
    _wait_for(lambda: _data_rows(csv_path) >= 1, "the first finished case")
    workers = psutil.Process(p.pid).children(recursive=True)
    p.kill()
    p.wait(60)
    first = _csv_rows(csv_path)
    assert 1 <= len(first) < 6 and all(r["error"] == "" for r in first)
    _wait_for(lambda: not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE],
              "the orphaned workers to leave", timeout=60)

    # 2. resume, then Ctrl-C once one more case is in: exit 130 with where the work is
    p = subprocess.Popen(_sweep_cmd(*args, "--out", out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True)
    _wait_for(lambda: _data_rows(csv_path) > len(first), "one more finished case")
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert f"resuming: {len(first)} of 6 cases are done in {csv_path}" in err
    second = _csv_rows(csv_path)
    assert len(first) < len(second) < 6, (len(first), len(second))
    assert f"interrupted: {len(second)} of 6 cases are in {csv_path}; run the same command again" in err

    # 3. resume to the end: only the missing cases run
    r = subprocess.run(_sweep_cmd(*args, "--out", out), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"resuming: {len(second)} of 6 cases are done in {csv_path}; running the other {6 - len(second)}" in r.stderr
    a, b = _csv_rows(whole / "sweep.csv"), _csv_rows(csv_path)
    assert list(a[0]) == list(b[0])  # the same columns
    timing = ("us_per_step", "check")  # the check covers the row's cells, its timing too
    assert [{k: v for k, v in r.items() if k not in timing} for r in a] == \
           [{k: v for k, v in r.items() if k not in timing} for r in b]
    assert json.loads((out / "sweep.json").read_text())["complete"] is True


def test_resume_runs_only_missing_or_failed_cases_and_refuses_another_sweep(fmu_dir, tmp_path):
    out = tmp_path / "out"
    kw = dict(stop_time=1.0, workers=1, fmu_dir=fmu_dir, out=out)
    # Iz4 = 0 passes the modelDescription's min (Iz4 > 0 is open), so only the FMU rejects it, in the worker
    first = sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0")], **kw)
    assert [bool(r["error"]) for r in first.rows] == [False, True]
    events = []
    again = sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0")], on_event=events.append, **kw)
    assert [e.case for e in events if e.kind == "started"] == [1]  # the failed case only
    assert [e.message for e in events if e.kind == "resumed"] == [
        f"resuming: 1 of 2 cases are done in {out / 'sweep.csv'}; running the other 1"]
    assert again.rows[0] == first.rows[0]
    # another definition in the same folder is refused, not mixed
    with pytest.raises(RockisoError) as exc:
        sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0.03")], **kw)
    assert str(exc.value) == (f"--out {out}: its sweep.csv is of another sweep (its axes are isolator.Iz4=0.0196,0, "
                              f"this sweep's isolator.Iz4=0.0196,0.03): use --restart to replace it, or another --out")
    with pytest.raises(RockisoError, match=r"its scenario differs \(content, parameters, --set, --stop-time"):
        sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0")], **{**kw, "stop_time": 2.0})
    # --restart replaces it
    new = sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0.03")], restart=True, **kw)
    assert not new.failed and [r["isolator.Iz4"] for r in _csv_rows(out / "sweep.csv")] == ["0.0196", "0.03"]
    # two sweeps never write into one folder at once; a killed sweep's temporary files are cleaned up
    from rockiso.sweep.store import lock_out as _lock_out
    held = _lock_out(out)
    with pytest.raises(RockisoError, match=f"--out {out}: another sweep is writing there"):
        sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0.03")], **kw)
    held.close()
    (out / ".sweep.csv.0123456789ab.part").write_text("case,")
    sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0.03")], **kw)
    assert not list(out.glob("*.part")) and not list(out.glob(".*.part"))
    # a sweep.csv without its sweep.json cannot be told apart: refused
    (out / "sweep.json").unlink()
    with pytest.raises(RockisoError, match="not a sweep's folder: it holds sweep.csv, sweep.png but no sweep.json of a sweep"):
        sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0.03")], **kw)


def test_a_dask_worker_killed_mid_sweep(fmu_dir, scenario_fmus, tmp_path):
    """A scheduler and two workers on 127.0.0.1, started as a cluster is (allowed-failures 0, so that
    the scheduler gives up on a task at its first lost worker: KilledWorker), the workers in another
    folder than the sweep, which names its scenario by a relative path. One worker is killed with
    SIGKILL while the scheduler says it is running a case: the sweep completes, every row equal to the
    serial run."""
    from distributed import Client

    for d in ("sched", "workers", "sweep", "wtmp"):
        (tmp_path / d).mkdir()
    shutil.copytree(scenarios_dir() / "paper-fig12", tmp_path / "sweep" / "fig12")
    sched_file = tmp_path / "sched" / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0", "TMPDIR": str(tmp_path / "wtmp")}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                              cwd=tmp_path / "sched", env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        _wait_for(lambda: sched_file.is_file() and sched_file.stat().st_size > 0, "the scheduler", 120, 0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                 "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(tmp_path / "wtmp")],
                cwd=tmp_path / "workers", env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            pids = client.run(os.getpid)
            ks = ["100", "200", "300", "400"]
            sweep = subprocess.Popen(_sweep_cmd("./fig12", "--param", "isolator.k=" + ",".join(ks), "--stop-time",
                                                STOP, "--executor", "dask", "--scheduler", address, "--fmu-dir",
                                                fmu_dir, "--out", "out"),
                                     cwd=tmp_path / "sweep", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

            def busy_worker():
                return next((w for w, keys in client.processing().items()
                             if any(str(k).startswith("rockiso-case-") for k in keys)), None)
            victim = _wait_for(busy_worker, "a worker running a case", 180, 0.01)
            os.kill(pids[victim], signal.SIGKILL)
            out, err = sweep.communicate(timeout=600)
        assert sweep.returncode == 0, err
        assert "KilledWorker" in err and "running it once more" in err, err
        rows = _csv_rows(tmp_path / "sweep" / "out" / "sweep.csv")
        assert [r["isolator.k"] for r in rows] == [repr(float(k)) for k in ks]
        assert all(r["error"] == "" for r in rows)
        assert [_figures(r) for r in rows] == _serial(ks, STOP, scenario_fmus)
    finally:
        for p in procs:
            p.kill()
            p.wait(30)
