"""Run one co-simulation with cofmpy 0.2 (the shim over cofmupy 1.0), as its documentation shows:
``Coordinator().start(conf_path=...)`` then ``run_simulation(step, stop)``. Run by
tests/test_interop_cofmupy.py with the Python of cofmupy's own virtual environment (cofmupy pins
pythonfmu 0.6.3 and fmpy 0.3.20, so it cannot share rockiso's).

    python cofmupy_driver.py CONFIG.json STEP STOP OUT.json [--import-pythonfmu-first]

CONFIG.json is a cofmupy configuration, possibly with several ``cosim_method`` values to run in
turn (key ``methods``, removed before cofmupy reads it). OUT.json gets, per method, the results
as cofmupy returns them (``time`` and ``component.variable`` lists), plus the pythonfmu package
that served the FMUs' Python code. ``--import-pythonfmu-first`` imports the host environment's
pythonfmu (0.6.3) before any FMU is loaded, as a script that also builds Python FMUs would. An
exception from cofmupy ends the script with its traceback (the test reads it).
"""
import json
import sys
import warnings

config_path, step, stop, out_path, *flags = sys.argv[1:]
if "--import-pythonfmu-first" in flags:
    import pythonfmu  # noqa: F401

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)  # "cofmpy has been renamed cofmupy"
    from cofmpy import Coordinator

config = json.load(open(config_path))
methods = config.pop("methods", [config.get("cosim_method", "jacobi")])
runs = {}
for method in methods:
    config["cosim_method"] = method
    one = f"{config_path[:-len('.json')]}-{method}.json"
    json.dump(config, open(one, "w"), indent=1)
    coordinator = Coordinator()
    coordinator.start(conf_path=one)
    coordinator.run_simulation(float(step), float(stop))
    results = coordinator.get_results()
    runs[method] = {(k if isinstance(k, str) else ".".join(k)): [float(x) for x in v]
                    for k, v in results.items()}
served = sys.modules.get("pythonfmu")
json.dump({"runs": runs, "pythonfmu": {"version": getattr(served, "__version__", None),
                                       "file": getattr(served, "__file__", None)}},
          open(out_path, "w"))
