"""Fixtures and helpers shared by the scenario, engine and ``rockiso run`` tests.

The FMUs come from the session fixture ``built_fmus`` (tests/conftest.py): real pythonfmu builds of
``fmu_src/``, run by fmpy and libcosim. Import the fixtures into a test module with
``from cosim_helpers import scenario_fmus, fmu_env  # noqa: F401``.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rockiso.scenario import SSD_NAME, scenarios_dir

MODELS = ("SeaWave", "QzsIsolator", "TiltSensor")
SCENARIOS = ("paper-T12-A15", "paper-T12-A3", "paper-T3-A15", "paper-T3-A3", "paper-fig12",
             "sea-state-3", "sea-state-4", "sea-state-5", "sea-state-5-bare", "sea-state-6", "sea-state-7", "chirp",
             "sea-state-5-barge")


@pytest.fixture(scope="session")
def scenario_fmus(built_fmus):
    """{modelIdentifier: path} with the three FMUs every scenario uses."""
    missing = [m for m in MODELS if m not in built_fmus]
    if missing:
        pytest.fail(f"fmu_src/ does not build {', '.join(missing)} yet: the scenarios need them")
    return {m: Path(built_fmus[m]) for m in MODELS}


@pytest.fixture
def fmu_env(scenario_fmus, monkeypatch):
    """Point ``rockiso run``'s FMU lookup at the session's build (no rebuild in the CLI tests)."""
    folder = Path(next(iter(scenario_fmus.values()))).parent
    monkeypatch.setenv("ROCKISO_FMU_DIR", str(folder))
    return folder


def copy_scenario(name: str, dest: Path) -> Path:
    """A writable copy of a committed scenario folder (for the malformed-scenario tests)."""
    target = dest / name
    shutil.copytree(scenarios_dir() / name, target)
    assert (target / SSD_NAME).is_file()
    return target


# ------------------------------------------------------------------ exported scenarios (SSP)
SSD_NS = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV_NS = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
OSP_STEP = ".//{http://opensimulationplatform.com/SSP/OSPAnnotations}FixedStepAlgorithm"
SSV_VALUE = {"Real": float, "Integer": int, "Boolean": lambda v: v == "true", "String": str}


def export_scenario(name: str, dest: Path) -> tuple[Path, Path]:
    """``rockiso export NAME`` (the FMUs of ``fmu_env``) into ``dest``: (the .ssp, its unpacked
    folder)."""
    import zipfile

    from rockiso.cli import main

    archive = dest / f"{name}.ssp"
    assert main(["export", name, "--out", str(archive)]) == 0
    folder = dest / f"{name}-ssp"
    with zipfile.ZipFile(archive) as z:
        z.extractall(folder)
    return archive, folder


def read_exported(folder: Path) -> dict:
    """What another tool takes from an unpacked SSP, read with nothing but the standard:

    ``components``  {name: FMU path}, in the SSD's order (the dependency order of the scenarios)
    ``parameters``  {name: [(parameter, SSP type "Real"|"Integer"|"Boolean", value)]}, from the .ssv
    ``connections`` [(start element, start connector, end element, end connector)]
    ``outputs``     ["component.output"], every output connector
    ``step``        the OSP fixed-step annotation's base step [s]
    """
    from xml.etree import ElementTree

    root = ElementTree.parse(folder / "SystemStructure.ssd").getroot()
    system = root.find(f"{SSD_NS}System")
    out = {"components": {}, "parameters": {}, "outputs": [],
           "step": float(root.find(OSP_STEP).get("baseStepSize"))}
    for comp in system.find(f"{SSD_NS}Elements"):
        name = comp.get("name")
        out["components"][name] = folder / comp.get("source")
        params = out["parameters"][name] = []
        for binding in comp.iter(f"{SSD_NS}ParameterBinding"):
            ssv = ElementTree.parse(folder / binding.get("source")).getroot()
            for p in ssv.iter(f"{SSV_NS}Parameter"):
                kind = p[0].tag.split("}")[1]
                params.append((p.get("name"), kind, SSV_VALUE[kind](p[0].get("value"))))
        out["outputs"] += [f"{name}.{c.get('name')}" for c in comp.iter(f"{SSD_NS}Connector")
                           if c.get("kind") == "output"]
    out["connections"] = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                           c.get("endConnector")) for c in system.find(f"{SSD_NS}Connections")]
    return out


def rockiso_run(scenario: str, out: Path, algorithm: str, stop: float,
                overrides: dict | None = None) -> tuple[list[str], "np.ndarray"]:
    """``rockiso run`` (the FMUs of ``fmu_env``): the results' column names and rows."""
    import csv

    import numpy as np

    from rockiso.cli import main

    sets = [a for k, v in (overrides or {}).items() for a in ("--set", f"{k}={v}")]
    assert main(["run", scenario, "--stop-time", repr(stop), f"--{algorithm}", "--out", str(out),
                 *sets]) == 0
    with open(out / "results.csv", newline="") as f:
        names = next(csv.reader(f))
    return names, np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)
