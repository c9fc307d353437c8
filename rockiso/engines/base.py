"""The interface every co-simulation engine implements."""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Callable

from ..binding import BoundScenario
from ..errors import RockisoError
from .common import RowSink, RunOutput

__all__ = ["Engine", "ALGORITHM_NAMES", "ENGINES"]

#: The master algorithms, as ``--jacobi``/``--gauss-seidel`` name them -> as people write them.
ALGORITHM_NAMES = {"jacobi": "Jacobi", "gauss-seidel": "Gauss-Seidel"}


class Engine(ABC):
    """A co-simulation engine: runs a bound scenario on the scenario's fixed time grid.

    ``name`` is what ``--engine`` takes, ``algorithms`` the master algorithms it implements (the
    first is its default). An engine hands the rows of a run to a :class:`~.common.RowSink` chunk by
    chunk, so its own memory does not grow with the run's length; only a sink that keeps every row
    (:class:`~.common.ArraySink`, the in-memory :class:`rockiso.results.Results`) does.
    """

    name: str = ""
    description: str = ""
    algorithms: tuple[str, ...] = ("jacobi",)

    def available(self) -> str | None:
        """None when the engine can run here, else why not (a missing package, with the fix)."""
        return None

    def check(self, algorithm: str) -> None:
        """Raise RockisoError unless this engine runs ``algorithm`` here."""
        why = self.available()
        if why:
            raise RockisoError(f"the {self.name} engine cannot run: {why}")
        if algorithm not in self.algorithms:
            mine = " and ".join(ALGORITHM_NAMES.get(a, a) for a in self.algorithms)
            others = [e.name for e in _engines_with(algorithm)]
            if not others:
                raise RockisoError(f"unknown algorithm {algorithm!r}: choose "
                                   f"{' or '.join(ALGORITHM_NAMES)}")
            raise RockisoError(f"the {self.name} engine's fixed-step algorithm is {mine} only: "
                               f"--{algorithm} needs --engine {' or '.join(others)}")

    @abstractmethod
    def run(self, bound: BoundScenario, algorithm: str,
            progress: Callable[[int], None] | None = None, sink: RowSink | None = None) -> RunOutput:
        """Run ``bound`` (already checked with :meth:`check`); ``progress(steps_done)`` if given.
        The rows go to ``sink``; without one they are kept in the returned RunOutput's ``data``."""


#: name -> engine, in the order ``--help`` shows them: filled by the package (``rockiso.engines``),
#: kept here so that an engine can name the others without importing its own package.
ENGINES: dict[str, Engine] = {}


def _engines_with(algorithm: str) -> list[Engine]:
    return [e for e in ENGINES.values() if algorithm in e.algorithms]
