"""Run an exported scenario (.ssp) in ecospy, Vico's co-simulation engine (ecos) for Python, as
its documentation shows: ``EcosSimulation(ssp_path=..., step_size=...)``, ``init(parameter_set=
"rockiso")`` (without the name, ecos applies no .ssv value), then ``step``. Run by
tests/test_interop_ecospy.py in a process of its own, because ecos's library needs libtbb on
LD_LIBRARY_PATH, which only a new process reads.

    python ecospy_driver.py X.ssp STEP STOP OUT.json COMPONENT::VARIABLE ...

OUT.json gets ``rows``: [time, values...] after initialization and after every step, read with
``get_real`` (ecos's CSV writer prints six decimals only), plus the Integer and Boolean values
ecos holds after initialization, to show the .ssv was applied.
"""
import json
import os
import sys

from ecospy import EcosLib, EcosSimulation, SimulationListener

ssp, step, stop, out_path, *names = sys.argv[1:]
rows = []


class Recorder(SimulationListener):
    def __init__(self, sim):
        self.sim = sim

    def post(self, info):
        rows.append([info.time, *[self.sim.get_real(n) for n in names]])


with EcosSimulation(ssp_path=ssp, step_size=float(step)) as sim:
    # ROCKISO_ECOS_PARAMETER_SET="" calls init() without a name (what ecos then applies: nothing)
    name = os.environ.get("ROCKISO_ECOS_PARAMETER_SET", "rockiso")
    if not (sim.init(parameter_set=name) if name else sim.init()):
        sys.exit(f"ecos init failed: {EcosLib.get_last_error()}")
    rows.append([sim.get_time(), *[sim.get_real(n) for n in names]])
    held = {"wave::mode": sim.get_integer("wave::mode"), "sensor::seed": sim.get_integer("sensor::seed"),
            "isolator::use_rate_inputs": sim.get_bool("isolator::use_rate_inputs")}
    sim.add_listener("recorder", Recorder(sim))
    sim.step(round(float(stop) / float(step)))
    sim.terminate()
json.dump({"version": str(EcosLib.version()), "rows": rows, "held": held}, open(out_path, "w"))
