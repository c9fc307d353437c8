"""The benchmark script runs (tiny counts, no timing asserted: speed is for benchmarks, not tests)."""
import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_step.py"


def test_benchmark_script_runs():
    r = subprocess.run([sys.executable, str(BENCH), "--steps", "20", "--repeat", "1", "--json"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("baseline_us", "fmu_step_us", "scenario_fmpy_us", "fmu_step_ratio", "monolithic_ratio"):
        assert out[key] > 0
