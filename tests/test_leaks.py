"""issue 11: memory and sys.path per FMU instantiate/free cycle, measured in a child process.

pythonfmu 0.7 re-executes the slave's module at every fmi2Instantiate and keeps every new class
alive (rockiso.fmu_src.pythonfmu_compat, 14), and inserts the resources folder into sys.path each
time (12): 40 kB and one sys.path entry per cycle before the fix (main after issue 9, 1000 cycles:
39.4 MB). What is left is pythonfmu's own: the MRO lists and repr strings its findClass leaks for
every class-valued name of the slave's module (about 7 kB a cycle).

Issue 20, what the RSS growth is (measured with this child script plus glibc's malloc_trim(0) before
the last reading, 17 December, on a loaded machine): QzsIsolator's 1.8 MB per 1000 cycles all goes
back to the system with malloc_trim (0 after trimming): free heap kept by malloc, not a leak.
SeaWave keeps 2.4 MB after trimming for 1000 cycles, 2.7 MB for 2000 and 3.1 MB for 4000: a one-time
growth over the first thousand or so cycles, then about 0.16 MB per 1000 (Python's live blocks
about 0.22 MB per 1000 of it). TiltSensor keeps 2.9 MB for 1000 and 5.7 MB for 4000: about 0.9 MB
per 1000 cycles after the first thousand, of which Python's live blocks are about 0.24 MB; the rest
is outside Python's object heap and tracemalloc (C allocations of pythonfmu's wrapper or ours,
not found yet). The bound of issue 20 (< 1 MB per 1000 cycles from the start) is not met.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

CHILD = r"""
import gc, json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks

fmu, n = sys.argv[1], int(sys.argv[2])
md = read_model_description(fmu)
unzip = extract(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
reject = {"QzsIsolator": ("k", -5.0), "SeaWave": ("Tp", 0.0), "TiltSensor": ("bias_tau", 0.0)}[
    md.coSimulation.modelIdentifier]
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(lambda *a: None)
cb.allocateMemory, cb.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="leak")
rejected = [0]

def cycle():
    slave.instantiate(callbacks=cb, loggingOn=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    try:
        slave.setReal([vr[reject[0]]], [reject[1]])  # refused: fmi2Error
    except Exception:
        rejected[0] += 1
    slave.exitInitializationMode()
    slave.doStep(0.0, 0.01)
    slave.terminate()
    slave.freeInstance()

def rss():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmRSS:"))

def blocks():  # bytes in Python's live small-object blocks (pymalloc): what objects kept take
    import os, re
    r, w = os.pipe()
    saved = os.dup(2)
    os.dup2(w, 2)
    sys._debugmallocstats()
    os.dup2(saved, 2)
    os.close(w)
    out = b""
    while chunk := os.read(r, 1 << 16):
        out += chunk
    os.close(r)
    return int(re.search(r"# bytes in allocated blocks\s*=\s*([\d,]+)", out.decode()).group(1).replace(",", ""))

for _ in range(20):
    cycle()
gc.collect()
r0, p0, b0 = rss(), len(sys.path), blocks()
for _ in range(n):
    cycle()
gc.collect()
print(json.dumps({"growth": rss() - r0, "path": len(sys.path) - p0, "rejected": rejected[0],
                  "blocks": blocks() - b0}))
"""


@pytest.mark.parametrize("model", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_a_thousand_instantiate_free_cycles_with_a_rejected_call_grow_less_than_20_mb(model, built_fmus):
    """RSS and the Python objects kept. The RSS bound of issue 20 (< 1 MB per 1000 cycles) is not
    met: 1.5 to 4.5 MB, of which the objects kept are 0.3 to 0.4 MB (the rest: see pythonfmu_compat, 15)."""
    n = 1000
    proc = subprocess.run([sys.executable, "-c", CHILD, str(built_fmus[model]), str(n)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"{model}: {n} cycles grew {r['growth'] / 2**20:.1f} MB ({r['growth'] / n / 1024:.1f} kB a cycle), "
          f"Python's live blocks {r['blocks'] / n:.0f} B a cycle")
    assert r["rejected"] == n + 20  # every cycle (and the 20 warm-up ones) had its refused call (an FMICallException in fmpy)
    assert r["path"] == 0  # one sys.path entry per resources folder, not one per instantiation
    assert r["growth"] < 20 * 2**20  # 39.4 MB before
    # issue 20: what pythonfmu's findClass and log buffer keep of Python objects (pythonfmu_compat,
    # 15): 6.9 kB a cycle for QzsIsolator before, about 0.3 kB after
    assert r["blocks"] < 0.6 * 2**20
