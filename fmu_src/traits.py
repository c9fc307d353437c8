"""What rockiso's own FMUs declare to the hosts that run them, beyond their modelDescription.

- **The input extrapolation**: how an FMU carries its inputs over a communication step. The host's
  coupling-error estimate (rockiso.engines.coupling) predicts each connection as its receiver does.
- **The cost model**: what a stiff set of parameters adds to an FMU's steps. The host refuses up
  front a run that would take too long (rockiso.run.check_isolator_cost).

Each FMU states both where it is defined, in ``fmu_src/<Model>/traits.py`` beside its slave (a host
file, not packed into the FMU), as ``TRAITS = FmuTraits(...)``. The hosts read them by
modelIdentifier through :func:`traits` and never name an FMU; an FMU without that file holds its
inputs constant over a step (FMI 2.0's default without input derivatives) and has no cost model.
"""
from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

__all__ = ["FmuTraits", "StepCost", "traits", "hold", "no_cost", "Extrapolation"]

#: (kind, the inputs it extrapolates together: (value, rate, second rate) or (value,)); the kinds
#: are those of rockiso.engines.coupling.HISTORY ("hold", "taylor2", "hermite5", "newton5").
Extrapolation = tuple[str, tuple[str, ...]]


@dataclass(frozen=True)
class StepCost:
    """What the equations of a component cost beyond the ordinary: their stiffness (``rate``, 1/s,
    e.g. a damper's |d phi''/d phi'|), the evaluations its integrator then takes per second of
    simulated time, and the seconds one evaluation takes (measured)."""

    rate: float
    evaluations_per_second: float
    seconds_per_evaluation: float


def hold(parameter: Callable[[str], Any]) -> Extrapolation:
    """The default extrapolation: every input held over the step."""
    return "hold", ()


def no_cost(values: Mapping[str, Any]) -> StepCost | None:
    """The default cost model: nothing beyond the ordinary."""
    return None


@dataclass(frozen=True)
class FmuTraits:
    """``extrapolation(parameter)``: the FMU's extrapolation, ``parameter(name)`` giving a parameter's
    value (the scenario's, else the FMU's start); ``cost(values)``: its StepCost for the scenario's
    parameter values (name -> value), or None."""

    extrapolation: Callable[[Callable[[str], Any]], Extrapolation] = hold
    cost: Callable[[Mapping[str, Any]], StepCost | None] = no_cost


_LOADED: dict[str, FmuTraits] = {}


def traits(model_identifier: str) -> FmuTraits:
    """The traits the FMU ``model_identifier`` declares (its ``fmu_src/<Model>/traits.py``, loaded once
    per process), or the defaults for any other FMU."""
    found = _LOADED.get(model_identifier)
    if found is None:
        path = Path(__file__).resolve().parent / str(model_identifier) / "traits.py"
        found = FmuTraits()
        if str(model_identifier).isidentifier() and path.is_file():
            spec = importlib.util.spec_from_file_location(f"rockiso_fmu_traits_{model_identifier}", path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            found = module.TRAITS
        _LOADED[model_identifier] = found
    return found
