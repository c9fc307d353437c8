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
             "sea-state-3", "sea-state-4", "sea-state-5", "sea-state-6", "sea-state-7", "chirp")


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
