"""Export a bound scenario as a self-contained ``.ssp``: SystemStructure.ssd, resources/*.ssv (with the
``--set`` overrides and the experiment applied) and resources/<Model>.fmu, zipped. Written atomically.

Every member name is a plain relative name inside the archive (letters, digits, ``_ . -`` and ``/``):
parameter files from outside the scenario folder are copied in (rockiso.scenario.portable), and FMU
names come from the modelIdentifier made safe, so no tool unpacks anything of it outside its folder.
"""
from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

from .binding import BoundScenario
from .files import atomic_write_bytes
from .scenario import scenario_files
from .scenario.archive import safe_file_name
from .errors import RockisoError

__all__ = ["SSP_MARK", "write_ssp", "ssp_bytes", "ssp_members", "is_own_export", "check_ssp_target"]

#: the zip comment of every .ssp rockiso exports: what lets an export replace its own file, and
#: nothing else (a user's archive of the same name is never overwritten)
SSP_MARK = b"written by rockiso export"


def ssp_members(bound: BoundScenario) -> list[tuple[str, bytes]]:
    """The archive's members in order, (name, content): SystemStructure.ssd, the .ssv files, the FMUs."""
    scn = bound.scenario.copy()
    fmus: dict[str, Path] = {}
    taken: dict[str, Path] = {}  # lower-case name -> FMU file (one name per file, ignoring case)
    for comp, bc in zip(scn.components, bound.components):
        model = safe_file_name(bc.md.coSimulation.modelIdentifier, "model")
        candidates = [f"resources/{model}.fmu", f"resources/{safe_file_name(comp.name, 'component')}_{model}.fmu"]
        candidates += [f"resources/{model}_{n}.fmu" for n in range(2, len(bound.components) + 2)]
        target = next(t for t in candidates if taken.get(t.lower(), bc.fmu) == bc.fmu)
        taken[target.lower()] = bc.fmu
        fmus[target] = bc.fmu
        comp.source = target
    return list(scenario_files(scn, for_other_tools=True).items()) + [(rel, Path(path).read_bytes()) for rel, path in fmus.items()]


def ssp_bytes(bound: BoundScenario) -> bytes:
    buf = io.BytesIO()
    # deterministic archive: fixed member order and timestamps; FMUs (zips already) stored as they are
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.comment = SSP_MARK
        for rel, data in ssp_members(bound):
            method = zipfile.ZIP_STORED if rel.endswith(".fmu") else zipfile.ZIP_DEFLATED
            z.writestr(zipfile.ZipInfo(rel, date_time=(2017, 1, 1, 0, 0, 0)), data, compress_type=method)
    return buf.getvalue()


def is_own_export(path: str | os.PathLike) -> bool:
    """Whether ``path`` is an .ssp rockiso exported (a zip archive with :data:`SSP_MARK` as its
    comment)."""
    try:
        with zipfile.ZipFile(path) as z:
            return z.comment == SSP_MARK
    except (OSError, zipfile.BadZipFile, ValueError):
        return False


def check_ssp_target(out: str | os.PathLike) -> Path:
    """``out`` if an export may be written there: nothing yet, or an .ssp rockiso exported (which is
    replaced); RockisoError naming ``--out`` otherwise."""
    out = Path(out)
    if out.is_dir():
        raise RockisoError(f"--out {out}: is a folder")
    if (out.exists() or out.is_symlink()) and not (out.is_file() and is_own_export(out)):
        raise RockisoError(f"--out {out}: exists and is not an .ssp rockiso exported (whose zip comment says "
                           f"{SSP_MARK.decode()!r}); rockiso replaces only its own exports: remove it or "
                           f"choose another file name")
    return out


def write_ssp(bound: BoundScenario, out: str | os.PathLike) -> Path:
    return atomic_write_bytes(Path(out), ssp_bytes(bound))
