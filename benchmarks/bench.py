"""The speed targets, each printed beside its baseline measured in the same run.

    python benchmarks/bench.py [--quick] [--repeat R] [--out FILE] [--json]

writes FILE (default ``benchmarks/README.md``) with the figures, the machine and the date.

1. **Equal accuracy** (paper-T12-A15, 120 s, wave -> isolator, max |phi error| <= 1e-5 rad against
   DOP853 at rtol 1e-13 of the same model and base motion): the cheapest co-simulation (communication
   step H and rtol of the isolator) through ``rockiso.run_scenario``, setup included, in a process that
   has run it before, over the cheapest ``solve_ivp(method="DOP853")`` script (rtol searched, atol =
   rtol / 100, outputs every 0.1 s). Target <= 1.0 at 1e-5 rad. Also: the same at 1e-7 rad, with the sensor (the
   three-FMU scenario), and 600 s of sea-state-5 against the isolator driven by the same sea.
2. **Our fmpy master against libcosim**, whole runs of the exported sea-state-5 (600 s, 10 ms) with
   ``run_scenario``, with the compiled step loop and with the Python one: target <= 0.8.
3. **Sweep throughput**: ``rockiso.sweep.run_sweep`` (what ``rockiso sweep`` runs) on 16 cases with 1
   and 2 local workers and on a Dask cluster of 2 local workers: parallel efficiency T1 / (2 T2),
   target >= 95 %.
4. **Cost per simulated second of each FMU alone** (10 ms steps through fmpy's raw FMI calls, as the
   master makes them) against the pure model of ``rockiso.models`` doing the same work, and SeaWave's
   against ``n_components``.

Times are medians of ``--repeat`` runs (the machine may be shared: ratios measured side by side are
what to compare). ``--quick`` shrinks every count so that ``tests/test_benchmarks.py`` can run it in
seconds; its figures mean nothing. Not part of the test suite: no timing is asserted anywhere.
"""
from __future__ import annotations

import argparse
import ctypes
import datetime
import gc
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TOLERANCES = (1e-5, 1e-7)
# communication steps that divide 120 s and 600 s on libcosim's nanosecond clock
STEPS = (0.01, 0.02, 0.04, 0.05, 0.1, 0.2, 0.25, 0.4, 0.5, 0.6, 0.75, 0.8, 1.0)
RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)  # the isolator's; atol = rtol / 100
DOP853_RTOLS = tuple(float(f"{m}e-{e}") for e in range(2, 12) for m in (3, 1))  # 3e-2 ... 1e-11
MONOLITHIC_OUTPUT = 0.1  # s, the solve_ivp script's output grid


def log(*args) -> None:
    print(*args, file=sys.stderr, flush=True)


def median_time(fn, repeat: int) -> tuple[float, object]:
    """Median wall time of ``fn()`` over ``repeat`` calls, and the last result."""
    samples, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples), out


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy
    import scipy

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "fmpy": fmpy.__version__,
            "platform": platform.platform(),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}


# ------------------------------------------------------------------------------ scenarios
def scenario_without(name: str, drop: str | None, folder: Path) -> Path:
    """The scenario ``name`` written to ``folder`` without component ``drop`` (and its connections),
    so that every run reads it from disk as a user's would."""
    from rockiso.run import load
    from rockiso.scenario import write_scenario

    scn = load(name).copy()
    if drop:
        scn.components = [c for c in scn.components if c.name != drop]
        scn.connections = [c for c in scn.connections if drop not in (c.start_element, c.end_element)]
        scn.name = f"{name}-without-{drop}"
    return write_scenario(scn, folder / scn.name)


def physics_of(scenario):
    """The isolator model and the base motion of a scenario (name, folder or Scenario), for the
    monolithic solve: the parameters its .ssv files give the isolator and the wave."""
    from rockiso.models.qzs_dynamics import make_model
    from rockiso.models.qzs_params import IsolatorParameters
    from rockiso.models.sea_wave import SeaWaveParameters
    from rockiso.models.validation import parameter_names
    from rockiso.run import load

    scn = load(scenario)
    iso = {k: p.value for k, p in scn.component("isolator").parameters.items()
           if k in parameter_names(IsolatorParameters)}
    wave = {k: p.value for k, p in scn.component("wave").parameters.items()}
    return make_model("full", IsolatorParameters(**iso)), SeaWaveParameters(**wave).excitation()


class Reference:
    """phi of the monolithic model at any t: DOP853 at rtol 1e-13, dense output."""

    def __init__(self, model, excitation, t_end: float):
        from scipy.integrate import solve_ivp

        from rockiso.models.qzs_dynamics import make_rhs

        sol = solve_ivp(make_rhs(model, excitation), (0.0, t_end), [0.0, 0.0], method="DOP853",
                        rtol=1e-13, atol=1e-15, dense_output=True)
        if not sol.success:
            raise RuntimeError(sol.message)
        self.sol = sol

    def phi(self, t) -> np.ndarray:
        return self.sol.sol(np.asarray(t, dtype=float))[0]


# ------------------------------------------------------------------------------ target 1
def monolithic(model, excitation, t_end: float, rtol: float):
    """What a hand-written script does: solve_ivp with DOP853, outputs every 0.1 s."""
    from scipy.integrate import solve_ivp

    from rockiso.models.qzs_dynamics import make_rhs

    t_eval = np.arange(int(round(t_end / MONOLITHIC_OUTPUT)) + 1) * MONOLITHIC_OUTPUT
    sol = solve_ivp(make_rhs(model, excitation), (0.0, t_end), [0.0, 0.0], method="DOP853",
                    rtol=rtol, atol=rtol * 1e-2, t_eval=t_eval)
    return sol.t, sol.y[0], sol.nfev


