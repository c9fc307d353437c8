"""The contract every rockiso FMU keeps, as one set of checks applied to each FMU (tests/test_fmu_contract.py):

* its modelDescription passes fmpy's validation and declares state save/restore and serialization;
* every Real variable has a unit defined in its UnitDefinitions (or is one of the case's declared
  dimensionless ones), every parameter a range (or is one of the case's declared unbounded ones),
  and every start value lies inside its variable's range;
* a state saved with fmi2GetFMUstate continues bit-identically after fmi2SetFMUstate and, serialized,
  in another instance that never ran;
* every parameter set beyond its range is refused with fmi2Error and a message naming the variable,
  the value and the valid range, and the instance goes on (it initializes and steps to finite
  outputs);
* fmi2Reset takes an instance back to its start: run again, it gives the same outputs as a fresh one.

What differs per FMU (its inputs and their motion, the parameters that make a state non-trivial, the
step) is a :class:`ContractCase` in :data:`CASES`; a new FMU adds one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmu_harness import FmuInstance
from rockiso.fmu_src.make_reference import isolator_excitation, tilt_sensor_motion

FMI_ERROR = 3


@dataclass(frozen=True)
class ContractCase:
    model: str
    inputs: tuple[str, ...] = ()                # Real inputs, set to motion(t_k) before each step
    motion: Callable[[float], tuple] | None = None
    state_params: dict = field(default_factory=dict)  # away from the defaults: the state carries them
    step: float = 0.01                            # s, the communication step of the state and reset runs
    steps_before: int = 300                       # steps before the state is saved ...
    steps_after: int = 300                        # ... and compared after it
    max_state_bytes: int | None = None            # a serialized state at most this long
    dimensionless: frozenset = frozenset()        # Real variables without a unit, by design
    unbounded: frozenset = frozenset()            # parameters without a min or max, by design


CASES = {c.model: c for c in (
    ContractCase("QzsIsolator", inputs=("theta",), motion=lambda t: isolator_excitation()(t)[:1],
                 state_params=dict(k=250.0, c_t=0.05), steps_before=1500,
                 dimensionless=frozenset({"rtol", "mu", "stop_contacts"}),
                 unbounded=frozenset()),  # every parameter has a range
    # (from test_fmu_seawave: a random sea with its own seed, 20 ms)
    ContractCase("SeaWave", state_params=dict(seed=8, random_amplitudes=True), step=0.02,
                 steps_before=500, steps_after=300,
                 dimensionless=frozenset({"gamma", "roll_damping", "slope_factor"}),
                 unbounded=frozenset({"phase"})),
    # (from test_fmu_tiltsensor: 30 ms is not a multiple of the sample period; 12 s is past the
    # first random block, and the state is parameters and a few numbers, not the block)
    ContractCase("TiltSensor", inputs=("phi", "phi_dot", "phi_ddot"), motion=tilt_sensor_motion,
                 state_params=dict(lever_arm=0.4, bias_instability=1e-4, bias_tau=5.0, random_walk=1e-5,
                                   bias=2e-3, seed=21),
                 step=0.03, steps_before=400, steps_after=500, max_state_bytes=5000),
)}


def _outputs(fmu: FmuInstance) -> list[str]:
    return [v.name for v in fmu.md.modelVariables if v.causality == "output" and v.type == "Real"]


def _steps(fmu: FmuInstance, case: ContractCase, i0: int, i1: int) -> list[list[float]]:
    """The Real outputs after each step i0 .. i1 - 1 (t_i = i step), inputs set from the motion first."""
    out_vr = [fmu.vr[n] for n in _outputs(fmu)]
    in_vr = [fmu.vr[n] for n in case.inputs]
    rows = []
    for i in range(i0, i1):
        t = i * case.step
        if in_vr:
            fmu.slave.setReal(in_vr, list(case.motion(t)))
        fmu.slave.doStep(t, case.step)
        rows.append(fmu.slave.getReal(out_vr))
    return rows


def _started(path, case: ContractCase, name: str, **params) -> FmuInstance:
    return FmuInstance(path, name).initialize(0.0, **params)


# ------------------------------------------------------------------ the checks

def check_model_description(path, case: ContractCase) -> None:
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == case.model
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type == "Real":
            if v.name in case.dimensionless:
                assert not v.unit, f"{v.name} is declared dimensionless but has unit {v.unit}"
            else:
                assert v.unit, f"Real {v.name} has no unit"
                assert v.unit in units, f"{v.name}: unit {v.unit} is not in UnitDefinitions"
        if v.causality == "parameter" and v.type in ("Real", "Integer"):
            bounded = v.min is not None or v.max is not None
            assert bounded != (v.name in case.unbounded), \
                f"parameter {v.name}: range {v.min}..{v.max} (declared unbounded: {v.name in case.unbounded})"
        if v.start is not None and v.type in ("Real", "Integer"):
            start = float(v.start)
            assert math.isfinite(start), v.name
            assert v.min is None or float(v.min) <= start, f"{v.name}: start {start} < min {v.min}"
            assert v.max is None or start <= float(v.max), f"{v.name}: start {start} > max {v.max}"
    assert case.dimensionless <= {v.name for v in md.modelVariables}
    assert case.unbounded <= {v.name for v in md.modelVariables}


def check_state_round_trip(path, case: ContractCase) -> None:
    f = _started(path, case, "saved", **case.state_params)
    g = _started(path, case, "restored")  # the defaults until restored
    try:
        _steps(f, case, 0, case.steps_before)
        state = f.slave.getFMUstate()
        blob = f.slave.serializeFMUstate(state)
        first = _steps(f, case, case.steps_before, case.steps_before + case.steps_after)
        assert np.ptp(np.array(first), axis=0).max() > 0  # the outputs move: a comparison that can fail
        f.slave.setFMUstate(state)
        assert _steps(f, case, case.steps_before, case.steps_before + case.steps_after) == first
        f.slave.setFMUstate(state)  # a state can be restored more than once
        assert _steps(f, case, case.steps_before, case.steps_before + case.steps_after) == first
        g.slave.setFMUstate(g.slave.deSerializeFMUstate(blob))
        assert _steps(g, case, case.steps_before, case.steps_before + case.steps_after) == first
        if case.max_state_bytes is not None:
            assert len(blob) < case.max_state_bytes
        f.slave.freeFMUstate(state)
    finally:
        f.free()
        g.free()


def _beyond(v) -> list:
    """Values just beyond a parameter's declared range (none past a 32-bit integer's)."""
    out = []
    if v.type == "Integer":
        if v.min is not None and int(v.min) > -2 ** 31:
            out.append(int(v.min) - 1)
        if v.max is not None and int(v.max) < 2 ** 31 - 1:
            out.append(int(v.max) + 1)
    else:
        if v.min is not None:
            lo = float(v.min)
            out.append(lo - max(1.0, abs(lo)))
        if v.max is not None:
            hi = float(v.max)
            out.append(hi + max(1.0, abs(hi)))
    return out


def check_bad_values_are_refused(path, case: ContractCase) -> None:
    fmu = FmuInstance(path, "bad")
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    tried = 0
    try:
        for v in fmu.md.modelVariables:
            if v.causality != "parameter" or v.type not in ("Real", "Integer"):
                continue
            for value in _beyond(v):
                fmu.messages.clear()
                with pytest.raises(FMICallException) as err:
                    fmu.set(**{v.name: value})
                assert err.value.status == FMI_ERROR, (v.name, value)
                text = "\n".join(m for _, m in fmu.messages)
                assert f"{v.name} = {value!r}" in text and "is out of range: valid is" in text, (v.name, text)
                tried += 1
        assert tried >= 5
        # the instance goes on, with the values it had
        fmu.slave.exitInitializationMode()
        rows = _steps(fmu, case, 0, 10)
        assert all(math.isfinite(x) for x in rows[-1])
    finally:
        fmu.free()


def check_reset(path, case: ContractCase) -> None:
    fresh = _started(path, case, "fresh", **case.state_params)
    f = _started(path, case, "reset", **case.state_params)
    try:
        want = _steps(fresh, case, 0, case.steps_after)
        _steps(f, case, 0, case.steps_before)  # somewhere else first
        f.slave.terminate()
        f.slave.reset()
        f.initialize(0.0, **case.state_params)
        assert _steps(f, case, 0, case.steps_after) == want
    finally:
        fresh.free()
        f.free()


CHECKS = {"model_description": check_model_description, "state_round_trip": check_state_round_trip,
          "bad_values_are_refused": check_bad_values_are_refused, "reset": check_reset}
