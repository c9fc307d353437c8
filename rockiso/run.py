"""Run a scenario: the one entry point over the scenario reader, the FMU binding and the engines.

Example::

    import rockiso
    res = rockiso.run_scenario("sea-state-5", stop_time=60, sets=["isolator.k=150"])
    res.summary()["outputs"]["isolator.phi"]["rms_reduction"]

The steps, each usable on its own: :func:`load` a scenario, :func:`prepare` it (experiment, ``--set``
overrides, binding to the FMUs: every check happens here, before anything runs), then either
:func:`run_bound` it on an engine (``rockiso.engines``) into :class:`~rockiso.results.Results` in
memory, or :func:`run_to_folder`: the rows streamed into results.csv as they come, summary.json and
plot.png beside it, the whole set swapped into the folder at the end (memory bounded whatever the
run's length; the folder holds the complete old set or the complete new one).
"""
from __future__ import annotations

import dataclasses
import math
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Callable

import numpy as np

from .binding import BoundScenario, bind
from .build import built_fmus, pack_data_files
from .case import case_name, check_isolators, check_tables
from .provenance import provenance
from .engines import DEFAULT_ENGINE, get_engine
from .engines.common import CHUNK_ROWS, RowSink, time_slice
from .engines.coupling import DEFAULT_THRESHOLD, MonitoredSink, coupling_specs
from .errors import RockisoError
from .files import release_temp, staging_folder, swap_in
from .fmu_src.traits import StepCost, traits
from .progress import progress_bar
from .results import Results, ResultsFile, RunInfo, CsvSink, check_result_folder, fill_staging
from .scenario import DEFAULT_SCENARIO, Scenario, find_scenario, parse_set, read_scenario
from .engines.fmpy_master import AdaptiveStep, MAX_STEPS_PER_INTERVAL
from .scenario import model as scenario_model

__all__ = ["DEFAULT_SCENARIO", "load", "prepare", "apply_sets", "run_bound", "run_to_folder", "run_scenario", "RunOptions",
           "check_memory", "check_disk", "result_bytes", "csv_bytes_bound", "output_every",
           "auto_tolerance", "wants_auto_step", "DEFAULT_TOLERANCE", "MIN_TOLERANCE", "check_tolerance",
           "adaptive_step_limit", "check_isolator_cost"]


def load(spec: str | os.PathLike | Scenario) -> Scenario:
    """A Scenario from a name under scenarios/, a folder, an .ssd or an .ssp (or a Scenario). A copy
    of a bundled scenario is named by its own folder (rockiso.case.case_name): results, titles and
    default output folders name the case, not the template."""
    if isinstance(spec, Scenario):
        return spec
    scn = read_scenario(find_scenario(str(spec)))
    name = case_name(scn)
    if name != scn.name:
        scn = scn.copy()
        scn.ssd_name, scn.name = scn.name, name
    return scn


def prepare(spec: str | os.PathLike | Scenario, *, stop_time: float | None = None,
            step: float | None = None, sets: list[str] | tuple[str, ...] = (),
            fmus: Mapping[str, os.PathLike] | None = None,
            fmu_dir: str | os.PathLike | None = None) -> BoundScenario:
    """Load, apply the experiment and the sets, build the project's FMUs it names (in ``fmu_dir``;
    none when ``fmus`` are given or it is an .ssp) and bind to them, with the data files its
    components name packed into their FMUs; every check happens here (the seas' RAO tables and the
    isolators' load heights too, on the host: rockiso.case.check_tables and check_isolators)."""
    scn = load(spec).with_experiment(stop_time, step)
    for text in sets:  # syntax first: no FMU needs to be built to reject a malformed --set
        parse_set(text)
    if fmus is None and not scn.is_archive:
        fmus = built_fmus(fmu_dir, names={c.model_identifier for c in scn.components})
    bound = bind(scn, sets, fmus=fmus)
    bound.fmu_dir = Path(fmu_dir) if fmu_dir else None
    pack_data_files(bound, fmu_dir)
    check_tables(bound)
    check_isolators(bound)
    return bound


def apply_sets(bound: BoundScenario, sets: list[str] | tuple[str, ...]) -> BoundScenario:
    """``bound`` with more ``component.parameter=value`` sets, without binding again
    (``BoundScenario.with_sets``); a String parameter that now names a data file gets the build of its
    FMU that carries it, as :func:`prepare` gives it."""
    new = bound.with_sets(sets)
    named = {c for c, p, _ in map(parse_set, sets) if new.component(c).variables[p].type == "String"}
    if named:
        pack_data_files(new, new.fmu_dir, only=named)
    return new


