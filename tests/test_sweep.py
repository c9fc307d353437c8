"""Sweeps: the local process pool and a real Dask cluster on loopback, against the monolithic
reference, and the error cases."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from rockiso.errors import RockisoError
from rockiso.models.excitation import Harmonic
from rockiso.models.qzs_dynamics import FullMechanism, half_peak_to_peak, simulate
from rockiso.models.qzs_params import IsolatorParameters
from cosim_helpers import sweep
from rockiso.run import prepare
from rockiso.sweep import BatchOptions, make_cases, parse_axis, run_sweep

STOP = 72.0  # 3 ramp periods + 3 periods of the paper-fig12 scenario (T = 12 s, 8 deg)
KS = ("100", "400")


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


@pytest.fixture(scope="module")
def local_sweep(fmu_dir):
    return run_sweep(prepare("paper-fig12", stop_time=STOP, fmu_dir=fmu_dir), [parse_axis("isolator.k=" + ",".join(KS))],
                     options=BatchOptions(workers=2))


def _physics(rows):
    return [{k: v for k, v in r.items() if k != "us_per_step"} for r in rows]


def test_sweep_matches_the_monolithic_reference(local_sweep):
    assert [r["isolator.k"] for r in local_sweep.rows] == list(KS)
    assert not local_sweep.failed
    for r in local_sweep.rows:
        ref = simulate(FullMechanism(IsolatorParameters(k=float(r["isolator.k"]))),
                       Harmonic(math.radians(8), 12.0, ramp_time=36.0), STOP, dt_out=0.01,
                       rtol=1e-11, atol=1e-13)
        amp = half_peak_to_peak(ref.window(STOP / 2).phi)  # the summary's steady window: 2nd half
        assert r["isolator.phi:steady_amplitude"] == pytest.approx(amp, abs=1e-6)
        assert r["wave.theta:steady_amplitude"] == pytest.approx(math.radians(8), rel=1e-9)
    # k changes the output (slightly: docs/derivation.md section 5 finds < 0.1 deg over k = 100..400)
    a = [r["isolator.phi:steady_amplitude"] for r in local_sweep.rows]
    assert 0 < abs(a[1] - a[0]) < math.radians(0.1)


def test_dask_local_cluster_gives_the_same_table(local_sweep, fmu_dir):
    res = sweep("paper-fig12", [parse_axis("isolator.k=" + ",".join(KS))], stop_time=STOP,
                executor="dask", workers=2, fmu_dir=fmu_dir)
    assert res.executor == "dask"
    assert _physics(res.rows) == _physics(local_sweep.rows)


def test_dask_scheduler_address(local_sweep, fmu_dir):
    # a scheduler and two worker processes on loopback, reached by address as a remote cluster is
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        res = sweep("paper-fig12", [parse_axis("isolator.k=" + ",".join(KS))], stop_time=STOP,
                    executor="dask", scheduler=cluster.scheduler_address, fmu_dir=fmu_dir)
    assert _physics(res.rows) == _physics(local_sweep.rows)


def test_written_files_and_plot(local_sweep, tmp_path):
    paths = local_sweep.write(tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["sweep.csv", "sweep.json", "sweep.png"]
    rows = list(csv.DictReader(paths["sweep.csv"].open()))
    assert [r["isolator.k"] for r in rows] == ["100.0", "400.0"] and rows[0]["case"] == "0"
    assert float(rows[1]["isolator.phi:reduction"]) == local_sweep.rows[1]["isolator.phi:reduction"]
    assert paths["sweep.png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    t = local_sweep.table
    assert t["isolator.k"].tolist() == [100.0, 400.0]


def test_axes_and_cases():
    a = parse_axis("isolator.k=100:400:4")
    assert [float(v) for v in a.values] == [100.0, 200.0, 300.0, 400.0]
    b = parse_axis("isolator.c=5, 10")
    assert make_cases([a, b]) == [{"isolator.k": k, "isolator.c": c} for k in a.values for c in b.values]
    assert len(make_cases([parse_axis("wave.Hs=1,2"), parse_axis("wave.Tp=7,9")], "zip")) == 2


@pytest.mark.parametrize("text, message", [
    ("isolator.k", "expected component.parameter=v1,v2,..."),
    ("k=1,2", "expected component.parameter=v1,v2,..."),
    ("isolator.k=", "no values"),
    ("isolator.k=1:2", "a range is start:stop:count"),
    ("isolator.k=1:2:0", "count = '0' is invalid: valid is a whole number >= 1"),
    ("isolator.k=a:2:3", "'a' is not a finite number"),
    ("isolator.k=nan:2:3", "'nan' is not a finite number"),
])
def test_bad_axes(text, message):
    with pytest.raises(RockisoError, match=message.replace("(", r"\(").replace(".", r"\.")):
        parse_axis(text)


def test_bad_sweeps_fail_before_running(fmu_dir):
    with pytest.raises(RockisoError, match="unknown component 'isolatr'"):
        sweep("paper-fig12", [parse_axis("isolatr.k=1,2")], fmu_dir=fmu_dir)
    with pytest.raises(RockisoError, match="has no parameter 'kk'"):
        sweep("paper-fig12", [parse_axis("isolator.kk=1,2")], fmu_dir=fmu_dir)
    with pytest.raises(RockisoError, match=r"k = -5.0 N/m is out of range: valid is 0 N/m <= k <= 1e\+08 N/m"):
        sweep("paper-fig12", [parse_axis("isolator.k=100,-5")], fmu_dir=fmu_dir)
    with pytest.raises(RockisoError, match="'stiff' is"):
        sweep("paper-fig12", [parse_axis("isolator.k=100,stiff")], fmu_dir=fmu_dir)
    with pytest.raises(RockisoError, match="--zip needs axes of equal length"):
        sweep("paper-fig12", [parse_axis("isolator.k=1,2"), parse_axis("isolator.c=1")], mode="zip",
              fmu_dir=fmu_dir)


def test_a_failing_case_is_recorded_and_the_others_run(fmu_dir, tmp_path):
    # Iz4 = 0 passes the modelDescription's min (0), so only the FMU (Iz4 > 0) rejects it, in the worker
    res = sweep("paper-fig12", [parse_axis("isolator.Iz4=0.0196,0")], stop_time=2.0, workers=2,
                fmu_dir=fmu_dir)
    ok, bad = res.rows
    assert ok["error"] == "" and "isolator.phi:steady_amplitude" in ok
    assert "Iz4 = 0.0" in bad["error"] and "out of range" in bad["error"]
    assert [r["case"] for r in res.failed] == [1]
    res.write(tmp_path)
    assert "out of range" in (tmp_path / "sweep.csv").read_text()


def test_cli_sweep(tmp_path, fmu_dir):
    import subprocess
    import sys

    out = tmp_path / "cli"
    r = subprocess.run([sys.executable, "-m", "rockiso", "sweep", "paper-fig12", "--param",
                        "isolator.k=100,400", "--stop-time", "24", "--workers", "2", "--fmu-dir",
                        str(fmu_dir), "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "2 cases" in r.stdout and "isolator.phi:reduction" in r.stdout
    assert (out / "sweep.png").is_file()
    r = subprocess.run([sys.executable, "-m", "rockiso", "sweep", "paper-fig12", "--param", "isolator.kk=1",
                        "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "bad")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "has no parameter 'kk'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()
