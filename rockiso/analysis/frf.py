"""Co-simulated frequency response: stepped-sine sweeps of the QzsIsolator FMU driven by SeaWave.

``run_frf`` sweeps the isolator FMU up and down through frequency (in two worker processes of
:class:`rockiso.workers.WorkerPool`), with the protocol of :mod:`rockiso.models.stepped_sine`: each
frequency is held until the first harmonic of phi settles, then measured over whole periods; the
isolator's state carries from one frequency to the next through a phase-continuous change. Per
frequency it reports the first-harmonic transmissibility |phi_1|/|theta_1| and phase of each
direction, and the jump frequencies where the two directions part; beside them the python-control
Bode of the linearised model with the same parameters and, for the reduced model, the averaging
branches of Eq. (18).

The parts, one concern each:

* :mod:`.frf_plan`: what is swept: the SeaWave -> QzsIsolator scenario (``--set`` checked as for
  ``rockiso run``), the frequency grid, Eq. (18)'s parameters;
* :mod:`.frf_plant`: the stepped-sine plant on the fmpy engine (:class:`rockiso.engines.session.
  FmpySession`: the engine's reuse pool, initialization and Jacobi step; one isolator instance for the
  whole sweep, the wave restarted through fmi2Reset at each frequency, the communication step
  period/``steps_per_period`` so that every period has the same whole number of samples);
* this module: the runner (one job per direction, in worker processes or here) and ``run_frf``;
* :mod:`.frf_result`: :class:`FrfResult`, its JSON, CSV, table and figure.

Example::

    from rockiso.analysis.frf import run_frf
    r = run_frf(math.radians(2.0), model="full", f_min=0.1, f_max=1.0, points=10,
                sets=["isolator.h=-0.025", "isolator.c_t=0.3"])
    r.up.transmissibility, r.up_sweep_jump_hz
"""
from __future__ import annotations

import time
from dataclasses import asdict
from typing import Callable

import numpy as np

from ..errors import RockisoError
from ..models.stepped_sine import SweepProtocol, find_jumps, stepped_sine
from .frf_plan import MODELS, bind_frf, check_amplitude, check_sets, check_sweep_size, eq18_sets, frequencies
from .frf_plant import EnginePlant
from .frf_result import FrfResult, not_run, sweep_from_job
from ..engines.common import DeferredInterrupt
from ..engines.session import FmpySession
from ..run import check_isolator_cost
from ..workers import WorkerPool
from ..workers import report as to_parent
from .linear_compare import component_parameters

__all__ = ["FrfResult", "run_frf", "eq18_sets", "frequencies", "MODELS", "EnginePlant"]


class _Stopped(Exception):
    """The parent asked a worker to stop (Ctrl-C)."""


# ---------------------------------------------------------------------------------- workers

def _sweep_job(job: dict, report: Callable | None = None) -> dict:
    """Run one direction: in a worker process of rockiso.workers (progress goes to the parent), or
    here with ``report``. Ctrl-C (SIGTERM in a worker) is deferred while FMU code runs and stops the
    sweep at the next period (a KeyboardInterrupt inside FMU code would crash the process:
    rockiso.engines.common.DeferredInterrupt), the FMUs freed on the way out (the session's instances
    are kept for reuse only when the sweep completed)."""
    report = report or to_parent
    direction = job["direction"]
    n = len(job["frequencies"])

    def progress(k, f, periods, ok):
        report(direction, k + 1, n, f, periods, ok)

    t_start = time.perf_counter()
    with DeferredInterrupt() as di:
        def check():
            if di.flag[0]:
                raise _Stopped()

        with FmpySession(bind_frf(job["model"], job["sets"], job["fmus"])) as session:
            res = stepped_sine(EnginePlant(session), job["frequencies"], job["amplitude"],
                               SweepProtocol(**job["protocol"]), progress=progress, check=check)
            session.completed = True  # its instances go back to the engine's reuse pool
    return {"frequency_hz": res.frequency_hz.tolist(), "re": res.response.real.tolist(),
            "im": res.response.imag.tolist(), "settled": res.settled.tolist(),
            "periods": res.periods.tolist(), "phi_mean": res.phi_mean.tolist(),
            "wall_time": time.perf_counter() - t_start}


