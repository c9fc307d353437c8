"""The worker side of a sweep: one case run in a worker process (:func:`run_case`), on the sweep's
scenario unpacked from its archive once per process."""
from __future__ import annotations

import importlib
from pathlib import Path

from ..files import temp_folder
from ..run import run_scenario
from ..scenario import read_scenario

__all__ = ["METRICS", "TEMP_PREFIXES", "run_case", "keep_archive", "pool_case"]

#: The per-output figures a sweep tabulates (from Results.summary()).
METRICS = ("steady_amplitude", "steady_rms", "rms", "peak", "reduction", "rms_reduction")

#: digest -> the scenario unpacked from that archive, in a worker process (one at a time).
_WORKER_SCENARIOS: dict = {}


#: The $TMPDIR prefixes of what a sweep's worker unpacks: the archive, its scenario, the run's FMUs.
TEMP_PREFIXES = ("rockiso-sweep-", "rockiso-ssp-", "rockiso-run-", "rockiso-libcosim-")


def _worker_scenario(digest: str, archive: bytes, origin: str):
    """The sweep's scenario in this worker process, unpacked from ``archive`` once."""
    scn = _WORKER_SCENARIOS.get(digest)
    if scn is None:
        for old in _WORKER_SCENARIOS.values():  # a worker that served another sweep: free its copy
            old.unpacked.cleanup()
        _WORKER_SCENARIOS.clear()
        with temp_folder("rockiso-sweep-") as tmp:
            path = tmp / "scenario.ssp"
            path.write_bytes(archive)
            scn = read_scenario(path)  # unpacks into a folder of its own, alive as long as scn
        scn.origin = Path(origin)  # messages name the scenario the user gave
        _WORKER_SCENARIOS[digest] = scn
    return scn


def run_case(job: dict, archive: bytes) -> dict:
    """Run one case (in a worker process): its summary figures, or the error it raised.

    ``job`` holds ``index``, ``case`` (axis -> value text), ``sets`` (the case's own), ``digest`` and
    ``origin``; ``archive`` is the sweep's self-contained .ssp (see rockiso.sweep.runner)."""
    row = {"case": job["index"], **job["case"], "error": ""}
    try:
        scn = _worker_scenario(job["digest"], archive, job["origin"])
        if job.get("function"):  # a caller's own per-case figures (rockiso.sweep.run_sweep's case_function)
            row.update(_case_function(job["function"])(scn, job["sets"]))
            return row
        summary = run_scenario(scn, sets=job["sets"]).summary()
        for out, figures in summary["outputs"].items():
            for m in METRICS:
                if figures.get(m) is not None:
                    row[f"{out}:{m}"] = figures[m]
        row["us_per_step"] = summary.get("us_per_step") or float("nan")
    except Exception as exc:  # recorded per case: one bad case does not lose the others
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    return row


def _case_function(name: str):
    """``"package.module:function"`` imported: ``function(scenario, sets) -> {figure: float}``."""
    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)


_ARCHIVE: list = [b""]  # the sweep's archive, in a local worker process (sent once, at its start)


def keep_archive(archive: bytes) -> None:
    """A local worker process's start: the archive its cases run on (:class:`~.executors.LocalPool`)."""
    _ARCHIVE[0] = archive


def pool_case(job: dict) -> dict:
    """One case on a local worker process, on the archive :func:`keep_archive` kept."""
    return run_case(job, _ARCHIVE[0])
