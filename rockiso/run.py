"""Run a scenario: the one entry point over the scenario reader, the FMU binding and the engines.

Example::

    import rockiso
    res = rockiso.run_scenario("sea-state-5", stop_time=60, sets=["isolator.k=150"])
    res.summary()["outputs"]["isolator.phi"]["rms_reduction"]

The steps, each usable on its own: :func:`load` a scenario, :func:`prepare` it (experiment, ``--set``
overrides, binding to the FMUs: every check happens here, before anything runs), :func:`run_bound`
it on an engine (``rockiso.engines``) into :class:`~rockiso.results.Results`.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Callable

from . import progress as _progress
from .binding import BoundScenario, bind
from .engines import DEFAULT_ENGINE, get_engine
from .errors import RockisoError
from .results import Results
from .scenario import DEFAULT_SCENARIO, Scenario, find_scenario, read_scenario

__all__ = ["DEFAULT_SCENARIO", "load", "prepare", "run_bound", "run_scenario", "check_memory"]


def load(spec: str | os.PathLike | Scenario) -> Scenario:
    """A Scenario from a name under scenarios/, a folder, an .ssd or an .ssp (or a Scenario)."""
    if isinstance(spec, Scenario):
        return spec
    return read_scenario(find_scenario(str(spec)))


def prepare(spec: str | os.PathLike | Scenario, *, stop_time: float | None = None,
            step: float | None = None, sets: list[str] | tuple[str, ...] = (),
            fmus: Mapping[str, os.PathLike] | None = None,
            fmu_dir: str | os.PathLike | None = None) -> BoundScenario:
    """Load, apply the experiment and the sets, bind to the FMUs; every check happens here."""
    scn = load(spec).with_experiment(stop_time, step)
    return bind(scn, sets, fmus=fmus, fmu_dir=fmu_dir)


def check_memory(bound: BoundScenario, engine: str = DEFAULT_ENGINE) -> None:
    """Refuse a run whose results cannot fit in this machine's memory (a --stop-time with a few zeros
    too many), before it starts rather than after hours or in a traceback."""
    need = get_engine(engine).memory_bytes(bound)
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not on Linux/macOS
        return
    if need > total:
        scn = bound.scenario
        raise RockisoError(f"{scn.n_steps} steps of {scn.step_size:g} s need {need / 2**30:.1f} GiB "
                           f"for the results, more than this machine's {total / 2**30:.1f} GiB: "
                           f"shorten --stop-time or lengthen --step")


def run_bound(bound: BoundScenario, engine: str = DEFAULT_ENGINE, algorithm: str = "jacobi",
              progress: Callable[[int], None] | bool | None = None) -> Results:
    """Run a prepared scenario. ``progress``: a callback ``f(steps_done)``, or True for a progress
    bar on stderr when it is a terminal."""
    eng = get_engine(engine)
    eng.check(algorithm)
    check_memory(bound, engine)
    scn = bound.scenario
    if progress is True:
        progress = _progress.progress_bar(scn.n_steps)
    out = eng.run(bound, algorithm, progress or None)
    return Results.from_columns(out.columns, out.data, scenario=scn.name, engine=eng.name,
                                algorithm=algorithm, step_size=scn.step_size,
                                units=bound.output_units(), reference=bound.base_angle_output(),
                                us_per_step=out.stats.us_per_step)


def run_scenario(spec: str | os.PathLike | Scenario = DEFAULT_SCENARIO, *, engine: str = DEFAULT_ENGINE,
                 algorithm: str = "jacobi", stop_time: float | None = None, step: float | None = None,
                 sets: list[str] | tuple[str, ...] = (), fmus: Mapping[str, os.PathLike] | None = None,
                 fmu_dir: str | os.PathLike | None = None, progress=None) -> Results:
    """Run a scenario and return its :class:`~rockiso.results.Results`.

    ============ =====================================================================================
    spec         scenario name under scenarios/, a folder, an .ssd, an .ssp, or a Scenario
    engine       "fmpy" (our master, default) or "libcosim" (see rockiso.engines)
    algorithm    "jacobi" (default, libcosim's) or "gauss-seidel" (fmpy engine only)
    stop_time    s; default: the scenario's DefaultExperiment stopTime
    step         s; default: the scenario's FixedStepAlgorithm baseStepSize
    sets         ["component.parameter=value", ...] applied over the .ssv parameter sets
    fmus         {modelIdentifier: path} of built FMUs (default: built on demand, see rockiso.binding)
    fmu_dir      where to build/find the FMUs (default: rockiso.paths.scenario_fmu_dir())
    progress     callback f(steps_done), or True for a progress bar on a terminal
    ============ =====================================================================================
    """
    bound = prepare(spec, stop_time=stop_time, step=step, sets=sets, fmus=fmus, fmu_dir=fmu_dir)
    return run_bound(bound, engine=engine, algorithm=algorithm, progress=progress)
