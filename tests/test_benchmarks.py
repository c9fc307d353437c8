"""The benchmark command runs (tiny counts, no timing asserted: speed is for benchmarks, not tests)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "bench.py"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One ``bench.py --quick`` run: (its JSON on stdout, the report, the --save file)."""
    tmp = tmp_path_factory.mktemp("bench")
    out, saved = tmp / "README.md", tmp / "figures.json"
    r = subprocess.run([sys.executable, str(BENCH), "--quick", "--out", str(out), "--json", "--save", str(saved)],
                       capture_output=True, text=True, timeout=600, env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), out, saved


def test_benchmark_command_runs_and_writes_its_report(quick_run):
    res, out, saved = quick_run
    assert json.loads(saved.read_text()) == res
    assert res["machine"]["cores"] >= 1 and res["machine"]["cpu"]
    for row in res["equal_accuracy"]:
        assert row["cosim"]["error"] <= row["tolerance"] >= row["monolithic"]["error"]
        assert row["cosim"]["seconds"] > 0 and row["monolithic"]["seconds"] > 0
        assert row["cosim"]["nfev"] > 0 and row["monolithic"]["nfev"] > 0
    assert res["setup"]["fresh"] > 0 and res["setup"]["reuse"] > 0
    if res["engines"] is not None:
        assert res["engines"]["fmpy"] > 0 and res["engines"]["libcosim"] > 0
        assert res["engines"]["fmpy_python_loop"] > 0 and res["engines"]["compiled_loop"] is True
    assert res["sweep"]["T1"] > 0 and res["sweep"]["T2"] > 0 and res["sweep"]["machine_efficiency"] > 0
    assert res["sweep"]["T_dask"] > 0  # a real Dask cluster of 2 local workers ran the cases
    assert {r["fmu"] for r in res["fmus_alone"]} == {"QzsIsolator", "SeaWave", "TiltSensor"}
    text = out.read_text()
    for heading in ("## 1. Equal accuracy", "## 2. Our fmpy master against libcosim",
                    "## 3. Sweep throughput", "## 4. Cost per simulated second"):
        assert heading in text
    assert res["machine"]["cpu"] in text and res["machine"]["date"] in text


def test_ensemble_benchmark_runs_and_writes_its_report(tmp_path):
    out = tmp_path / "ensemble.md"
    r = subprocess.run([sys.executable, str(BENCH), "--ensemble", "--quick", "--out", str(out), "--json"],
                       capture_output=True, text=True, timeout=600, env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    e, a = res["ensemble"], res["assessment"]
    assert e["cpu"] > 0 and e["cpu_reference"] > 0 and a["wall"] > 0 and a["seeds"] == 2
    assert a["verdict"] in ("holds", "degrades", "drifts")  # the assessment ran as the command does
    # the long step agrees with the 10 ms reference (60 s here; 3 h in the real run)
    assert e["phi_error"] < 1e-4 and abs(e["rms_reduction"] - e["rms_reduction_reference"]) < 0.005
    text = out.read_text()
    assert "## 5. One ensemble member" in text and "## 6. The cost of one assessment" in text


def test_benchmark_measures_some_targets_again_and_takes_the_rest_from_a_saved_run(quick_run, tmp_path):
    first, again = quick_run[2], tmp_path / "again.json"
    base = [sys.executable, str(BENCH), "--quick"]
    r = subprocess.run(base + ["--only", "setup", "--previous", str(first), "--out", str(tmp_path / "b.md"),
                               "--save", str(again)], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    a, b = json.loads(first.read_text()), json.loads(again.read_text())
    assert b["sweep"] == a["sweep"] and b["equal_accuracy"] == a["equal_accuracy"]  # taken over
    assert b["setup"] != a["setup"]  # measured again (timings never repeat to the last bit)
    assert set(b["measured_before"]) == {"equal_accuracy", "engines", "sweep", "fmus_alone"}
    assert "Measured again in this run: setup" in (tmp_path / "b.md").read_text()
    bad = subprocess.run(base + ["--only", "sweeps"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "valid are" in bad.stderr
