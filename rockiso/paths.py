"""Where rockiso keeps things between runs: the one cache-root rule of the project.

``$ROCKISO_CACHE`` (default ``~/.cache/rockiso``) holds

- ``fmu/``: every built FMU, named by its model identifier and source content hash (rockiso.build);
- ``scenario-fmus/``: the current build of each FMU that ``rockiso run`` uses (overridden by
  ``$ROCKISO_FMU_DIR`` or ``--fmu-dir``);
- ``unpacked/``: every FMU the fmpy engine ran, unpacked once, named by the hash of the FMU file
  (rockiso.engines.reuse);
- ``step-loop/``: the compiled fixed-step loop of the fmpy engine (rockiso.engines.step_loop).
"""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path

__all__ = ["cache_root", "fmu_build_cache", "scenario_fmu_dir", "unpacked_fmu_cache", "step_loop_cache",
           "package_folder"]


def cache_root() -> Path:
    """``$ROCKISO_CACHE``, else ``~/.cache/rockiso``."""
    env = os.environ.get("ROCKISO_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "rockiso"


def fmu_build_cache() -> Path:
    """The content-addressed store of built FMUs."""
    return cache_root() / "fmu"


def scenario_fmu_dir() -> Path:
    """Where ``rockiso run`` builds (or finds up to date) the FMUs: ``$ROCKISO_FMU_DIR``, else
    ``scenario-fmus`` in the cache root."""
    env = os.environ.get("ROCKISO_FMU_DIR")
    return Path(env) if env else cache_root() / "scenario-fmus"


def unpacked_fmu_cache() -> Path:
    """The content-addressed store of unpacked FMUs."""
    return cache_root() / "unpacked"


def step_loop_cache() -> Path:
    """Where the fmpy engine's compiled step loop is kept, named by the hash of its source."""
    return cache_root() / "step-loop"


def package_folder(name: str) -> Path:
    """The folder of the installed package ``name`` (``rockiso.fmu_src`` -> ``fmu_src/``,
    ``rockiso.models`` -> ``models/``), found without importing it: they are data to the build."""
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover - a broken install
        raise RuntimeError(f"package {name} is not installed as a folder")
    return Path(list(spec.submodule_search_locations)[0]).resolve()
