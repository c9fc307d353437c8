"""rockiso: FMI co-simulation components of a QZS rocking isolator.

The public entry points, importable from here::

    import rockiso
    res = rockiso.run_scenario("sea-state-5", stop_time=60)     # -> rockiso.results.Results

``run_scenario`` (with ``RunOptions``), ``prepare``, ``run_bound`` and ``load`` are :mod:`rockiso.run`'s;
they are loaded on first use, so that ``import rockiso`` (and the physics in ``rockiso.models``) stays light.
"""

from .version import __version__

_RUN_API = ("run_scenario", "RunOptions", "prepare", "run_bound", "load")
__all__ = ["__version__", *_RUN_API]


def __getattr__(name: str):
    if name in _RUN_API:
        from . import run  # on first use: ``import rockiso`` (and rockiso.models) stays light

        return getattr(run, name)
    raise AttributeError(f"module 'rockiso' has no attribute {name!r}")
