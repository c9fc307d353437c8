"""Run a scenario: one entry point over the scenario reader, the FMU binding and the two engines.

Example::

    from rockiso.cosim import run_scenario
    res = run_scenario("sea-state-5", stop_time=60, sets=["isolator.k=150"])
    res.summary()["outputs"]["isolator.phi"]["rms_reduction"]
"""
from __future__ import annotations

import os
from collections.abc import Mapping

from .binding import BoundScenario, bind
from .errors import RockisoError
from .results import Results
from .scenario import Scenario, find_scenario, read_scenario

__all__ = ["ENGINES", "DEFAULT_SCENARIO", "load", "prepare", "run_bound", "run_scenario"]

ENGINES = ("fmpy", "libcosim")
DEFAULT_SCENARIO = "sea-state-5"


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


def _reference(bound: BoundScenario) -> str | None:
    for c in bound.scenario.connections:
        if c.end_connector == "theta":
            return f"{c.start_element}.{c.start_connector}"
    return None


def check_memory(bound: BoundScenario, engine: str = "fmpy") -> None:
    """Refuse a run whose results cannot fit in this machine's memory (a --stop-time with a few zeros
    too many), before it starts rather than after hours or in a traceback."""
    n = bound.scenario.n_steps + 1
    ncol = 1 + sum(1 for c in bound.components for v in c.outputs() if v.type == "Real")
    need = n * ncol * 8 * (3 if engine == "libcosim" else 1)  # libcosim keeps its own samples as well
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not on Linux/macOS
        return
    if need > total:
        raise RockisoError(f"{n - 1} steps of {bound.scenario.step_size:g} s x {ncol} columns need "
                           f"{need / 2**30:.1f} GiB for the results, more than this machine's "
                           f"{total / 2**30:.1f} GiB: shorten --stop-time or lengthen --step")


def run_bound(bound: BoundScenario, engine: str = "fmpy", algorithm: str = "jacobi",
              progress=None) -> Results:
    if engine not in ENGINES:
        raise RockisoError(f"unknown engine {engine!r}: choose {' or '.join(ENGINES)}")
    check_memory(bound, engine)
    stats: list = []
    if engine == "fmpy":
        from .engine import run_fmpy
        columns, data = run_fmpy(bound, algorithm=algorithm, progress=progress, stats=stats)
    else:
        if algorithm != "jacobi":
            raise RockisoError("libcosim's fixed-step algorithm is Jacobi: --gauss-seidel needs --engine fmpy")
        from .engine import _progress_printer
        from .engine_libcosim import run_libcosim
        if progress is True:
            progress = _progress_printer(bound.scenario.n_steps)
        columns, data = run_libcosim(bound, progress=progress or None, stats=stats)
    units = {}
    for c in bound.components:
        for v in c.outputs():
            unit = getattr(v, "unit", None) or (getattr(v.declaredType, "unit", None) if v.declaredType else None)
            if unit:
                units[f"{c.name}.{v.name}"] = unit
    scn = bound.scenario
    return Results.from_columns(columns, data, scenario=scn.name, engine=engine, algorithm=algorithm,
                                step_size=scn.step_size, units=units, reference=_reference(bound),
                                us_per_step=stats[0].us_per_step if stats else None)


def run_scenario(spec: str | os.PathLike | Scenario = DEFAULT_SCENARIO, *, engine: str = "fmpy",
                 algorithm: str = "jacobi", stop_time: float | None = None, step: float | None = None,
                 sets: list[str] | tuple[str, ...] = (), fmus: Mapping[str, os.PathLike] | None = None,
                 fmu_dir: str | os.PathLike | None = None, progress=None) -> Results:
    """Run a scenario and return its :class:`Results`.

    ============ =====================================================================================
    spec         scenario name under scenarios/, a folder, an .ssd, an .ssp, or a Scenario
    engine       "fmpy" (our master, default) or "libcosim"
    algorithm    "jacobi" (default, libcosim's) or "gauss-seidel" (fmpy engine only)
    stop_time    s; default: the scenario's DefaultExperiment stopTime
    step         s; default: the scenario's FixedStepAlgorithm baseStepSize
    sets         ["component.parameter=value", ...] applied over the .ssv parameter sets
    fmus         {modelIdentifier: path} of built FMUs (default: built on demand, see binding)
    fmu_dir      where to build/find the FMUs (default $ROCKISO_FMU_DIR or ~/.cache/rockiso/fmus)
    progress     callback f(steps_done), or True for a progress bar on a terminal
    ============ =====================================================================================
    """
    bound = prepare(spec, stop_time=stop_time, step=step, sets=sets, fmus=fmus, fmu_dir=fmu_dir)
    return run_bound(bound, engine=engine, algorithm=algorithm, progress=progress)
