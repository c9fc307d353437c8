"""The worker side of a sweep: one case run in a worker process (:func:`run_case`), on the sweep's
scenario unpacked from its archive and bound once per process; each case only applies its own sets
(``BoundScenario.with_sets``)."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..binding import BoundScenario
from ..files import temp_folder
from ..run import auto_tolerance, prepare, run_bound, wants_auto_step
from ..scenario import read_scenario

__all__ = ["METRICS", "TEMP_PREFIXES", "CaseFunction", "function_name", "run_case", "keep_archive", "pool_case"]

#: The per-output figures a sweep tabulates (from Results.summary()).
METRICS = ("steady_amplitude", "steady_rms", "rms", "peak", "reduction", "rms_reduction")

#: What a case computes instead of a run's summary: ``f(bound, sets) -> {figure: float}``, ``bound``
#: the sweep's scenario bound in this worker process, ``sets`` the case's own.
CaseFunction = Callable[[BoundScenario, list], dict]


def function_name(function: CaseFunction) -> str:
    """``module:qualname`` of a case function: what a sweep's definition records of it."""
    return f"{function.__module__}:{function.__qualname__}"


class _Prepared:
    """The sweep's scenario in this worker process: unpacked, bound, and its step's tolerance."""

    def __init__(self, archive: bytes, origin: str):
        with temp_folder("rockiso-sweep-") as tmp:
            path = tmp / "scenario.ssp"
            path.write_bytes(archive)
            scn = read_scenario(path)  # unpacks into a folder of its own, alive as long as scn
        scn.origin = Path(origin)  # messages name the scenario the user gave
        self.scenario = scn
        self.bound = prepare(scn)
        # an error-controlled step, as run_scenario would run it (the scenario's annotation)
        self.tolerance = auto_tolerance(self.bound, None) if wants_auto_step(scn, None) else None

    def close(self) -> None:
        self.scenario.unpacked.cleanup()


#: digest -> the sweep's scenario prepared in this worker process (one at a time).
_WORKER_SCENARIOS: dict[str, _Prepared] = {}


#: The $TMPDIR prefixes of what a sweep's worker unpacks: the archive, its scenario, the run's FMUs.
TEMP_PREFIXES = ("rockiso-sweep-", "rockiso-ssp-", "rockiso-run-", "rockiso-libcosim-")


def _worker_scenario(digest: str, archive: bytes, origin: str) -> _Prepared:
    """The sweep's scenario in this worker process, unpacked from ``archive`` and bound once."""
    prepared = _WORKER_SCENARIOS.get(digest)
    if prepared is None:
        for old in _WORKER_SCENARIOS.values():  # a worker that served another sweep: free its copy
            old.close()
        _WORKER_SCENARIOS.clear()
        prepared = _WORKER_SCENARIOS[digest] = _Prepared(archive, origin)
    return prepared


def run_case(job: dict, archive: bytes) -> dict:
    """Run one case (in a worker process): its summary figures, or the error it raised.

    ``job`` holds ``index``, ``case`` (axis -> value text), ``sets`` (the case's own), ``digest``,
    ``origin`` and ``function`` (a :data:`CaseFunction`, or None for the run's summary figures);
    ``archive`` is the sweep's self-contained .ssp (see rockiso.sweep.runner)."""
    row = {"case": job["index"], **job["case"], "error": ""}
    try:
        prepared = _worker_scenario(job["digest"], archive, job["origin"])
        if job.get("function") is not None:  # the caller's own per-case figures
            row.update(job["function"](prepared.bound, list(job["sets"])))
            return row
        summary = run_bound(prepared.bound.with_sets(job["sets"]), tolerance=prepared.tolerance).summary()
        for out, figures in summary["outputs"].items():
            for m in METRICS:
                if figures.get(m) is not None:
                    row[f"{out}:{m}"] = figures[m]
        row["us_per_step"] = summary.get("us_per_step") or float("nan")
    except Exception as exc:  # recorded per case: one bad case does not lose the others
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    return row


_ARCHIVE: list = [b""]  # the sweep's archive, in a local worker process (sent once, at its start)


def keep_archive(archive: bytes) -> None:
    """A local worker process's start: the archive its cases run on (:class:`~.executors.LocalPool`)."""
    _ARCHIVE[0] = archive


def pool_case(job: dict) -> dict:
    """One case on a local worker process, on the archive :func:`keep_archive` kept."""
    return run_case(job, _ARCHIVE[0])
