"""Export a bound scenario as a self-contained ``.ssp``: SystemStructure.ssd, resources/*.ssv (with the
``--set`` overrides and the experiment applied) and resources/<Model>.fmu, zipped. Written atomically.
"""
from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

from .binding import BoundScenario
from .files import atomic_write_bytes
from .scenario import scenario_files

__all__ = ["write_ssp", "ssp_bytes"]


def ssp_bytes(bound: BoundScenario) -> bytes:
    scn = bound.scenario.copy()
    fmus: dict[str, Path] = {}
    for comp, bc in zip(scn.components, bound.components):
        target = f"resources/{bc.md.coSimulation.modelIdentifier}.fmu"
        if target in fmus and fmus[target] != bc.fmu:
            target = f"resources/{comp.name}_{bc.md.coSimulation.modelIdentifier}.fmu"
        fmus[target] = bc.fmu
        comp.source = target
    buf = io.BytesIO()
    # deterministic archive: fixed member order and timestamps
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for rel, data in scenario_files(scn).items():
            z.writestr(zipfile.ZipInfo(rel, date_time=(2017, 1, 1, 0, 0, 0)), data,
                       compress_type=zipfile.ZIP_DEFLATED)
        for rel, path in fmus.items():
            z.writestr(zipfile.ZipInfo(rel, date_time=(2017, 1, 1, 0, 0, 0)), Path(path).read_bytes(),
                       compress_type=zipfile.ZIP_STORED)
    return buf.getvalue()


def write_ssp(bound: BoundScenario, out: str | os.PathLike) -> Path:
    return atomic_write_bytes(Path(out), ssp_bytes(bound))
