"""A run's rows are streamed to results.csv in chunks and
its summary and plot figures accumulated on the way (rockiso.results.RunFigures), so that the
memory of a run does not grow with its number of rows."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401

PEAK = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:], capture_output=True, text=True); "
        "print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, repr(r.stderr[-300:]))")


def _peak_mb(*argv) -> float:
    """Peak RSS of ``rockiso run ...`` in a child of a child (RUSAGE_CHILDREN of a fresh process:
    nothing else of this test session's counts)."""
    proc = subprocess.run([sys.executable, "-c", PEAK, sys.executable, "-m", "rockiso", "run", *argv],
                          capture_output=True, text=True, timeout=1800)
    code, kb, err = proc.stdout.split(" ", 2)
    assert code == "0", err
    return int(kb) / 1024


@pytest.mark.slow
def test_a_3_h_sea_state_peaks_within_50_mb_of_a_10_min_one(tmp_path, fmu_env):
    # The memory grew with the run (10 min at 10 ms: 114 MB; 3 h at 10 ms: 569 MB, ~420 bytes
    # a row, the CSV text and copies at the end) and the pre-run check budgeted a seventh of it.
    # The cost: the 3 h run at 50 ms (216,001 rows, 3.6 times the 10 min run's 60,001 at 10 ms; the
    # memory depends on the rows, not the simulated time: 3 h at 10 ms is 1.08 M rows and, measured
    # once, 111 MB against 99 MB), ~1 min on one core. With 420 bytes a row the old code would peak
    # 66 MB above the short run.
    short = _peak_mb("sea-state-5", "--out", str(tmp_path / "short"))
    long = _peak_mb("sea-state-5", "--stop-time", "10800", "--step", "0.05", "--out", str(tmp_path / "long"))
    rows = sum(1 for _ in open(tmp_path / "long" / "results.csv")) - 1
    print(f"peak RSS: 10 min {short:.1f} MB, 3 h ({rows} rows) {long:.1f} MB")
    assert rows == 216_001
    assert long - short < 50.0
    summary = json.loads((tmp_path / "long" / "summary.json").read_text())
    assert summary["n_steps"] == 216_000 and all(math.isfinite(o["rms"]) for o in summary["outputs"].values())


def test_a_streamed_run_has_the_summary_of_the_same_run_in_memory(tmp_path, scenario_fmus):
    from rockiso.run import prepare, run_bound, run_to_folder

    bound = prepare("sea-state-5", stop_time=120.0, fmus=scenario_fmus)
    mem = run_bound(bound)
    disk = run_to_folder(bound, tmp_path / "out")
    for c in mem.columns:
        assert np.array_equal(disk[c], mem[c]), c  # the CSV round-trips every value
    a, b = mem.summary(), disk.summary()
    for name, o in a["outputs"].items():
        for k, v in o.items():
            if isinstance(v, float):
                assert b["outputs"][name][k] == pytest.approx(v, rel=1e-13, abs=0.0), (name, k)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["outputs"].keys() == a["outputs"].keys()


MEMORY_CHILD = r"""
import json, sys
from rockiso.run import prepare, result_bytes, run_bound
def hwm():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmHWM:"))
out = {}
for stop in (600.0, 10800.0):
    bound = prepare("sea-state-5", stop_time=stop, step=0.1)
    before = hwm()
    res = run_bound(bound)
    res.summary()
    out[stop] = {"grew": hwm() - before, "array": result_bytes(bound), "rows": len(res.array)}
    del res
print(json.dumps(out))
"""


@pytest.mark.slow
def test_the_in_memory_check_budgets_what_an_in_memory_run_takes(fmu_env):
    # The check before a run budgeted about 1/7 of the real peak (1.46 GB for 216 MB of
    # data). An in-memory run now holds its result array and bounded buffers only: the peak grows by
    # the array, which is what check_memory compares with the available memory.
    proc = subprocess.run([sys.executable, "-c", MEMORY_CHILD], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = {float(k): v for k, v in json.loads(proc.stdout.strip().splitlines()[-1]).items()}
    long, short = r[10800.0], r[600.0]
    grown = long["grew"] + short["grew"]  # the second run starts from the first one's peak
    extra = long["array"] - short["array"]
    print(f"array {long['array'] / 2**20:.1f} MB for {long['rows']} rows; the peak grew by "
          f"{long['grew'] / 2**20:.1f} MB beyond the 10 min run's")
    assert long["rows"] == 108_001
    assert long["grew"] <= 1.25 * extra + 6 * 2**20  # the array (and a few MB of buffers), not 7 times it
    assert grown >= 0.75 * extra