def _n_columns(bound: BoundScenario) -> int:
    return 1 + sum(1 for c in bound.components for v in c.outputs() if v.type == "Real")


def result_bytes(bound: BoundScenario) -> int:
    """Bytes of the in-memory result array of ``bound``: (steps + 1) rows x columns x 8 bytes. The
    whole of what an in-memory run adds that grows with its length (the engines hand their rows over
    in chunks of CHUNK_ROWS; tests/test_long_runs.py measures it)."""
    return (bound.scenario.n_steps + 1) * _n_columns(bound) * 8


def csv_bytes_bound(bound: BoundScenario) -> int:
    """An upper bound of results.csv's size: 24 characters per %.17g value and a separator."""
    return (bound.scenario.n_steps + 2) * _n_columns(bound) * 25


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not on Linux/macOS
        return None


def check_memory(bound: BoundScenario, engine: str = DEFAULT_ENGINE) -> None:
    """Refuse an in-memory run whose result array cannot fit in this machine's available memory (a
    --stop-time with a few zeros too many), before it starts rather than after hours or in a
    traceback. (A run streamed to a folder needs no such check: see :func:`check_disk`.)"""
    need = result_bytes(bound)
    free = _available_memory()
    if free is not None and need > free:
        scn = bound.scenario
        raise RockisoError(f"{scn.n_steps} steps of {scn.step_size:g} s need {need / 2**30:.1f} GiB "
                           f"for the results in memory, more than this machine's {free / 2**30:.1f} GiB "
                           f"available: shorten --stop-time or lengthen --step, or write them to a "
                           f"folder (rockiso run, rockiso.run.run_to_folder)")


def _size(n: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n:.0f} bytes"


def check_disk(bound: BoundScenario, folder: Path, option: str = "--out") -> None:
    """Refuse a streamed run whose results.csv cannot fit on the disk of ``folder``."""
    need = csv_bytes_bound(bound)
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        free = shutil.disk_usage(probe).free
    except OSError:
        return
    if need > free:
        scn = bound.scenario
        raise RockisoError(f"{option} {folder}: {scn.n_steps} steps of {scn.step_size:g} s need up to "
                           f"{_size(need)} for the results on disk, more than the {_size(free)} free "
                           f"there: shorten --stop-time or lengthen --step")


#: Evaluations of a component's equations its FMU's explicit integrator may take over a run because
#: of stiff parameters (a stiff damper): about two minutes at the 2 us an evaluation of the isolator
#: measured. Each FMU declares its cost model (rockiso.fmu_src.traits; the isolator's, with its
#: measurements, in fmu_src/QzsIsolator/traits.py).
MAX_ISOLATOR_EVALUATIONS = 60_000_000


def isolator_cost(bound: BoundScenario, duration: float | None = None) -> list[tuple[str, StepCost, float]]:
    """(component, its StepCost, estimated evaluations over the run) of every component of ``bound``
    whose FMU declares a cost for its parameters (the isolator's error-controlled DOPRI5 with a stiff
    damper): the part of the cost stiff parameters add, over ``duration`` seconds of simulated time
    (default: the scenario's run)."""
    if duration is None:
        duration = float(bound.scenario.stop_time - bound.scenario.start_time)
    found = []
    for comp in bound.components:
        values = {n: p.value for n, p in comp.component.parameters.items()}
        cost = traits(comp.md.coSimulation.modelIdentifier if comp.md.coSimulation else "").cost(values)
        if cost is not None:
            found.append((comp.name, cost, cost.evaluations_per_second * duration))
    return found


