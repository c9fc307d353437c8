"""Shared pytest fixtures.

``built_fmus``: every FMU of ``fmu_src/`` built once per test session into a temporary folder, as
``{model_identifier: Path}``. Builds come from the content-hashed cache (``$ROCKISO_CACHE``, default
``~/.cache/rockiso``), so a session only rebuilds the FMUs whose sources changed.
"""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    from rockiso.build import build_all

    return build_all(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def built_fmus_fmi3(tmp_path_factory):
    """The FMI 3.0 variants of the same FMUs (``build_all(fmi=3)``), as ``{model_identifier: Path}``."""
    from rockiso.build import build_all

    return build_all(tmp_path_factory.mktemp("fmus_fmi3"), fmi=3)


# --- markers by what a test needs --------------------------------------------------------------
#
# Every test gets one of four markers, from what it uses (its fixtures, and the calls in its own
# source and its fixtures' sources), the most demanding first:
#
# - ``host``: a host other than fmpy and libcosim runs an FMU (the C hosts, OMSimulator, ecos,
#   cofmupy, fmu-manipulation-toolbox, a fresh Python 3.8 venv);
# - ``scenario``: a scenario is co-simulated (a run, a sweep, an assessment, the command line);
# - ``fmu``: an FMU is built or run on its own (fmpy, the harness, a slave in process), no scenario;
# - ``physics``: only pure code (the models, the scenario format, files, docs): no FMU.
#
# ``slow`` (long runs) is given by hand. The quick loop for a change to the physics is
# ``pytest -m physics``; for one FMU or the FMI layer ``-m "fmu and not slow"``; docs/development.md
# has their measured times.

import inspect  # noqa: E402
import re  # noqa: E402

NEEDS = ("host", "scenario", "fmu", "physics")
_HOST_FIXTURES = {"host", "host3", "unpacked", "unpacked3", "threads_host", "omsimulator", "ecos", "cofmupy_venv"}
_HOST_MODULES = re.compile(r"^test_(interop_\w+|native_host|loader_advice|leaks|build_no_compiler)$")
_SCENARIO_FIXTURES = {"scenario_fmus", "fmu_env", "degree_fmus"}
_FMU_FIXTURES = {"built_fmus", "built_fmus_fmi3", "probe_fmu"}
_SCENARIO_CALLS = re.compile(
    r"\b(main\(|rockiso_run\(|run_scenario\(|run_bound\(|run_to_folder\(|prepare\(|sweep\(|run_sweep\(|assess\(|"
    r"design\(|operability\(|run_frf\(|run_linear\(|calibrate\(|reproduce\(|FmpySession\(|export_scenario\(|"
    r"write_ssp\(|_sweep_cmd\(|\"-m\", \"rockiso\"|bind\()")
_FMU_CALLS = re.compile(r"\b(build_fmu\(|build_all\(|FmuHarness|fmu_harness|simulate_fmu\(|FMU2Slave|FMU3Slave)")
#: a test module that runs the slaves' code in process (fmu_src), built or not
_FMU_CODE = re.compile(r"rockiso\.fmu_src|spec_from_file_location\(")
_SOURCES: dict = {}


def _source(obj) -> str:
    key = id(obj)
    if key not in _SOURCES:
        try:
            _SOURCES[key] = inspect.getsource(obj)
        except (OSError, TypeError):
            _SOURCES[key] = ""
    return _SOURCES[key]


def _needs(item) -> str:
    names = set(getattr(item, "fixturenames", ()))
    module = item.module.__name__ if getattr(item, "module", None) else ""
    if names & _HOST_FIXTURES or _HOST_MODULES.match(module):
        return "host"
    sources = [_source(item.function)] if hasattr(item, "function") else []
    for defs in getattr(item, "_fixtureinfo", None).name2fixturedefs.values() if hasattr(item, "_fixtureinfo") else ():
        sources += [_source(d.func) for d in defs if getattr(d.func, "__module__", "").startswith("test_")]
    text = "\n".join(sources)
    if names & _SCENARIO_FIXTURES or _SCENARIO_CALLS.search(text):
        return "scenario"
    if names & _FMU_FIXTURES or _FMU_CALLS.search(text) or _FMU_CODE.search(_source(item.module)):
        return "fmu"
    return "physics"


def pytest_configure(config):
    for name, what in (("host", "a host other than fmpy and libcosim runs an FMU"),
                       ("scenario", "a scenario is co-simulated"), ("fmu", "an FMU is built or run on its own"),
                       ("physics", "only pure code (the models, the scenario format, files, docs): no FMU")):
        config.addinivalue_line("markers", f"{name}: {what} (given in tests/conftest.py from what the test uses)")


def pytest_collection_modifyitems(config, items):
    for item in items:
        item.add_marker(_needs(item))