def _run_jobs(jobs: list[dict], parallel: bool, progress) -> list[dict]:
    """The sweeps' results: in worker processes of :class:`rockiso.workers.WorkerPool` (one per
    direction; Ctrl-C stops both at their next period, and neither outlives this process however it
    ends), or one after the other here."""
    if not parallel:
        return _run_here(jobs, progress)

    def on_message(tag, message) -> None:
        if progress:
            progress(*message)

    with WorkerPool(len(jobs), name="rockiso-frf-worker", on_message=on_message,
                    temp_prefixes=("rockiso-run-",)) as pool:
        return pool.map(_sweep_job, jobs)


def _run_here(jobs: list[dict], progress) -> list[dict]:
    """The sweeps one after the other in this process."""
    out = []
    for job in jobs:
        try:
            out.append(_sweep_job(job, report=lambda *a: progress and progress(*a)))
        except _Stopped:
            raise KeyboardInterrupt from None
    return out


# ---------------------------------------------------------------------------------- the sweep

def run_frf(amplitude: float, *, model: str = "full", f_min: float = 0.05, f_max: float = 0.5,
            points: int = 20, spacing: str = "log", sets=(), protocol: SweepProtocol | None = None,
            parallel: bool = True, fmus: dict | None = None, fmu_dir=None,
            progress: Callable | None = None, directions=("up", "down"), label: str = "") -> FrfResult:
    """Stepped-sine sweeps of the isolator FMU; see the module docstring.

    ============ =====================================================================================
    amplitude    theta amplitude [rad]
    model        "full" (model = 1) or "reduced" (model = 2, Eq. 17)
    f_min, f_max frequency range [Hz]; ``points`` frequencies, ``spacing`` "log" (default) or "linear"
    sets         ["isolator.PARAM=VALUE", ...], checked as ``rockiso run`` checks them
    protocol     :class:`~rockiso.models.stepped_sine.SweepProtocol` (hold, settle, measure)
    parallel     the two directions in two worker processes (default) or one after the other here
    fmus         {modelIdentifier: path} of built FMUs (default: built on demand, see binding)
    progress     f(direction, done, total, f_hz, periods, settled) after each frequency
    directions   ("up", "down") (default); one of them alone runs just that sweep (the other is
                 then a copy and no jumps are reported)
    ============ =====================================================================================
    """
    if model not in MODELS:
        raise RockisoError(f"--model = {model!r}: valid is 'full' or 'reduced'")
    check_amplitude(amplitude)
    if not set(directions) <= {"up", "down"} or not directions:
        raise RockisoError(f"directions = {directions!r}: valid is 'up', 'down' or both")
    freqs = frequencies(f_min, f_max, points, spacing)
    proto = protocol or SweepProtocol()
    check_sweep_size(len(freqs), proto)
    sets = list(sets)
    check_sets(sets)
    bound = bind_frf(model, sets, fmus, fmu_dir)
    # the least a direction simulates: every frequency held for the settling test's windows or
    # min_periods; a damper too stiff for the FMU's integrator over that is refused now

    least = float(sum(proto.least_periods / f for f in freqs))
    check_isolator_cost(bound, least, "that a direction of the sweep simulates at least",
                        "choose fewer or higher frequencies so that a direction simulates at most")
    iso = bound.component("isolator")
    params = component_parameters(iso)
    paths = {c.component.model_identifier: str(c.fmu) for c in bound.components}
    jobs = []
    for d in directions:
        jobs.append({"direction": d, "fmus": paths, "model": model, "sets": sets,
                     "frequencies": (freqs if d == "up" else freqs[::-1]).tolist(),
                     "amplitude": float(amplitude), "protocol": asdict(proto)})
    t0 = time.perf_counter()
    out = _run_jobs(jobs, parallel and len(jobs) > 1, progress)
    wall = time.perf_counter() - t0
    sweeps = {d: sweep_from_job(o) for d, o in zip(directions, out)}
    up = sweeps.get("up") or not_run(freqs)
    down = sweeps.get("down") or not_run(freqs)
    if len(sweeps) == 2:
        uj, dj, parted = find_jumps(freqs, up.response, down.response,
                                    settled=up.settled & down.settled)
    else:
        uj = dj = None
        parted = np.zeros(freqs.size, dtype=bool)
    return FrfResult(model, float(amplitude), freqs, up, down, uj, dj, parted, params, sets, proto, wall,
                     parallel and len(jobs) > 1, label)
