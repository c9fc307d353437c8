"""Co-simulation engines behind one interface (:class:`~.base.Engine`), and their registry.

=========== ==========================================================================
fmpy        rockiso's own master on fmpy (Jacobi, Gauss-Seidel): :mod:`.fmpy_master`
libcosim    libcosim through libcosimpy, from the scenario's .ssp (Jacobi): :mod:`.libcosim`
=========== ==========================================================================

A third engine is a subclass of :class:`Engine` added to :data:`ENGINES`; nothing else changes.
"""
from __future__ import annotations

from ..errors import RockisoError
from .base import ENGINES, Engine
from .common import DeferredInterrupt, RunOutput, RunStats, time_grid
from .fmpy_master import FmpyEngine
from .libcosim import LibcosimEngine

__all__ = ["ENGINES", "DEFAULT_ENGINE", "get_engine", "Engine", "RunOutput", "RunStats",
           "DeferredInterrupt", "time_grid"]

ENGINES.update({e.name: e for e in (FmpyEngine(), LibcosimEngine())})
DEFAULT_ENGINE = "fmpy"


def get_engine(name: str) -> Engine:
    """The engine called ``name``; RockisoError naming the valid ones otherwise."""
    try:
        return ENGINES[name]
    except KeyError:
        raise RockisoError(f"unknown engine {name!r}: choose {' or '.join(ENGINES)}") from None