def check_isolator_cost(bound: BoundScenario, duration: float | None = None, what: str = "of the run",
                        shorten: str = "shorten the run to at most") -> None:
    """Refuse, before it starts, a run whose isolator's damper would make its explicit integrator
    take more than :data:`MAX_ISOLATOR_EVALUATIONS` evaluations over ``duration`` seconds of
    simulated time (default: the scenario's run), with the figures."""
    for name, cost, evaluations in isolator_cost(bound, duration):
        if evaluations <= MAX_ISOLATOR_EVALUATIONS:
            continue
        rate = cost.rate
        scn = bound.scenario
        if duration is None:
            duration = float(scn.stop_time - scn.start_time)
        longest = MAX_ISOLATOR_EVALUATIONS / cost.evaluations_per_second
        minutes = evaluations * cost.seconds_per_evaluation / 60.0
        raise RockisoError(
            f"component '{name}': its damping makes the equations of motion stiff (damping rate "
            f"|d phi''/d phi'| = {rate:.3g} /s): its explicit integrator needs about {evaluations:.2g} "
            f"evaluations for the {duration:.4g} s {what} (about {minutes:.0f} min), more than the limit "
            f"of {MAX_ISOLATOR_EVALUATIONS:.0e}: {shorten} {longest:.3g} s, or lower "
            f"the damping (the platform follows the deck within a millisecond from c_t = 1e3 N m s/rad "
            f"on); 'rockiso simulate' runs any damping up to the limits (implicit Radau)")


def _engine_and_progress(bound: BoundScenario, engine: str, algorithm: str, progress):
    eng = get_engine(engine)
    eng.check(algorithm)
    check_isolator_cost(bound)  # every run starts here: refused before any FMU is instantiated
    if progress is True:
        progress = progress_bar(bound.scenario.n_steps)
    return eng, progress or None


def _info(bound: BoundScenario, eng, algorithm: str, us_per_step, coupling=None) -> dict:
    scn = bound.scenario
    return dict(scenario=scn.name, engine=eng.name, algorithm=algorithm, step_size=scn.step_size,
                units=bound.output_units(), reference=bound.base_angle_output(), us_per_step=us_per_step,
                coupling=coupling)


def output_every(bound: BoundScenario, output_interval: float | None, option: str = "output_interval") -> int:
    """Communication steps per output row for ``output_interval`` (s; None: every step). It must be a
    whole number of steps and divide the run; RockisoError naming the value otherwise."""
    if output_interval is None:
        return 1
    scn = bound.scenario
    h = float(scn.step_size)
    m = round(float(output_interval) / h) if h > 0 else 0
    if not (m >= 1 and abs(m * h - float(output_interval)) <= 1e-9 * max(1.0, float(output_interval))):
        raise RockisoError(f"{option} {output_interval!r}: must be a whole number of communication steps "
                           f"(h = {h:g} s)")
    if scn.n_steps % m:
        raise RockisoError(f"{option} {output_interval!r}: must divide the run ({scn.n_steps} steps of "
                           f"{h:g} s)")
    return m


def _adaptive(eng, algorithm: str, tolerance: float | None, output_interval: float | None,
              bound: BoundScenario):
    """The AdaptiveStep of ``tolerance`` (None: a fixed step), after checking it can run."""
    if tolerance is None:
        return None

    check_tolerance(tolerance)
    if eng.name != "fmpy" or algorithm != "jacobi":
        raise RockisoError(f"--step auto runs on our master's Jacobi algorithm only (--engine fmpy "
                           f"--jacobi), not {eng.name} {algorithm}")
    if output_interval is not None:
        raise RockisoError("--step auto: the output grid is the scenario's step (or --output-interval "
                           "given to rockiso run): no further output interval")
    return AdaptiveStep(float(tolerance), max_steps_per_interval=adaptive_step_limit(bound))


