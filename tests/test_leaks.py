"""Memory and sys.path per FMU instantiate/free cycle, measured in a child process.

The cycle: fmi2Instantiate, fmi2SetupExperiment, fmi2EnterInitializationMode, one refused fmi2SetReal
(fmi2Error, so a logged message), fmi2ExitInitializationMode, fmi2DoStep, fmi2Terminate,
fmi2FreeInstance, through fmpy's FMU2Slave with a null logger (the FMI 3.0 build: the same calls
through FMU3Slave, fmi3EnterInitializationMode taking the start time). After 20 warm-up cycles (the
first instantiation imports the FMU's package, the next ones fill Python's and malloc's free lists),
the RSS growth over 1000 cycles is measured. The bound: < 1 MB per 1000 cycles for every FMU.

pythonfmu 0.7 re-executes the slave's module at every fmi2Instantiate and kept every new
class alive (rockiso.fmu_src.pythonfmu_compat, 14), and inserts the resources folder into sys.path
each time (12): 40 kB and one sys.path entry per cycle (1000 cycles: 39.4 MB).

The fixes (pythonfmu_compat, 15 to 17), measured on 17 December with this child script, glibc's
mallinfo2, Python's allocator statistics and a census of the interned strings, 1000 cycles after the
20 warm-up ones, RSS before -> after the fix: QzsIsolator 1.7 -> 0.06 MB, SeaWave 3.5 -> 0.45 MB,
TiltSensor 4.0 -> 0.42 MB (FMI 3.0: 0.16, 0.48, 0.39 MB). What it was:

- Dead slaves piling up. pythonfmu's getter of every variable closes over the variable and the
  slave: every slave is a reference cycle, freed only when the garbage collector gets to it, and
  those that reach an older generation wait hundreds of cycles for a collection of it. Their memory
  is freed in the end (malloc's in-use bytes did not grow), but the pages they held stay with the
  process. Fixed by breaking the cycles when pythonfmu releases the slave's log queue
  (pythonfmu_compat.SlaveLogQueue): no slave is left for the collector ("collected" below).
- Python's table of interned strings doubled once (+530 kB of malloc's in-use bytes, at about the
  800th cycle): three interned strings made and freed at every instantiation (pathlib's parts of
  the FMU's path in native_loader_present; the parser's names of the dotted imports of the slave
  module pythonfmu recompiles). A dict that gains and loses keys runs out of free slots and is
  rebuilt at three times its live keys, which had crossed 2**15 / 3: a doubling, once.
- pythonfmu's findClass, run at every fmi2Instantiate, leaks three bytes objects (0.2 MB per 1000
  cycles) and recompiles the slave's module, whose passing allocations spread over a new pymalloc
  arena when the leaks had filled the old ones. Under the FMI 2.0 loader fmi2FreeInstance now keeps
  pythonfmu's instance and the next fmi2Instantiate of the same name and folder takes it back with
  fmi2Reset (fmu_src/native_fmi2.c, "spares"): findClass runs once ("alive" below: the spare's
  slave). pythonfmu3 (FMI 3.0) imports the module once and has no findClass.
- What is left is bounded: Python's free list of tuples of one size (at most 2000; tuples built
  from a generator, by resizing, join it when freed: 20-item ones for SeaWave, 11 for TiltSensor,
  5 for QzsIsolator, their builder not traced further), 0.1 to 0.4 MB once.
The first suspects were not it: the C layer's forwarding of fmi2ExitInitializationMode only ran the
slave code that made the cycles; pythonfmu's log buffer keeps references to shared strings only
(base.RockisoSlave.log); native_loader_present's dlopen reference costs a count, not memory.
1000 cycles take 8 to 10 s per FMU.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

CHILD = r"""
import gc, json, sys
from fmpy import extract, read_model_description

