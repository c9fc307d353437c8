"""The native loader's thin path (fmu_src/native_fast.c, fmu_src/thin_path.py): a communication
step's fmi2SetReal, fmi2DoStep and fmi2GetReal served without Python where the slave's step is
compiled, with the results, the states and every message of the Python path.

The FMUs are real builds run by fmpy (its FMI 2.0 and 3.0 classes); ``ROCKISO_FMU_STEP=python``
(read by each slave when it is made) gives the Python path to compare with, in the same process.
The Python entries are counted by wrapping the base slave's callbacks in the bundled module that
pythonfmu calls (it looks them up by name at every call).
"""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from fmpy.fmi1 import FMICallException

from fmu_harness import FmuInstance
from rockiso import native_loader

pytestmark = pytest.mark.skipif(native_loader.find_compiler() is None or sys.platform != "linux",
                                reason="the thin path is the native loader's (Linux, a C compiler)")

INPUTS = ("theta", "theta_dot", "theta_ddot")
OUTPUTS = ("phi", "phi_dot", "phi_ddot", "psi", "stop_time", "stop_contacts")
CALLBACKS = ("do_step", "get_real", "set_real", "get_float64", "set_float64")


class Entries:
    """Calls of the base slave's callbacks (every bundled rockiso base module in the process)."""

    def __init__(self, monkeypatch):
        self.counts = dict.fromkeys(CALLBACKS, 0)
        for name, module in list(sys.modules.items()):
            if name.startswith("rockiso_") and name.endswith(".fmu_src.base"):
                for method in CALLBACKS:
                    monkeypatch.setattr(module.RockisoSlave, method, self._counting(getattr(module.RockisoSlave, method), method))

    def _counting(self, fn, name):
        def counted(slave, *args):
            self.counts[name] += 1
            return fn(slave, *args)
        return counted

    def reset(self):
        self.counts = dict.fromkeys(CALLBACKS, 0)


def _motion(t):
    return 0.05 * math.sin(0.7 * t), 0.035 * math.cos(0.7 * t), -0.0245 * math.sin(0.7 * t)


def _run(fmu: FmuInstance, steps: int, h: float = 0.1, t0: float = 0.0):
    rows = []
    t = t0
    for _ in range(steps):
        fmu.set(**dict(zip(INPUTS, _motion(t))))
        fmu.slave.doStep(t, h)  # raises FMICallException unless OK
        rows.append(tuple(fmu.get(*OUTPUTS)))
        t += h
    return rows


def _isolator(path, monkeypatch, python: bool, **params):
    monkeypatch.setenv("ROCKISO_FMU_STEP", "python" if python else "")
    fmu = FmuInstance(path, "iso")
    fmu.initialize(**params)
    return fmu


@pytest.mark.parametrize("params", [{}, {"use_rate_inputs": True, "mu": 8e-4},
                                    {"stop_law": 2, "psi_limit": 0.02, "model": 2}])
def test_the_thin_path_steps_without_python_to_the_same_numbers(built_fmus, monkeypatch, params):
    path = built_fmus["QzsIsolator"]
    reference = _isolator(path, monkeypatch, True, **params)
    expected = _run(reference, 300)
    reference.free()
    fmu = _isolator(path, monkeypatch, False, **params)
    assert any("runs compiled" in m for _, m in fmu.messages), fmu.messages
    entries = Entries(monkeypatch)
    got = _run(fmu, 300)
    assert got == expected  # to the bit
    # no call of the 300 steps entered Python (fmi2SetReal, fmi2DoStep and fmi2GetReal each 300 times)
    assert entries.counts == dict.fromkeys(CALLBACKS, 0), entries.counts
    fmu.free()


def test_a_state_taken_after_thin_steps_continues_bit_identically(built_fmus, monkeypatch):
    path = built_fmus["QzsIsolator"]
    fmu = _isolator(path, monkeypatch, False)
    _run(fmu, 50)
    state = fmu.slave.getFMUstate()
    serialized = fmu.slave.serializeFMUstate(state)
    first = _run(fmu, 50, t0=5.0)
    fmu.slave.setFMUstate(state)
    assert _run(fmu, 50, t0=5.0) == first
    other = _isolator(path, monkeypatch, True)  # the Python step, from the same bytes
    other.slave.setFMUstate(other.slave.deSerializeFMUstate(serialized))
    assert _run(other, 50, t0=5.0) == first
    fmu.slave.freeFMUstate(state)
    fmu.free()
    other.free()


def _messages_of(path, monkeypatch, python: bool, action):
    fmu = _isolator(path, monkeypatch, python)
    _run(fmu, 10)
    fmu.messages.clear()
    status = action(fmu)
    out = (status, [m for _, m in fmu.messages], tuple(fmu.get(*OUTPUTS)))
    fmu.free()
    return out


@pytest.mark.parametrize("case", ["nan input", "input beyond its limit", "step from elsewhere", "nan step",
                                  "step too long", "negative step"])