def adaptive_step_limit(bound: BoundScenario) -> int:
    """The most communication steps ``--step auto`` takes in one interval of ``bound``'s grid:
    MAX_STEPS_PER_INTERVAL, or fewer on a long grid, so that the whole run, rejected intervals
    included (each redone with at least twice the steps, so at most twice the steps it keeps), never
    takes more than the MAX_STEPS a fixed-step run may; RockisoError up front when even 1 an interval
    would."""
    n = max(1, bound.scenario.n_steps)
    most = scenario_model.MAX_STEPS  # read where a fixed-step run's limit is checked, so that both are one
    limit = min(MAX_STEPS_PER_INTERVAL, most // (2 * n))
    if limit < 1:
        raise RockisoError(f"--step auto: {n} intervals of {bound.scenario.step_size:g} s could take "
                           f"{2 * n:.3g} steps with their rejections, more than the limit of {most:.0e} "
                           f"steps a run: lengthen the output interval or shorten the run")
    return limit


def adaptive_summary(adaptive, bound: BoundScenario) -> dict:
    """What summary.json says of an error-controlled step."""
    h = float(bound.scenario.step_size)
    m = adaptive.accepted or [1]
    return {"tolerance": adaptive.tolerance, "steps": adaptive.steps, "rejected": adaptive.rejected,
            "steps_taken": adaptive.work,
            "smallest_step": h / max(m), "largest_step": h / min(m), "output_interval": h,
            "max_steps_per_interval": adaptive.max_steps_per_interval,
            "tolerance_met": adaptive.over_tolerance == 0, "intervals_over_tolerance": adaptive.over_tolerance,
            "intervals": len(adaptive.accepted or ()),
            "largest_estimate_over_tolerance": adaptive.largest_ratio if adaptive.over_tolerance else None}


def _monitored(bound: BoundScenario, sink: RowSink, algorithm: str, every: int,
               threshold: float = DEFAULT_THRESHOLD) -> MonitoredSink:
    """``sink`` behind the coupling-error monitor (Jacobi rows only: see rockiso.engines.coupling)
    and the output decimation."""
    specs = (lambda columns: coupling_specs(bound, columns)) if algorithm == "jacobi" else None
    return MonitoredSink(sink, specs, every, threshold)


def run_bound(bound: BoundScenario, engine: str = DEFAULT_ENGINE, algorithm: str = "jacobi",
              progress: Callable[[int], None] | bool | None = None,
              sink: RowSink | None = None, output_interval: float | None = None,
              tolerance: float | None = None) -> Results | None:
    """Run a prepared scenario into :class:`~rockiso.results.Results` in memory. ``progress``: a
    callback ``f(steps_done)``, or True for a progress bar on stderr when it is a terminal. With a
    ``sink`` (a :class:`~rockiso.engines.common.RowSink`), the rows go there instead and None is
    returned (a :class:`~rockiso.results.FiguresSink` keeps only the summary's figures: no rows).
    ``output_interval`` (s, a whole number of steps dividing the run): rows at that interval only
    (the coupling-error estimates still see every communication point). ``tolerance``: an
    error-controlled communication step (``--step auto``, our master only) within each interval
    of the scenario's step, which is then the output grid (rockiso.engines.fmpy_master.AdaptiveStep)."""
    eng, progress = _engine_and_progress(bound, engine, algorithm, progress)
    every = output_every(bound, output_interval)
    adaptive = _adaptive(eng, algorithm, tolerance, output_interval, bound)
    if sink is not None:
        if adaptive is not None:
            eng.run(bound, algorithm, progress, MonitoredSink(sink), adaptive=adaptive)
        else:
            eng.run(bound, algorithm, progress, _monitored(bound, sink, algorithm, every))
        return None
    check_memory(bound, engine)
    if adaptive is not None:
        out = eng.run(bound, algorithm, progress, adaptive=adaptive)
        info = _info(bound, eng, algorithm, out.stats.us_per_step, out.coupling)
        info["adaptive"] = adaptive_summary(adaptive, bound)
        res = Results.from_columns(out.columns, out.data, **info)
        res.provenance = provenance(bound)
        return res
    out = eng.run(bound, algorithm, progress)
    # the rows in memory go through the coupling monitor (every row) as a stream would, and are
    # decimated in place (a view: no second copy of the run)
    monitored = _monitored(bound, None, algorithm, 1)
    monitored.begin(out.columns, len(out.data))
    for i in range(0, len(out.data), CHUNK_ROWS):
        monitored.write(out.data[i:i + CHUNK_ROWS])
    info = _info(bound, eng, algorithm, out.stats.us_per_step, monitored.report())
    info["output_interval"] = output_interval if every > 1 else None
    data = out.data if every == 1 else np.ascontiguousarray(out.data[::every])
    res = Results.from_columns(out.columns, data, **info)
    res.provenance = provenance(bound)
    return res


def run_to_folder(bound: BoundScenario, out: str | os.PathLike, engine: str = DEFAULT_ENGINE,
                  algorithm: str = "jacobi", progress: Callable[[int], None] | bool | None = None,
                  option: str = "--out", output_interval: float | None = None,
                  tolerance: float | None = None) -> ResultsFile:
    """Run a prepared scenario with its rows streamed into ``out``/results.csv as they come, and
    summary.json and plot.png computed on the way: memory that does not grow with the run's length.
    Everything is written into a staging folder beside ``out`` and swapped in at the end, so ``out``
    holds the complete old result set or the complete new one; a failed or interrupted run leaves it
    as it was. ``out`` must be a new folder or one holding a result set (a run replaces it whole)."""
    eng, progress = _engine_and_progress(bound, engine, algorithm, progress)
    every = output_every(bound, output_interval,
                         "--output-interval" if option.startswith("--") else "output_interval")
    adaptive = _adaptive(eng, algorithm, tolerance, output_interval, bound)
    target = check_result_folder(out, f"{option} {out}")
    check_disk(bound, target, option)
    scn = bound.scenario
    t_first, t_last = time_slice(float(scn.start_time), float(scn.step_size), 0, 0)[0], \
        time_slice(float(scn.start_time), float(scn.step_size), scn.n_steps, scn.n_steps)[0]
    try:
        staging = staging_folder(target)
    except OSError as exc:
        raise RockisoError(f"{option} {out}: cannot create a folder beside it: {exc.strerror or exc}") from None
    stream = CsvSink(staging / "results.csv", t_first, t_last, bound.base_angle_output())
    try:
        try:
            if adaptive is not None:
                stats_out = eng.run(bound, algorithm, progress, stream, adaptive=adaptive)
                coupling = stats_out.coupling
            else:
                monitored = _monitored(bound, stream, algorithm, every)
                stats_out = eng.run(bound, algorithm, progress, monitored)
                coupling = monitored.report()
        finally:
            stream.close()
        info = _info(bound, eng, algorithm, stats_out.stats.us_per_step, coupling)
        info["output_interval"] = output_interval if every > 1 else None
        if adaptive is not None:
            info["adaptive"] = adaptive_summary(adaptive, bound)
        results = ResultsFile(target / "results.csv", stream.figures, RunInfo(**info))
        results.provenance = provenance(bound)
        fill_staging(results, staging)
        swap_in(staging, target)
    except OSError as exc:
        raise RockisoError(f"{option} {out}: cannot write the results: {exc.strerror or exc}") from None
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
        release_temp(staging)
    results.path = Path(out) / "results.csv"
    return results


@dataclass(frozen=True)
class RunOptions:
    """How :func:`run_scenario` runs a scenario, beside what it runs (the scenario, ``stop_time``,
    ``step``, ``sets``) and where its results go (``out``). Each field is also a keyword of
    run_scenario (``run_scenario(name, engine="libcosim")``); an ``options`` object given with such
    keywords is taken with those fields replaced.

    =============== ==================================================================================
    engine          "fmpy" (our master, default) or "libcosim" (see rockiso.engines)
    algorithm       "jacobi" (default, libcosim's) or "gauss-seidel" (fmpy engine only)
    output_interval s: rows at this interval only (a whole number of steps dividing the run); with
                    ``step="auto"`` the grid of the error-controlled step's rows (default: the
                    scenario's step)
    tolerance       the coupling error allowed with ``step="auto"`` (absolute, in each connection's
                    unit; default: the scenario's rockisostep:AdaptiveStep annotation, else 1e-5)
    progress        callback f(steps_done), or True for a progress bar on a terminal
    fmus            {modelIdentifier: path} of built FMUs (default: built on demand, see rockiso.build)
    fmu_dir         where to build/find the FMUs (default: rockiso.paths.scenario_fmu_dir())
    =============== ==================================================================================
    """

    engine: str = DEFAULT_ENGINE
    algorithm: str = "jacobi"
    output_interval: float | None = None
    tolerance: float | None = None
    progress: Callable[[int], None] | bool | None = None
    fmus: Mapping[str, os.PathLike] | None = None
    fmu_dir: str | os.PathLike | None = None


def run_scenario(spec: str | os.PathLike | Scenario = DEFAULT_SCENARIO, *, stop_time: float | None = None,
                 step: float | str | None = None, sets: list[str] | tuple[str, ...] = (),
                 out: str | os.PathLike | None = None, options: RunOptions | None = None,
                 **run_options) -> Results | ResultsFile:
    """Run a scenario and return its :class:`~rockiso.results.Results` (in memory), or, with
    ``out``, its :class:`~rockiso.results.ResultsFile` (streamed into ``out``: :func:`run_to_folder`).

    ============ =====================================================================================
    spec         scenario name under scenarios/, a folder, an .ssd, an .ssp, or a Scenario
    stop_time    s; default: the scenario's DefaultExperiment stopTime
    step         s; default: the scenario's FixedStepAlgorithm baseStepSize (or "auto" when its
                 DefaultExperiment holds a rockisostep:AdaptiveStep annotation); "auto": an
                 error-controlled step (our master, Jacobi) within ``tolerance``, its rows on the
                 grid of ``output_interval``
    sets         ["component.parameter=value", ...] applied over the .ssv parameter sets
    out          a folder: results.csv, summary.json and plot.png streamed there, memory bounded
    options      a :class:`RunOptions` (engine, algorithm, output_interval, tolerance, progress,
                 fmus, fmu_dir); its fields may be given as keywords here too
    ============ =====================================================================================
    """
    unknown = sorted(set(run_options) - {f.name for f in fields(RunOptions)})
    if unknown:  # as Python says it for a keyword of the signature, with the valid ones
        raise TypeError(f"run_scenario() got an unexpected keyword argument {unknown[0]!r} (valid: stop_time, "
                        f"step, sets, out, options and RunOptions' {', '.join(f.name for f in fields(RunOptions))})")
    opts = dataclasses.replace(options or RunOptions(), **run_options)
    spec = load(spec)
    output_interval, tolerance = opts.output_interval, opts.tolerance
    if wants_auto_step(spec, step):
        bound = prepare(spec, stop_time=stop_time, step=output_interval, sets=sets, fmus=opts.fmus,
                        fmu_dir=opts.fmu_dir)
        output_interval, tolerance = None, auto_tolerance(bound, tolerance)
    else:
        if tolerance is not None:
            raise RockisoError(f"tolerance {tolerance!r}: only with step='auto' (--step auto)")
        bound = prepare(spec, stop_time=stop_time, step=step, sets=sets, fmus=opts.fmus, fmu_dir=opts.fmu_dir)
    if out is not None:
        return run_to_folder(bound, out, engine=opts.engine, algorithm=opts.algorithm, progress=opts.progress,
                             option="out", output_interval=output_interval, tolerance=tolerance)
    return run_bound(bound, engine=opts.engine, algorithm=opts.algorithm, progress=opts.progress,
                     output_interval=output_interval, tolerance=tolerance)


#: The coupling error allowed by ``--step auto`` when neither --tolerance nor the scenario says.
DEFAULT_TOLERANCE = 1e-5
#: The smallest tolerance ``--step auto`` takes: below it the coupling-error estimate is the roundoff
#: of the values it bounds (one ulp of pi rad is 4.4e-16; on paper-T3-A3 the estimates of most
#: intervals at 4096 steps lie between 1e-300 and 1e-16), so no number of steps meets it.
MIN_TOLERANCE = 1e-15


def check_tolerance(tolerance, what: str = "--tolerance") -> float:
    """``tolerance`` if ``--step auto`` can take it (MIN_TOLERANCE to 1), else RockisoError naming
    ``what`` (the option, or the scenario's annotation), before any work."""
    if not (isinstance(tolerance, (int, float)) and not isinstance(tolerance, bool) and math.isfinite(tolerance)
            and MIN_TOLERANCE <= tolerance <= 1):
        raise RockisoError(f"{what} {tolerance!r}: valid is {MIN_TOLERANCE:g} <= tolerance <= 1 (the coupling "
                           f"error allowed, absolute in each connection's unit; below {MIN_TOLERANCE:g} it is "
                           f"the roundoff of the values themselves, which no number of steps meets)")
    return float(tolerance)


def auto_tolerance(bound: BoundScenario, tolerance: float | None) -> float:
    """--tolerance if given, else the scenario's (its DefaultExperiment's rockisostep:AdaptiveStep
    annotation), else :data:`DEFAULT_TOLERANCE`; checked (:func:`check_tolerance`)."""
    if tolerance is not None:
        return check_tolerance(tolerance)
    given = bound.scenario.step_tolerance
    if given is None:
        return DEFAULT_TOLERANCE
    return check_tolerance(given, f"{bound.scenario.name}: <rockisostep:AdaptiveStep tolerance=...>")


def wants_auto_step(scenario: Scenario, step) -> bool:
    """``step == "auto"``, or no step given and the scenario asks for an error-controlled one."""
    return step == "auto" or (step is None and scenario.step_tolerance is not None)