fmu, n = sys.argv[1], int(sys.argv[2])
md = read_model_description(fmu)
unzip = extract(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
model = md.coSimulation.modelIdentifier
reject = {"QzsIsolator": ("k", -5.0), "SeaWave": ("Tp", 0.0), "TiltSensor": ("bias_tau", 0.0)}[model]
rejected = [0]
if md.fmiVersion.startswith("3"):
    from fmpy.fmi3 import FMU3Slave
    slave = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzip, modelIdentifier=model, instanceName="leak")
    def start():
        slave.instantiate(loggingOn=False, logMessage=lambda *a: None)
        slave.enterInitializationMode(startTime=0.0)
    set_real = slave.setFloat64
else:
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda *a: None)
    cb.allocateMemory, cb.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=model, instanceName="leak")
    def start():
        slave.instantiate(callbacks=cb, loggingOn=False)
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
    set_real = slave.setReal

def cycle():
    start()
    try:
        set_real([vr[reject[0]]], [reject[1]])  # refused: fmi2Error / fmi3Error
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

alive = lambda: sum(type(o).__name__ == model for o in gc.get_objects())
for _ in range(20):
    cycle()
gc.collect()
p0, b0 = len(sys.path), blocks()
r0 = rss()
for _ in range(n):
    cycle()
r1 = rss()  # without a collection: what the process holds after the cycles
before = alive()  # the slaves alive: the loader's spare, and those waiting for the collector
gc.collect()
print(json.dumps({"growth": r1 - r0, "path": len(sys.path) - p0, "rejected": rejected[0],
                  "blocks": blocks() - b0, "alive": before, "collected": before - alive()}))
"""


def _cycles(fmu, n: int) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, str(fmu), str(n)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _check(model: str, r: dict, n: int, fmi: int) -> None:
    print(f"{model}: {n} cycles grew {r['growth'] / 2**20:.2f} MB ({r['growth'] / n / 1024:.2f} kB a cycle), "
          f"Python's live blocks {r['blocks'] / n:.0f} B a cycle, slaves alive {r['alive']} ({r['collected']} of them garbage)")
    assert r["rejected"] == n + 20  # every cycle (and the 20 warm-up ones) had its refused call (an FMICallException in fmpy)
    assert r["path"] == 0  # one sys.path entry per resources folder, not one per instantiation
    # freed when pythonfmu lets them go, not by the garbage collector (pythonfmu_compat, 16):
    # before, tens to hundreds of dead instances waited for a collection at any time
    assert r["collected"] == 0
    # what is left: the slave of the one pythonfmu instance the FMI 2.0 loader keeps for reuse
    # (fmu_src/native_fmi2.c, "spares"; made anew by fmi2Reset when it is taken back)
    assert r["alive"] == (1 if fmi == 2 else 0)
    # < 1 MB per 1000 cycles, from the start (after 20 warm-up cycles). Before the fix
    # 1.7 to 4.0 MB (QzsIsolator, SeaWave, TiltSensor); after 0.3 to 0.6 MB
    assert r["growth"] < 1.0 * 2**20 * n / 1000
    # what pythonfmu's findClass and log buffer keep of Python objects (pythonfmu_compat, 15):
    # 6.9 kB a cycle for QzsIsolator before the first fix, about 0.3 kB after
    assert r["blocks"] < 0.6 * 2**20 * n / 1000


@pytest.mark.slow
@pytest.mark.parametrize("model", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_a_thousand_instantiate_free_cycles_with_a_rejected_call_grow_less_than_1_mb(model, built_fmus):
    """RSS, the Python objects kept and the instances left to the garbage collector, FMI 2.0."""
    _check(model, _cycles(built_fmus[model], 1000), 1000, 2)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_fmi3_a_thousand_instantiate_free_cycles_grow_less_than_1_mb(model, built_fmus_fmi3):
    """The same for the FMI 3.0 build (pythonfmu3 imports the slave's module once: no findClass)."""
    _check(model, _cycles(built_fmus_fmi3[model], 1000), 1000, 3)