def test_what_the_thin_path_does_not_take_gets_the_python_answer(built_fmus, monkeypatch, case):
    """Each call the slave would refuse or discard is forwarded: the same status, the same
    message, the same outputs as the Python path."""
    def action(fmu):
        t, h = 1.0, 0.1
        if case == "nan input":
            fmu.set(theta=math.nan)
        elif case == "input beyond its limit":
            fmu.set(theta=4.0)
        elif case == "step from elsewhere":
            t = 3.0
        elif case == "nan step":
            h = math.nan
        elif case == "negative step":
            h = -0.1
        else:
            h = 2e5
        try:
            fmu.slave.doStep(t, h)
        except FMICallException as exc:
            return exc.status
        return 0

    python = _messages_of(built_fmus["QzsIsolator"], monkeypatch, True, action)
    thin = _messages_of(built_fmus["QzsIsolator"], monkeypatch, False, action)
    assert python[0] != 0 and python[1], python
    assert thin == python


def test_fmi3_steps_without_python_to_the_same_numbers(built_fmus_fmi3, monkeypatch):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    path = built_fmus_fmi3["QzsIsolator"]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}

    def run(python: bool):
        monkeypatch.setenv("ROCKISO_FMU_STEP", "python" if python else "")
        s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="QzsIsolator",
                      instanceName="iso3")
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        entries = Entries(monkeypatch)
        rows, t = [], 0.0
        for _ in range(200):
            s.setFloat64([vr[n] for n in INPUTS], list(_motion(t)))
            s.doStep(t, 0.1)
            rows.append(tuple(s.getFloat64([vr[n] for n in OUTPUTS])))
            t += 0.1
        s.terminate()
        s.freeInstance()
        return rows, entries.counts

    expected, _ = run(True)
    got, counts = run(False)
    assert got == expected
    assert counts == dict.fromkeys(CALLBACKS, 0), counts


def _wave(path, monkeypatch, python: bool, **params):
    monkeypatch.setenv("ROCKISO_FMU_STEP", "python" if python else "")
    fmu = FmuInstance(path, "wave")
    fmu.initialize(**params)
    return fmu


@pytest.mark.parametrize("params", [{"mode": 1, "period": 7.3, "ramp_time": 3.0}, {"mode": 2},
                                    {"mode": 3, "n_components": 300, "random_amplitudes": True}])
def test_the_sea_steps_without_python(built_fmus, monkeypatch, params):
    """SeaWave: the harmonic and the chirp to the bit of the Python signal, the irregular sea within
    its stated bound (compiled_sea.bound), and no step entered Python."""
    from rockiso.fmu_src import compiled_sea
    from rockiso.models import sea_wave

    path = built_fmus["SeaWave"]
    names = ("theta", "theta_dot", "theta_ddot")

    def run(fmu):
        rows, t = [], 0.0
        for i in range(2000):
            fmu.slave.doStep(t, 0.1)
            rows.append(tuple(fmu.get(*names)))
            t = (i + 1) * 0.1
        return rows

    python = _wave(path, monkeypatch, True, **params)
    expected = run(python)
    python.free()
    fmu = _wave(path, monkeypatch, False, **params)
    assert any("runs compiled" in m for _, m in fmu.messages), fmu.messages
    entries = Entries(monkeypatch)
    got = run(fmu)
    assert entries.counts == dict.fromkeys(CALLBACKS, 0), entries.counts
    fmu.free()
    if params["mode"] != 3:
        assert got == expected
    else:
        sea = sea_wave.SeaWaveParameters(**params).excitation()
        b = np.array(compiled_sea.bound(sea, 200.0))
        err = np.max(np.abs(np.array(got) - np.array(expected)), axis=0)
        assert np.all(err <= b) and np.any(err > 0), (err, b)


def test_the_sensor_enters_python_about_once_per_two_noise_blocks(built_fmus, monkeypatch):
    path = built_fmus["TiltSensor"]
    names = ("phi", "phi_dot", "phi_ddot")

    def run(python: bool):
        monkeypatch.setenv("ROCKISO_FMU_STEP", "python" if python else "")
        fmu = FmuInstance(path, "sensor").initialize(0.0, lever_arm=0.3, bias_instability=1e-4)
        entries = Entries(monkeypatch)
        rows, t = [], 0.0
        for i in range(3000):  # 300 s at 100 Hz: 30,000 samples, 30 noise blocks
            fmu.set(**dict(zip(names, _motion(t))))
            fmu.slave.doStep(t, 0.1)
            rows.append(fmu.get("phi_measured")[0])
            t = (i + 1) * 0.1
        fmu.free()
        return rows, entries.counts

    expected, _ = run(True)
    got, counts = run(False)
    assert got == expected
    assert counts["get_real"] == counts["set_real"] == 0, counts
    assert 10 <= counts["do_step"] <= 20, counts  # the steps that needed a noise block drawn
