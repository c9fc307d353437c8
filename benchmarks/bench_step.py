"""How much the FMU layers cost, as ratios against a baseline measured in the same process.

    python benchmarks/bench_step.py [--steps N] [--repeat R] [--json]

Baseline: the pure model (``rockiso.models``) advancing the full mechanism by one 10 ms
communication step with the same RK4 sub-step it uses inside the FMU. Against it:

* ``fmu_step``: QzsIsolator.fmu driven by fmpy's FMU2Slave (setReal theta/rates, doStep, getReal phi);
* ``scenario_step``: one macro step of the default scenario (SeaWave -> QzsIsolator -> TiltSensor)
  in our fmpy master, and in libcosim when it is installed;
* ``monolithic``: rockiso simulate's solve_ivp reference, per 10 ms of simulated time.

Timings are medians of R repeats; the ratios are what to compare across machines and commits (the
absolute microseconds depend on the machine and its load). Not part of the test suite: tests must not
depend on timing. ``tests/test_benchmarks.py`` runs it once with tiny counts so that it cannot rot.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path


def _median_us(fn, n: int, repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(n)
        samples.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(samples)


def baseline(n: int) -> None:
    from rockiso.models.excitation import Harmonic
    from rockiso.models.qzs_dynamics import FullMechanism
    from rockiso.models.qzs_stepper import rk4

    acc = FullMechanism().acceleration
    ex = Harmonic(math.radians(15), 12.0, ramp_time=36.0)
    phi = phi_dot = 0.0
    h = 0.01
    for i in range(n):
        phi, phi_dot, _ = rk4(acc, ex, i * h, (i + 1) * h, phi, phi_dot, h)


def make_fmu_step(fmu: Path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="QzsIsolator",
                      instanceName="bench")
    slave.instantiate()
    slave.setBoolean([vr["use_rate_inputs"]], [True])
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    ins = [vr["theta"], vr["theta_dot"], vr["theta_ddot"]]
    outs = [vr["phi"]]
    state = {"t": 0.0}
    w, A, h = 2 * math.pi / 12.0, math.radians(15), 0.01

    def run(n: int) -> None:
        t = state["t"]
        for _ in range(n):
            s, c = math.sin(w * t), math.cos(w * t)
            slave.setReal(ins, [A * s, A * w * c, -A * w * w * s])
            slave.doStep(t, h)
            slave.getReal(outs)
            t += h
        state["t"] = t

    def close() -> None:
        slave.terminate()
        slave.freeInstance()

    return run, close


def scenario_step_us(engine: str, fmu_dir: Path, n: int, repeat: int) -> float:
    """Median of the engine's own step-loop timing (instantiation and initialisation excluded)."""
    from rockiso.run import prepare, run_bound

    samples = []
    for _ in range(repeat):
        bound = prepare("sea-state-5", stop_time=n * 0.01, fmu_dir=fmu_dir)
        samples.append(run_bound(bound, engine=engine).us_per_step)
    return statistics.median(samples)


def monolithic(n: int) -> None:
    from rockiso.models.excitation import Harmonic
    from rockiso.models.qzs_dynamics import FullMechanism, simulate

    simulate(FullMechanism(), Harmonic(math.radians(15), 12.0, ramp_time=36.0), n * 0.01,
             dt_out=0.01, rtol=1e-9, atol=1e-12)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from rockiso.build import build_all

    tmp = Path(tempfile.mkdtemp(prefix="rockiso-bench-"))
    fmus = build_all(tmp)
    n, r = args.steps, args.repeat
    res = {"baseline_us": _median_us(baseline, n, r)}
    run, close = make_fmu_step(fmus["QzsIsolator"])
    try:
        res["fmu_step_us"] = _median_us(run, n, r)
    finally:
        close()
    res["scenario_fmpy_us"] = scenario_step_us("fmpy", tmp, n, r)
    try:
        import libcosimpy  # noqa: F401

        res["scenario_libcosim_us"] = scenario_step_us("libcosim", tmp, n, r)
    except ImportError:
        pass
    res["monolithic_us"] = _median_us(monolithic, n, r)
    ratios = {k.replace("_us", "_ratio"): v / res["baseline_us"] for k, v in res.items()
              if k != "baseline_us"}
    out = {"steps": n, "repeat": r, **res, **ratios}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{n} steps of 10 ms, median of {r}; ratios against the pure-model RK4 step")
        for k, v in res.items():
            ratio = "" if k == "baseline_us" else f"  x{v / res['baseline_us']:.1f}"
            print(f"  {k[:-3]:<20} {v:9.2f} us/step{ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