def cheapest_monolithic(model, excitation, t_end, tol, ref: Reference) -> dict:
    """The loosest DOP853 rtol meeting ``tol`` (its cost falls with the tolerance)."""
    for rtol in DOP853_RTOLS:
        t, phi, nfev = monolithic(model, excitation, t_end, rtol)
        err = float(np.max(np.abs(phi - ref.phi(t))))
        if err <= tol:
            return {"rtol": rtol, "error": err, "nfev": int(nfev),
                    "run": lambda: monolithic(model, excitation, t_end, rtol)}
    raise RuntimeError(f"no DOP853 rtol down to {DOP853_RTOLS[-1]} meets {tol}")


def interleaved(runs: dict, repeat: int, cpu: dict | None = None) -> dict:
    """Median wall time of each of ``runs`` (name -> callable), run in turn ``repeat`` times, so
    that a change of the machine's load hits all of them alike; the median CPU time of this
    process goes into ``cpu`` if given (less disturbed by other processes on a shared machine)."""
    samples: dict = {k: [] for k in runs}
    cpu_samples: dict = {k: [] for k in runs}
    for _ in range(repeat):
        for k, fn in runs.items():
            # a collection owed by the run before is not billed to this one (the same monolithic
            # solve measured 13.8 and 21.0 ms in two rows of one run without this)
            gc.collect()
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            samples[k].append(time.perf_counter() - t0)
            cpu_samples[k].append(time.process_time() - c0)
    if cpu is not None:
        cpu.update({k: statistics.median(v) for k, v in cpu_samples.items()})
    return {k: statistics.median(v) for k, v in samples.items()}


def cosim(folder: Path, t_end: float, H: float, rtol: float):
    import rockiso

    res = rockiso.run_scenario(folder, stop_time=t_end, step=H,
                               sets=[f"isolator.rtol={rtol!r}", f"isolator.atol={rtol * 1e-2!r}"])
    return res.time, res["isolator.phi"]


def cheapest_cosim(folder: Path, t_end, tol, ref: Reference, repeat, steps=STEPS, rtols=RTOLS,
                   shortlist: int = 3) -> dict:
    """Every (H, rtol) once; of those meeting ``tol``, the ``shortlist`` fastest timed again."""
    cosim(folder, t_end, steps[0], rtols[0])  # this process has run the scenario before
    feasible = []
    for H in steps:
        for rtol in rtols:
            t0 = time.perf_counter()
            t, phi = cosim(folder, t_end, H, rtol)
            once = time.perf_counter() - t0
            err = float(np.max(np.abs(phi - ref.phi(t))))
            if err <= tol:
                feasible.append((once, H, rtol, err))
                break  # a tighter rtol at this H only costs more
    if not feasible:
        raise RuntimeError(f"no communication step in {steps} meets {tol}")
    short = sorted(feasible)[:shortlist]
    times = interleaved({(H, rtol): (lambda H=H, rtol=rtol: cosim(folder, t_end, H, rtol))
                         for _, H, rtol, _ in short}, max(1, repeat // 2))
    _, H, rtol, err = min(short, key=lambda c: times[(c[1], c[2])])
    return {"H": H, "rtol": rtol, "error": err, "nfev": isolator_nfev(folder, t_end, H, rtol),
            "run": lambda: cosim(folder, t_end, H, rtol)}


def isolator_nfev(folder: Path, t_end: float, H: float, rtol: float) -> int:
    """Model evaluations of the isolator in that run: the FMU runs rockiso.models.qzs_stepper,
    bit for bit (tests/test_fmu_qzsisolator.py), so the pure stepper counts them."""
    from rockiso.models.qzs_stepper import IsolatorStepper
    from rockiso.run import load

    scn = load(folder)
    model, excitation = physics_of(scn)
    rates = bool(scn.component("isolator").parameters["use_rate_inputs"].value)
    st = IsolatorStepper(model, use_rate_inputs=rates, rtol=rtol, atol=rtol * 1e-2)
    st.start(0.0, 0.0, 0.0, *excitation(0.0))
    n = int(round(t_end / H))
    for i in range(n):  # Jacobi: the wave's outputs at t_i reach the isolator's step from t_i
        t = (i * round(H * 1e9)) / 1e9
        st.step(t, ((i + 1) * round(H * 1e9)) / 1e9 - t, *excitation(t))
    return st.nfev


def target_equal_accuracy(tmp: Path, quick: bool, repeat: int) -> list[dict]:
    rows = []
    cases = [("paper-T12-A15", 120.0, "sensor", TOLERANCES),
             ("paper-T12-A15", 120.0, None, TOLERANCES[:1]),
             ("sea-state-5", 600.0, "sensor", TOLERANCES[:1])]
    if quick:
        cases = [("paper-T12-A15", 12.0, "sensor", (1e-3,))]
    for name, t_end, drop, tols in cases:
        model, excitation = physics_of(name)
        log(f"target 1: {name}, {t_end:g} s, {'without ' + drop if drop else 'all three FMUs'}: "
            f"reference ...")
        ref = Reference(model, excitation, t_end)
        folder = scenario_without(name, drop, tmp)
        for tol in tols:
            mono = cheapest_monolithic(model, excitation, t_end, tol, ref)
            co = cheapest_cosim(folder, t_end, tol, ref, repeat,
                                steps=(0.5, 1.0) if quick else STEPS,
                                rtols=(1e-3, 1e-5) if quick else RTOLS)
            cpu: dict = {}
            times = interleaved({"cosim": co.pop("run"), "monolithic": mono.pop("run")}, repeat, cpu)
            co["seconds"], mono["seconds"] = times["cosim"], times["monolithic"]
            co["cpu_seconds"], mono["cpu_seconds"] = cpu["cosim"], cpu["monolithic"]
            row = {"scenario": name, "stop_time": t_end,
                   "components": "wave -> isolator" if drop else "wave -> isolator -> sensor",
                   "tolerance": tol, "cosim": co, "monolithic": mono,
                   "ratio": co["seconds"] / mono["seconds"],
                   "cpu_ratio": cpu["cosim"] / cpu["monolithic"]}
            log(f"  tol {tol:g}: co-sim H = {co['H']:g} s, rtol {co['rtol']:g}: "
                f"{co['seconds'] * 1e3:.1f} ms; DOP853 rtol {mono['rtol']:g}: "
                f"{mono['seconds'] * 1e3:.1f} ms; ratio {row['ratio']:.2f}")
            rows.append(row)
    return rows


def setup_cost(tmp: Path, quick: bool, repeat: int) -> dict:
    """What a run costs besides its steps, with and without reusing unpacked FMUs and instances
    (ROCKISO_REUSE_FMUS): one 0.5 s step of wave -> isolator."""
    import rockiso

    folder = tmp / "paper-T12-A15-without-sensor"
    if not folder.is_dir():  # made by target 1, unless only this target runs
        folder = scenario_without("paper-T12-A15", "sensor", tmp)

    def run(reuse: str):
        os.environ["ROCKISO_REUSE_FMUS"] = reuse
        try:
            rockiso.run_scenario(folder, stop_time=0.5, step=0.5)
        finally:
            os.environ.pop("ROCKISO_REUSE_FMUS", None)

    runs = {"fresh": lambda: run("0"), "reuse": lambda: run("1")}
    for fn in runs.values():
        fn()
    cpu: dict = {}
    out = interleaved(runs, repeat, cpu)
    out.update({f"cpu_{k}": v for k, v in cpu.items()})
    return out


# ------------------------------------------------------------------------------ target 2
def target_engines(tmp: Path, quick: bool, repeat: int) -> dict | None:
    """Whole runs on each engine, interleaved: our master with its compiled step loop (the default),
    the same master with its Python loop (``ROCKISO_STEP_LOOP=python``), and libcosim."""
    import rockiso
    from rockiso.engines import get_engine, step_loop
    from rockiso.export import write_ssp
    from rockiso.run import prepare

    if get_engine("libcosim").available():
        log("target 2: libcosim is not installed; skipped")
        return None
    t_end = 2.0 if quick else 600.0
    ssp = write_ssp(prepare("sea-state-5", stop_time=t_end), tmp / "sea-state-5.ssp")

    def fmpy(loop: str):
        def run():
            os.environ["ROCKISO_STEP_LOOP"] = loop
            try:
                return rockiso.run_scenario(ssp, engine="fmpy")
            finally:
                os.environ.pop("ROCKISO_STEP_LOOP", None)
        return run

    runs = {"fmpy": fmpy(""), "fmpy_python_loop": fmpy("python"),
            "libcosim": lambda: rockiso.run_scenario(ssp, engine="libcosim")}
    for fn in runs.values():
        fn()  # warm
    if step_loop.why_not() is not None:
        log(f"target 2: the compiled step loop is not in use: {step_loop.why_not()}")
    cpu: dict = {}
    med = interleaved(runs, repeat, cpu)
    log(f"target 2: sea-state-5 {t_end:g} s: fmpy {med['fmpy']:.2f} s (Python loop "
        f"{med['fmpy_python_loop']:.2f} s), libcosim {med['libcosim']:.2f} s, ratio "
        f"{med['fmpy'] / med['libcosim']:.3f} (CPU time {cpu['fmpy'] / cpu['libcosim']:.3f})")
    return {"stop_time": t_end, "steps": int(round(t_end / 0.01)), "fmpy": med["fmpy"],
            "fmpy_python_loop": med["fmpy_python_loop"], "libcosim": med["libcosim"],
            "ratio": med["fmpy"] / med["libcosim"],
            "ratio_python_loop": med["fmpy_python_loop"] / med["libcosim"],
            "cpu_fmpy": cpu["fmpy"], "cpu_fmpy_python_loop": cpu["fmpy_python_loop"],
            "cpu_libcosim": cpu["libcosim"], "cpu_ratio": cpu["fmpy"] / cpu["libcosim"],
            "cpu_ratio_python_loop": cpu["fmpy_python_loop"] / cpu["libcosim"],
            "compiled_loop": step_loop.why_not() is None}


# ------------------------------------------------------------------------------ target 3
def _busy(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i
    return s


def machine_parallel_efficiency(n: int) -> float:
    """The baseline of the sweep's efficiency: the same measure for work that is parallel by
    construction (a pure-Python loop, twice in this process against once in each of 2 spawned
    worker processes). On a machine shared with other processes it falls below 100 %."""
    import multiprocessing

    t0 = time.perf_counter()
    _busy(n)
    _busy(n)
    serial = time.perf_counter() - t0
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_busy, [1000, 1000])  # started before timing, as the sweep's workers are not
        t0 = time.perf_counter()
        pool.map(_busy, [n, n])
        parallel = time.perf_counter() - t0
    return serial / (2 * parallel)


def target_sweep(quick: bool, repeat: int) -> dict:
    """1 and 2 local workers, and a Dask cluster of 2 local worker processes on loopback (its
    start not timed, its workers cold as the local pool's are)."""
    from distributed import LocalCluster

    from rockiso.run import prepare
    from rockiso.sweep import BatchOptions, parse_axis, run_sweep

    n_cases, t_end = (2, 0.2) if quick else (16, 120.0)
    axis = parse_axis(f"isolator.k=150:450:{n_cases}")
    out = {"cases": n_cases, "scenario": "sea-state-5", "stop_time": t_end}
    samples: dict = {1: [], 2: [], "dask": []}
    machine = []

    def timed(**kw) -> float:
        t0 = time.perf_counter()  # in memory (no --out): nothing to resume, every case runs
        res = run_sweep(prepare("sea-state-5", stop_time=t_end), [axis], options=BatchOptions(**kw))
        dt = time.perf_counter() - t0
        if res.failed:
            raise RuntimeError(f"sweep cases failed: {res.failed[:1]}")
        return dt

    for _ in range(repeat):
        machine.append(machine_parallel_efficiency(200_000 if quick else 20_000_000))
        for workers in (1, 2):
            samples[workers].append(timed(workers=workers))
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=":0") as cluster:
            samples["dask"].append(timed(executor="dask", scheduler=cluster.scheduler_address))
    T1, T2, TD = (statistics.median(samples[k]) for k in (1, 2, "dask"))
    out.update({"T1": T1, "T2": T2, "efficiency": T1 / (2 * T2), "T_dask": TD,
                "efficiency_dask": T1 / (2 * TD), "machine_efficiency": statistics.median(machine)})
    log(f"target 3: {n_cases} cases: 1 worker {T1:.2f} s, 2 workers {T2:.2f} s, efficiency "
        f"{out['efficiency'] * 100:.1f} %; Dask, 2 local workers: {TD:.2f} s, "
        f"{out['efficiency_dask'] * 100:.1f} % (a pure-Python loop on this machine now: "
        f"{out['machine_efficiency'] * 100:.1f} %)")
    return out


# ------------------------------------------------------------------------------ target 4
def _raw_instance(fmu: Path, params: dict):
    """An initialized FMU through fmpy, with the raw entry points the master uses."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    from rockiso.engines.fmpy_instance import PROTO_DOSTEP, PROTO_GETSET
    from rockiso.engines.reuse import unpacked

    md = read_model_description(str(fmu))
    vr = {v.name: v for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unpacked(fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    s.instantiate()
    for k, v in params.items():
        {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean}[vr[k].type](
            [vr[k].valueReference], [v])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    addr = s.component if isinstance(s.component, int) else \
        ctypes.cast(s.component, ctypes.c_void_p).value
    return s, vr, addr, PROTO_DOSTEP(("fmi2DoStep", s.dll)), PROTO_GETSET(("fmi2GetReal", s.dll)), \
        PROTO_GETSET(("fmi2SetReal", s.dll))


def fmu_cost(fmu: Path, params: dict, inputs, outputs, motion, seconds: float, repeat: int) -> float:
    """Wall time per simulated second of one FMU alone at 10 ms steps (median of ``repeat``)."""
    s, vr, addr, do, get, set_ = _raw_instance(fmu, params)
    n_in, n_out = len(inputs), len(outputs)
    ivr = (ctypes.c_uint * max(1, n_in))(*[vr[n].valueReference for n in inputs])
    ovr = (ctypes.c_uint * n_out)(*[vr[n].valueReference for n in outputs])
    ib, ob = (ctypes.c_double * max(1, n_in))(), (ctypes.c_double * n_out)()
    ia, oa, iva, ova = (ctypes.addressof(x) for x in (ib, ob, ivr, ovr))
    n = int(round(seconds / 0.01))
    k = [0]

    def run():
        for i in range(k[0], k[0] + n):
            t = i * 0.01
            if n_in:
                ib[:] = motion(t)
                set_(addr, iva, n_in, ia)
            do(addr, t, (i + 1) * 0.01 - t, 1)
            get(addr, ova, n_out, oa)
        k[0] += n

    try:
        median, _ = median_time(run, repeat)
    finally:
        s.terminate()
        s.freeInstance()
    return median / seconds


def target_fmus_alone(quick: bool, repeat: int) -> list[dict]:
    from rockiso.build import built_fmus
    from rockiso.models.excitation import Harmonic
    from rockiso.models.qzs_dynamics import FullMechanism
    from rockiso.models.qzs_stepper import IsolatorStepper
    from rockiso.models.sea_wave import IrregularSea
    from rockiso.models.tilt_sensor import TiltSensorParameters, TiltSensorStepper

    fmus = built_fmus()
    seconds = 1.0 if quick else 30.0
    n = int(round(seconds / 0.01))
    case = Harmonic(math.radians(15.0), 12.0, ramp_time=36.0)
    motion = [case(i * 0.01) for i in range(3 * n * repeat + 3 * n)]
    rows = []

    def pure(step_fn):
        k = [0]

        def run():
            for i in range(k[0], k[0] + n):
                step_fn(i)
            k[0] += n
        return median_time(run, repeat)[0] / seconds

    for rates in (False, True):
        st = IsolatorStepper(FullMechanism(), use_rate_inputs=rates)
        base = pure(lambda i: st.step(i * 0.01, (i + 1) * 0.01 - i * 0.01, *motion[i]))
        cost = fmu_cost(fmus["QzsIsolator"], {"use_rate_inputs": rates},
                        ("theta", "theta_dot", "theta_ddot"), ("phi", "phi_dot", "phi_ddot", "psi"),
                        case, seconds, repeat)
        rows.append({"fmu": "QzsIsolator", "case": f"use_rate_inputs={str(rates).lower()}",
                     "fmu_s_per_s": cost, "model_s_per_s": base})
    sensor = TiltSensorStepper(TiltSensorParameters())
    sensor.start(0.0, 0.0)
    base = pure(lambda i: sensor.advance_to((i + 1) * 0.01, motion[i][0], motion[i][1],
                                            motion[i][2], i * 0.01))
    cost = fmu_cost(fmus["TiltSensor"], {}, ("phi", "phi_dot", "phi_ddot"), ("phi_measured",),
                    case, seconds, repeat)
    rows.append({"fmu": "TiltSensor", "case": "defaults (100 Hz)", "fmu_s_per_s": cost,
                 "model_s_per_s": base})
    harmonic = case
    base = pure(lambda i: harmonic(i * 0.01 + 0.01))
    cost = fmu_cost(fmus["SeaWave"], {"mode": 1}, (), ("theta", "theta_dot", "theta_ddot"), None,
                    seconds, repeat)
    rows.append({"fmu": "SeaWave", "case": "harmonic", "fmu_s_per_s": cost, "model_s_per_s": base})
    for n_comp in ((10, 200) if quick else (10, 50, 200, 1000, 5000)):
        sea = IrregularSea(n_components=n_comp)
        base = pure(lambda i: sea(i * 0.01 + 0.01))
        cost = fmu_cost(fmus["SeaWave"], {"n_components": n_comp}, (),
                        ("theta", "theta_dot", "theta_ddot"), None, seconds, repeat)
        rows.append({"fmu": "SeaWave", "case": f"irregular, n_components = {n_comp}",
                     "fmu_s_per_s": cost, "model_s_per_s": base})
    for r in rows:
        log(f"target 4: {r['fmu']} {r['case']}: FMU {r['fmu_s_per_s'] * 1e3:.2f} ms per simulated "
            f"s, model {r['model_s_per_s'] * 1e3:.2f} ms")
    return rows


# ------------------------------------------------------------------------------ report
# ------------------------------------------------------------------------------ target 5
# sea-state-5 is the designed isolator (h = h_c + 0.1 mm, c_t = 0.003: it does not drift over 3 h,
# docs/physics.md "The slow drift"), so its 3-hour phi can be compared between step sizes as it is.
ENSEMBLE_SETS: tuple[str, ...] = ()
ENSEMBLE_STEP = 0.1                     # s: the ensemble's communication step
REFERENCE_STEP = 0.01                   # s: the scenario's own, the reference


def _figures_run(stop: float, step: float, seed: int | None = None):
    """sea-state-5 with ENSEMBLE_SETS through a FiguresSink (no rows kept, no file), phi kept at
    every 0.1 s: (CPU s, wall s, rms reduction, amplitude reduction, t, phi, coupling report)."""
    from rockiso.results import FiguresSink
    from rockiso.run import prepare, run_bound
    from rockiso.engines.coupling import coupling_specs

    sets = list(ENSEMBLE_SETS) + ([f"wave.seed={seed}"] if seed is not None else [])
    bound = prepare("sea-state-5", stop_time=stop, step=step, sets=sets)

    class Sink(FiguresSink):
        def begin(self, columns, n_rows):
            self.coupling = coupling_specs(bound, columns)
            super().begin(columns, n_rows)
            self.j, self.kept = columns.index("isolator.phi"), []

        def write(self, rows):
            super().write(rows)
            t = rows[:, 0]
            on = np.abs(t * 10 - np.round(t * 10)) < 1e-6
            self.kept.append(rows[on][:, [0, self.j]].copy())

    sink = Sink(0.0, stop, bound.base_angle_output())
    c0, w0 = time.process_time(), time.perf_counter()
    run_bound(bound, sink=sink)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    st, ref = sink.figures.statistics(), bound.base_angle_output()
    kept = np.concatenate(sink.kept)
    return dict(cpu=cpu, wall=wall,
                rms_reduction=1 - st["isolator.phi"]["steady_rms"] / st[ref]["steady_rms"],
                reduction=1 - st["isolator.phi"]["steady_amplitude"] / st[ref]["steady_amplitude"],
                t=kept[:, 0], phi=kept[:, 1], coupling=sink.figures.coupling_report())


def target_ensemble(quick: bool) -> dict:
    """One ensemble member: a 3-hour sea-state-5 run at ENSEMBLE_STEP with figures only, against
    the same at the scenario's 10 ms (the reference, also figures only)."""
    stop = 60.0 if quick else 3 * 3600.0
    fast = _figures_run(stop, ENSEMBLE_STEP)
    ref = _figures_run(stop, REFERENCE_STEP)
    if not np.array_equal(fast["t"], ref["t"]):
        raise RuntimeError("the two runs' 0.1 s points differ")
    worst = max((e for e in fast["coupling"]["connections"].values() if e["derivative"] == 0),
                key=lambda e: e["relative"])
    out = {"stop_time": stop, "step": ENSEMBLE_STEP, "sets": list(ENSEMBLE_SETS),
           "cpu": fast["cpu"], "wall": fast["wall"], "cpu_reference": ref["cpu"],
           "wall_reference": ref["wall"], "realtime_cpu": stop / fast["cpu"],
           "realtime_wall": stop / fast["wall"],
           "rms_reduction": fast["rms_reduction"], "rms_reduction_reference": ref["rms_reduction"],
           "reduction": fast["reduction"], "reduction_reference": ref["reduction"],
           "phi_error": float(np.max(np.abs(fast["phi"] - ref["phi"]))),
           "coupling_relative": worst["relative"], "load": os.getloadavg()[0]}
    log(f"target 5: {stop:g} s at {ENSEMBLE_STEP} s: {fast['cpu']:.1f} s CPU ({out['realtime_cpu']:.0f}x "
        f"real time), 10 ms: {ref['cpu']:.1f} s CPU; rms reduction {100 * fast['rms_reduction']:.3f} % "
        f"vs {100 * ref['rms_reduction']:.3f} %, max |phi - phi_ref| {out['phi_error']:.2g} rad")
    return out


def target_assessment(tmp: Path, quick: bool) -> dict:
    """``rockiso assess sea-state-5`` on its defaults (3 h, 10 seeds, the sensitivity twin of the
    first, 2 local workers) as the command runs it, into a fresh folder (a reused one would resume:
    nothing would run), its figures and files included."""
    from rockiso.analysis.assess import Ensemble, assess
    from rockiso.sweep import BatchOptions

    stop, seeds = (60.0, 2) if quick else (3 * 3600.0, 10)
    out_dir = tmp / "assess"
    c0, w0 = time.process_time(), time.perf_counter()
    children0 = os.times()
    res = assess("sea-state-5", ensemble=Ensemble(stop, seeds), options=BatchOptions(workers=2, out=out_dir))
    wall = time.perf_counter() - w0
    children = os.times()
    cpu_children = (children.children_user + children.children_system) - \
        (children0.children_user + children0.children_system)
    if res.failed:
        raise RuntimeError(f"assessment cases failed: {res.failed[:1]}")
    summary = res.summary()
    out = {"stop_time": stop, "seeds": seeds, "workers": 2, "wall": wall,
           "cpu_parent": time.process_time() - c0, "cpu_workers": cpu_children,
           "verdict": summary.get("verdict"), "load": os.getloadavg()[0]}
    log(f"target 6: rockiso assess sea-state-5, {seeds} seeds x {stop:g} s on 2 workers: {wall:.1f} s wall, "
        f"workers' CPU {cpu_children:.1f} s, verdict {out['verdict']}")
    return out


def markdown(result: dict, command: str) -> str:
    m = result["machine"]
    if "equal_accuracy" not in result:
        return markdown_ensemble(result, command)
    lines = [
        "# Benchmarks: speed at equal accuracy",
        "",
        f"Written by `{command}` on {m['date']}: {m['cpu']}, {m['cores']} cores, "
        f"Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, fmpy {m['fmpy']} "
        f"({m['platform']}). Medians of {result['repeat']} runs; the load average was "
        f"{result['load'][0]:.1f} before and {result['load'][1]:.1f} after on {m['cores']} cores (a "
        f"shared machine disturbs wall times: compare the ratios, each measured side by side, and "
        f"the CPU-time ratios, which other processes disturb less). "
        f"Run `python benchmarks/bench.py` to measure again (a few minutes); "
        f"`--quick` only checks that it runs." + (
            " Measured again in this run: " + ", ".join(k for k in ("equal_accuracy", "setup", "engines",
                                                                    "sweep", "fmus_alone")
                                                        if k not in result.get("measured_before", {}))
            + "; taken from the run of " + ", ".join(sorted(set(result["measured_before"].values())))
            + ": " + ", ".join(result["measured_before"]) + "."
            if result.get("measured_before") else ""),
        "",
        "## 1. Equal accuracy: co-simulation against a monolithic solve_ivp (target <= 1.0 at 1e-5 rad; 1.5 before)",
        "",
        "Max |phi error| against DOP853 at rtol 1e-13 of the same model and base motion. Co-simulation: "
        "`rockiso.run_scenario` of the scenario (setup included, the process has run it before), the "
        "cheapest communication step H and isolator rtol (atol = rtol/100) that meet the tolerance. "
        "Monolithic: `solve_ivp(method='DOP853')` of the same model, the loosest rtol (atol = rtol/100) "
        "that meets it, outputs every 0.1 s.",
        "",
        "| case | tolerance | co-simulation | its error | isolator evaluations | monolithic | its error | evaluations | ratio | CPU-time ratio |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["equal_accuracy"]:
        c, mo = r["cosim"], r["monolithic"]
        lines.append(
            f"| {r['scenario']}, {r['stop_time']:g} s, {r['components']} | {r['tolerance']:g} rad | "
            f"{c['seconds'] * 1e3:.1f} ms (H = {c['H']:g} s, rtol {c['rtol']:g}) | {c['error']:.2g} | "
            f"{c['nfev']} | {mo['seconds'] * 1e3:.1f} ms (rtol {mo['rtol']:g}) | {mo['error']:.2g} | "
            f"{mo['nfev']} | **{r['ratio']:.2f}** | {r['cpu_ratio']:.2f} |")
    s = result["setup"]
    lines += ["", f"Setup of one run (wave -> isolator, a single 0.5 s step): "
              f"{s['fresh'] * 1e3:.1f} ms ({s['cpu_fresh'] * 1e3:.1f} ms CPU) with fresh folders and "
              f"instances (`ROCKISO_REUSE_FMUS=0`), {s['reuse'] * 1e3:.1f} ms "
              f"({s['cpu_reuse'] * 1e3:.1f} ms CPU) reusing them (the default).", ""]
    e = result["engines"]
    lines += ["## 2. Our fmpy master against libcosim (target <= 0.8)", ""]
    if e is None:
        lines += ["libcosimpy is not installed here: not measured.", ""]
    else:
        loop = "" if e.get("compiled_loop", True) else " (**the compiled loop was not in use**)"
        lines += [f"The exported sea-state-5 (`.ssp`, {e['stop_time']:g} s, {e['steps']} steps of 10 ms, "
                  "three FMUs), whole runs of `rockiso.run_scenario` on each engine, interleaved; our "
                  f"master with its step loop in C (`rockiso.engines.step_loop`, the default){loop} and "
                  "with its Python loop (`ROCKISO_STEP_LOOP=python`):", "",
                  "| engine | wall | CPU time | ratio to libcosim | CPU-time ratio |",
                  "|---|---|---|---|---|",
                  f"| fmpy master, compiled loop | {e['fmpy']:.2f} s | {e['cpu_fmpy']:.2f} s | "
                  f"**{e['ratio']:.3f}** | **{e['cpu_ratio']:.3f}** |",
                  f"| fmpy master, Python loop | {e['fmpy_python_loop']:.2f} s | "
                  f"{e['cpu_fmpy_python_loop']:.2f} s | {e['ratio_python_loop']:.3f} | "
                  f"{e['cpu_ratio_python_loop']:.3f} |",
                  f"| libcosim | {e['libcosim']:.2f} s | {e['cpu_libcosim']:.2f} s | 1 | 1 |", ""]
    w = result["sweep"]
    lines += ["## 3. Sweep throughput (target >= 95 %)", "",
              f"`run_sweep` (what `rockiso sweep` runs) of {w['scenario']}, {w['stop_time']:g} s, "
              f"{w['cases']} cases of isolator.k, in memory (no folder to resume from), wall time "
              "including the workers' start; the Dask cluster (a scheduler and 2 worker processes on "
              "loopback, `distributed.LocalCluster`) is started before the clock:", "",
              "| 1 worker | 2 workers | parallel efficiency T1 / (2 T2) | Dask, 2 workers | its efficiency T1 / (2 T_dask) | baseline: the same for a pure-Python loop |",
              "|---|---|---|---|---|---|",
              f"| {w['T1']:.2f} s | {w['T2']:.2f} s | **{w['efficiency'] * 100:.1f} %** | "
              f"{w['T_dask']:.2f} s | **{w['efficiency_dask'] * 100:.1f} %** | "
              f"{w['machine_efficiency'] * 100:.1f} % |", ""]
    if result["load"][0] >= m["cores"] - 0.5 or w["machine_efficiency"] < 0.9:
        lines += [f"The load average ({result['load'][0]:.1f} on {m['cores']} cores) and the "
                  "baseline say other processes were running: two workers did not have two cores to "
                  "themselves, and the efficiency measures the machine as much as the sweep.", ""]
    lines += ["## 4. Cost per simulated second of each FMU alone", "",
              "10 ms communication steps through fmpy's raw FMI calls (setReal of the inputs, doStep, "
              "getReal of the outputs, as the master makes them) against the pure model of "
              "`rockiso.models` doing the same work per step:", "",
              "| FMU | case | FMU, ms per simulated s | pure model, ms per simulated s | ratio |",
              "|---|---|---|---|---|"]
    for r in result["fmus_alone"]:
        lines.append(f"| {r['fmu']} | {r['case']} | {r['fmu_s_per_s'] * 1e3:.2f} | "
                     f"{r['model_s_per_s'] * 1e3:.2f} | {r['fmu_s_per_s'] / r['model_s_per_s']:.1f} |")
    lines += ["", "The ensemble targets (a 3-hour run, the cost of one assessment) are in "
              "[ensemble.md](ensemble.md), written by `python benchmarks/bench.py --ensemble`.", ""]
    return "\n".join(lines)


def markdown_ensemble(result: dict, command: str) -> str:
    m = result["machine"]
    lines = ["# Benchmarks: ensembles", "",
             f"Written by `{command}` on {m['date']}: {m['cpu']}, {m['cores']} cores, "
             f"Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, fmpy {m['fmpy']} "
             f"({m['platform']}). The load average was {result['load'][0]:.1f} before and "
             f"{result['load'][1]:.1f} after on {m['cores']} cores: on a shared machine the CPU times "
             f"are the figures to read (wall times are given beside them).", ""]
    e = result.get("ensemble")
    if e:
        lines += ["## 5. One ensemble member: a 3-hour sea-state-5 run (target >= 200x real time, <= 54 s CPU)", "",
                  (f"Design `{' '.join('--set ' + x for x in e['sets'])}`" if e["sets"] else
                   "The default `sea-state-5` with its designed isolator (scenarios/generate.py)") +
                  f" (the paper's bare design at h = h_c, `sea-state-5-bare`, drifts chaotically over 3 h, "
                  f"so its phi cannot be compared between runs), {e['stop_time']:g} s, figures only (`run_bound(bound, "
                  f"sink=FiguresSink(...))`: no rows kept, no CSV), at H = {e['step']:g} s against the "
                  f"scenario's 10 ms:", "",
                  "| run | CPU | wall | real time (CPU) | rms reduction | reduction | max abs(phi - phi_10ms) at 0.1 s points |",
                  "|---|---|---|---|---|---|---|",
                  f"| H = {e['step']:g} s | {e['cpu']:.1f} s | {e['wall']:.1f} s | **{e['realtime_cpu']:.0f}x** | "
                  f"{100 * e['rms_reduction']:.3f} % | {100 * e['reduction']:.3f} % | {e['phi_error']:.2g} rad |",
                  f"| H = 10 ms (reference) | {e['cpu_reference']:.1f} s | {e['wall_reference']:.1f} s | "
                  f"{e['stop_time'] / e['cpu_reference']:.0f}x | {100 * e['rms_reduction_reference']:.3f} % | "
                  f"{100 * e['reduction_reference']:.3f} % | |", "",
                  f"The largest coupling-error estimate at H = {e['step']:g} s: "
                  f"{100 * e['coupling_relative']:.2g} % of its signal's rms (the warning threshold is 0.1 %).", ""]
    a = result.get("assessment")
    if a:
        lines += ["## 6. The cost of one assessment (target: 5 minutes on this 2-core machine)", "",
                  f"`rockiso assess sea-state-5` on its defaults ({a['seeds']} seeds of {a['stop_time']:g} s, "
                  f"the sensitivity twin of the first, H = 0.1 s, {a['workers']} local workers) into a fresh "
                  f"folder, as the command runs it: **{a['wall']:.0f} s wall**, {a['cpu_workers']:.0f} s of "
                  f"the workers' CPU and {a['cpu_parent']:.1f} s of the parent's (load average "
                  f"{a['load']:.1f} at the end; verdict `{a['verdict']}`). On a machine whose two cores "
                  f"are free the wall time approaches (workers' CPU) / 2 plus the parent's.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny counts: checks that it runs")
    ap.add_argument("--repeat", type=int, default=None, help="runs per figure (median); default 7")
    ap.add_argument("--out", default=str(HERE / "README.md"), help="the Markdown report to write")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON on stdout")
    ap.add_argument("--ensemble", action="store_true",
                    help="only the ensemble targets (5, 6), into benchmarks/ensemble.md by default")
    ap.add_argument("--save", metavar="FILE", help="also write the figures as JSON to FILE")
    ap.add_argument("--only", metavar="TARGETS",
                    help="comma-separated targets to measure again (equal_accuracy, setup, engines, "
                         "sweep, fmus_alone), the others taken from --previous (e.g. the sweep's "
                         "efficiency measured again once the machine's two cores are free)")
    ap.add_argument("--previous", metavar="FILE", help="a --save file for the targets --only leaves out")
    args = ap.parse_args(argv)
    if args.ensemble:
        return main_ensemble(args)
    repeat = args.repeat or (1 if args.quick else 7)
    from rockiso.files import atomic_write_bytes

    targets = {"equal_accuracy": lambda tmp: target_equal_accuracy(tmp, args.quick, repeat),
               "setup": lambda tmp: setup_cost(tmp, args.quick, repeat),
               # (whole 600 s runs, but a median of 3 moved by 0.3 on this shared VM: the full count)
               "engines": lambda tmp: target_engines(tmp, args.quick, repeat),
               "sweep": lambda tmp: target_sweep(args.quick, 1 if args.quick else 3),
               "fmus_alone": lambda tmp: target_fmus_alone(args.quick, repeat)}
    only = set(targets) if not args.only else {t.strip() for t in args.only.split(",")}
    if not only <= set(targets) or (only != set(targets) and not args.previous):
        ap.error(f"--only {args.only!r}: valid are {', '.join(targets)}, with --previous FILE for the rest")
    previous = json.loads(Path(args.previous).read_text()) if args.previous else {}
    with tempfile.TemporaryDirectory(prefix="rockiso-bench-") as tmp:
        tmp = Path(tmp)
        result = {"machine": machine(), "repeat": repeat, "quick": args.quick}
        load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        for name, fn in targets.items():
            if name in only:
                result[name] = fn(tmp)
            else:
                result[name] = previous[name]
                result.setdefault("measured_before", {})[name] = previous["machine"]["date"]
        result["load"] = (load_before,
                          os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"))
    command = "python benchmarks/bench.py" + (" --quick" if args.quick else "") + \
        (f" --repeat {args.repeat}" if args.repeat else "") + (f" --only {args.only}" if args.only else "")
    atomic_write_bytes(Path(args.out), markdown(result, command).encode())
    log(f"wrote {args.out}")
    if args.save:
        atomic_write_bytes(Path(args.save), json.dumps(result).encode())
    if args.json:
        print(json.dumps(result))
    return 0


def main_ensemble(args) -> int:
    from rockiso.files import atomic_write_bytes

    out = Path(args.out) if args.out != str(HERE / "README.md") else HERE / "ensemble.md"
    result = {"machine": machine(), "quick": args.quick}
    load_before = os.getloadavg()[0]
    result["ensemble"] = target_ensemble(args.quick)
    with tempfile.TemporaryDirectory(prefix="rockiso-bench-") as tmp:
        result["assessment"] = target_assessment(Path(tmp), args.quick)
    result["load"] = (load_before, os.getloadavg()[0])
    command = "python benchmarks/bench.py --ensemble" + (" --quick" if args.quick else "")
    atomic_write_bytes(out, markdown(result, command).encode())
    log(f"wrote {out}")
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
