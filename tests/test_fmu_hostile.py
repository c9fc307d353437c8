"""Every value that enters an FMU is checked before it is used.

Through the real FMUs in fmpy: negative and fractional start times in every FMU (against the models'
own closed forms and a time-shifted run), state bytes with a valid CRC-32 whose entries are set, one
at a time, to NaN, infinities, huge and out-of-range values (fmi2Error every time, the instance
unchanged), and FMUs given another FMU's resources.
"""
from __future__ import annotations

import math
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from rockiso.fmu_src import fmu_state

sys.path.insert(0, str(Path(__file__).parent))
from fmu_harness import FmuInstance  # noqa: E402

FMI_OK, FMI_ERROR, FMI_FATAL = 0, 3, 4
NAMES = ["QzsIsolator", "SeaWave", "TiltSensor"]
INPUTS = {"QzsIsolator": ("theta", 0.01), "SeaWave": None, "TiltSensor": ("phi", 0.02)}


def _status(call) -> int:
    try:
        call()
    except FMICallException as err:
        return err.status
    return FMI_OK


def _outputs(fmu):
    return [u.variable.name for u in fmu.md.outputs]


def _no_traceback(fmu):
    assert not any("Traceback" in m or "unknown error" in m for _, m in fmu.messages), fmu.messages


# ----------------------------------------------------------------------------- start times
@pytest.mark.parametrize("t0", [-100.0, -5.0, -0.001, 0.37, -12.345])
def test_tilt_sensor_starts_at_any_start_time_with_the_models_samples(built_fmus, t0):
    """The sensor's samples before t = 0 exist as after it (the counter-based stream has blocks
    for negative sample indices): the FMU started at t0 < 0 gives the vectorised model's samples
    k = floor(t0 fs) ... (an independent implementation of the same formulas)."""
    from rockiso.models.tilt_sensor import TiltSensorParameters, measure_samples

    fmu = FmuInstance(built_fmus["TiltSensor"], "neg").initialize(t0, noise_density=1e-3, resolution=0.0,
                                                                   bias_instability=1e-3, random_walk=1e-3)
    fs = 100.0
    k0 = math.floor(t0 * fs + 1e-6)
    times = [k / fs for k in range(k0 + 1, k0 + 301)]  # 3 s of sample instants after the start
    rows = fmu.run_times(["phi_measured"], [t0] + times, inputs=("phi",), motion=lambda t: [0.0])
    _no_traceback(fmu)
    p = TiltSensorParameters(noise_density=1e-3, resolution=0.0, bias_instability=1e-3, random_walk=1e-3)
    ref = measure_samples(p, 301, first_sample=k0)
    np.testing.assert_allclose(rows[:, 1], ref, rtol=0, atol=1e-15)
    # the noise before t = 0 is not a copy of the noise after it
    assert not np.allclose(measure_samples(p, 300, first_sample=-300), measure_samples(p, 300))
    fmu.free()


@pytest.mark.parametrize("t0", [-100.0, -5.0, -0.001, 0.37])
def test_isolator_started_at_t0_is_the_run_from_zero_shifted(built_fmus, t0):
    """The isolator is time-invariant: started at t0 and driven by theta(t - t0) it gives the run
    started at 0 under theta(t), shifted by t0 (to round-off in the communication points)."""
    def theta(t):
        return 0.1 * math.sin(2 * math.pi * t / 3.0)

    runs = []
    for start in (0.0, t0):
        fmu = FmuInstance(built_fmus["QzsIsolator"], "shift").initialize(start)
        rows = fmu.run_grid(["phi"], 0.01, start + 3.0, t0=start, inputs=("theta",),
                            motion=lambda t, s=start: [theta(t - s)])
        _no_traceback(fmu)
        runs.append(rows[:, 1])
        fmu.free()
    assert np.max(np.abs(runs[0])) > 1e-3
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("t0", [-100.0, -5.0, -0.001, 0.37])
def test_sea_wave_started_at_t0_gives_its_closed_form(built_fmus, t0):
    from rockiso.models.sea_wave import SeaWaveParameters

    params = dict(mode=1, amplitude=0.2, period=4.0, ramp_time=0.0, phase=0.3)
    fmu = FmuInstance(built_fmus["SeaWave"], "neg").initialize(t0, **params)
    rows = fmu.run_grid(["theta", "theta_dot", "theta_ddot"], 0.05, t0 + 2.0, t0=t0)
    _no_traceback(fmu)
    excitation = SeaWaveParameters(**params).excitation()
    ref = np.array([excitation(t) for t in rows[:, 0]])
    np.testing.assert_allclose(rows[:, 1:], ref, rtol=1e-12, atol=1e-12)
    fmu.free()


# ----------------------------------------------------------------------------- state bytes
def _stepped(path, name, n=20):
    fmu = FmuInstance(path, name).initialize()
    inputs = INPUTS[fmu.md.modelName]
    fmu.run_grid(_outputs(fmu), 0.01, n * 0.01, inputs=(inputs[0],) if inputs else (),
                 motion=(lambda t: [inputs[1] * math.sin(t)]) if inputs else None)
    return fmu


def _bounds(fmu, entry):
    """(min, max) of a variable entry ``var.NAME`` as declared in the modelDescription."""
    v = fmu.vars.get(entry[4:]) if entry.startswith("var.") else None
    if v is None:
        return None, None
    return (float(v.min) if v.min is not None else None, float(v.max) if v.max is not None else None)


def _bad_values(fmu, entry, value, initialized):
    """The invalid values an entry is set to, in turn: NaN, infinities and huge numbers for every
    float, beyond the declared range for a ranged variable, huge and negative counts for integers."""
    lo, hi = _bounds(fmu, entry)
    out = []
    if isinstance(value, bool):
        return [not value] if entry == "slave.sensor.started" else []
    if isinstance(value, int):
        out = [2 ** 62, -2 ** 62]
        if lo is not None:
            out.append(int(math.floor(lo)) - 1)
        if hi is not None:
            out.append(int(math.ceil(hi)) + 1)
        if entry == "fmi.state":
            out += [4, -1]  # FMI states 0 to 3 (a terminated instance is a state like any other)
        if entry == "slave.stepper.n":
            out += [7, -1]
        if entry == "slave.sensor.k_next":
            out += [value + 1, value - 1]
        return out
    out = [math.nan, math.inf, -math.inf]
    for huge in (1e300, -1e300):  # (start times: at most 1e10 s either side)
        if (lo is None or huge >= lo) and (hi is None or huge <= hi):
            if entry.startswith("var.") and fmu.vars[entry[4:]].causality == "parameter":
                continue  # inside the declared range: a value the FMU takes from fmi2SetReal too
        out.append(huge)
    if lo is not None:
        out.append(lo - max(1.0, abs(lo)) * 1e-3)
    if hi is not None:
        out.append(hi + max(1.0, abs(hi)) * 1e-3)
    if entry == "fmi.next_time" and initialized:
        out += [value + 1.0, value - 1.0]  # not where the last step ended
    if entry == "fmi.start_time" and initialized:
        out += [value + 1.0]  # after the last step (an earlier start is another consistent run)
    if entry == "fmi.next_time" and not initialized:
        out = [v for v in out if not math.isnan(v)]  # undefined before initialization: NaN is its one valid value
    return out


def _variants(fmu, values, initialized):
    """(description, values with one entry or one array element replaced) for every bad value."""
    for entry, value in values.items():
        if isinstance(value, tuple):
            for i, x in enumerate(value):
                for bad in [math.nan, math.inf, -math.inf, 1e300, -1e300]:
                    yield f"{entry}[{i}] = {bad!r}", dict(values, **{entry: value[:i] + (bad,) + value[i + 1:]})
        else:
            for bad in _bad_values(fmu, entry, value, initialized):
                yield f"{entry} = {bad!r}", dict(values, **{entry: bad})


def _fuzz(fmu, name):
    own = bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))
    values = fmu_state.decode(own, name, fmu.md.guid)
    tried = accepted = 0
    for what, changed in _variants(fmu, values, values["fmi.state"] >= 2):
        blob = fmu_state.encode(name, fmu.md.guid, changed)  # a valid envelope and CRC-32
        before = len(fmu.messages)
        try:
            state = fmu.slave.deSerializeFMUstate(blob)
        except FMICallException as err:
            status = err.status
        else:
            status = _status(lambda: fmu.slave.setFMUstate(state))
            fmu.slave.freeFMUstate(state)
        tried += 1
        new = fmu.messages[before:]
        if status != FMI_ERROR:
            accepted += 1
            print("ACCEPTED", name, what, status)
            continue
        assert new and all(s == FMI_ERROR for s, _ in new), (what, new)
        assert not any("Traceback" in m for _, m in new), (what, new)
        # the refused state changed nothing
        assert bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())) == own, what
    return tried, accepted


@pytest.mark.parametrize("name", NAMES)
def test_every_entry_of_a_state_set_invalid_with_a_valid_crc_is_fmi2error(built_fmus, name):
    fmu = _stepped(built_fmus[name], "fuzz")
    tried, accepted = _fuzz(fmu, name)
    print(f"{name}: {tried} crafted states after 20 steps, {accepted} accepted")
    assert tried > 50 and accepted == 0
    fmu.slave.doStep(20 * 0.01, 0.01)  # the instance goes on from where it was
    assert all(math.isfinite(v) for v in fmu.get(*_outputs(fmu)))
    fmu.free()


@pytest.mark.parametrize("name", NAMES)
def test_a_state_taken_before_initialization_is_checked_too(built_fmus, name):
    fmu = FmuInstance(built_fmus[name], "early")
    fmu.slave.setupExperiment(startTime=0.0)
    tried, accepted = _fuzz(fmu, name)
    assert tried > 30 and accepted == 0
    fmu.initialize_done = True
    fmu.slave.enterInitializationMode()
    fmu.slave.exitInitializationMode()
    fmu.free()


def test_the_reported_cases(built_fmus):
    """The cases, one by one: a NaN output read back with OK, a NaN next_time (doStep from
    t = 777 accepted), model = 99, phi = 1e300, the sensor's low-pass state inf, its counter 2**62."""
    cases = {"QzsIsolator": [("var.phi", math.nan), ("fmi.next_time", math.nan), ("fmi.next_time", math.inf),
                             ("var.model", 99)],
             "TiltSensor": [("slave.sensor.lp_y", math.inf), ("slave.sensor.k_next", 2 ** 62)]}
    for name, changes in cases.items():
        fmu = _stepped(built_fmus[name], "cases")
        own = bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))
        values = fmu_state.decode(own, name, fmu.md.guid)
        if name == "QzsIsolator":
            v = values["slave.stepper.values"]
            changes.append(("slave.stepper.values", v[:-4] + (1e300,) + v[-3:]))  # phi
        for entry, bad in changes:
            state = fmu.slave.deSerializeFMUstate(fmu_state.encode(name, fmu.md.guid, dict(values, **{entry: bad})))
            before = len(fmu.messages)
            assert _status(lambda: fmu.slave.setFMUstate(state)) == FMI_ERROR, entry
            assert any("state" in m for _, m in fmu.messages[before:]), fmu.messages[before:]
        assert _status(lambda: fmu.slave.doStep(777.0, 0.01)) == FMI_ERROR
        assert fmu.get(_outputs(fmu)[0])[0] == fmu.get(_outputs(fmu)[0])[0]  # not NaN
        fmu.slave.doStep(0.2, 0.01)
        fmu.free()


@pytest.mark.parametrize("name", NAMES)
def test_inputs_beyond_their_limits_are_discarded_with_their_name(built_fmus, name):
    """An angle of 1e300 rad (finite, so it passed before) is no input: the step is discarded
    (fmi2Discard) naming the input and its limit, and the instance goes on with a valid one."""
    if INPUTS[name] is None:
        pytest.skip("SeaWave has no inputs")
    fmu = _stepped(built_fmus[name], "limits", n=3)
    for bad in (1e300, -1e300, 4.0):
        fmu.set(**{INPUTS[name][0]: bad})
        before = len(fmu.messages)
        assert _status(lambda: fmu.slave.doStep(0.03, 0.01)) == 2
        assert any(f"{INPUTS[name][0]} = {bad!r} rad is out of range" in m for _, m in fmu.messages[before:]), \
            fmu.messages[before:]
    fmu.set(**{INPUTS[name][0]: 0.01})
    fmu.slave.doStep(0.03, 0.01)
    fmu.free()


# ----------------------------------------------------------------------------- resources
def _unpacked(path, where):
    with zipfile.ZipFile(path) as z:
        z.extractall(where)
    return where


def _instantiate(unzip, md, resources, guid):
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks

    messages = []
    cb = fmi2CallbackFunctions()
    keep = fmi2CallbackLoggerTYPE(lambda env, n, status, cat, msg: messages.append((status, msg.decode())))
    cb.logger = keep
    cb.allocateMemory, cb.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
    slave = FMU2Slave(guid=guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="foreign")
    from ctypes import byref

    slave.callbacks = cb
    slave._keep = keep
    slave.component = slave.fmi2Instantiate(b"foreign", 1, guid.encode(), Path(resources).as_uri().encode(),
                                            byref(cb), False, True)
    if slave.component is None:
        slave.freeLibrary()
        return None, messages, RuntimeError("fmi2Instantiate returned NULL")
    return slave, messages, None


@pytest.mark.parametrize("binary, resources", [("SeaWave", "TiltSensor"), ("TiltSensor", "SeaWave"),
                                               ("QzsIsolator", "SeaWave")])
def test_an_fmu_given_another_fmus_resources_refuses_with_a_message(built_fmus, tmp_path, binary, resources):
    own = _unpacked(built_fmus[binary], tmp_path / binary)
    other = _unpacked(built_fmus[resources], tmp_path / resources)
    md = read_model_description(str(built_fmus[binary]))
    slave, messages, exc = _instantiate(own, md, other / "resources", md.guid)
    assert slave is None and exc is not None
    assert any("resources" in m and resources in m for _, m in messages), messages
    # its own resources, copied elsewhere, are fine
    shutil.copytree(own / "resources", tmp_path / "copy")
    slave, messages, exc = _instantiate(own, md, tmp_path / "copy", md.guid)
    assert exc is None, messages
    slave.freeInstance()


def test_an_fmu_given_another_fmus_guid_refuses_with_a_message(built_fmus, tmp_path):
    own = _unpacked(built_fmus["TiltSensor"], tmp_path / "t")
    md = read_model_description(str(built_fmus["TiltSensor"]))
    sea = read_model_description(str(built_fmus["SeaWave"]))
    slave, messages, exc = _instantiate(own, md, own / "resources", sea.guid)
    assert slave is None
    assert any("GUID" in m for _, m in messages), messages


# ----------------------------------------------------------------------------- an OS error on a user's name
# A name the operating system refuses (longer than NAME_MAX or PATH_MAX, ENAMETOOLONG) is the user's
# error like any other bad name: fmi2Error with the parameter named, and the instance goes on.
LONG_NAMES = ["a" * 300 + ".csv", "d/" * 2100 + "t.csv"]


@pytest.mark.parametrize("value", LONG_NAMES + ["x\x00y.csv"], ids=["300-chars", "4200-chars", "nul"])
def test_a_table_name_the_os_refuses_is_a_refusal_naming_it(value, tmp_path):
    from rockiso.models.rao_table import RaoTableError, resolve_table_path

    with pytest.raises(RaoTableError, match=r"rao_file = .*cannot be looked up in the resources folder") as err:
        resolve_table_path(value, tmp_path)
    assert len(str(err.value)) < 400 and "\n" not in str(err.value)


@pytest.fixture(scope="module")
def table_seawave(tmp_path_factory):
    from rockiso.build import build_fmu
    from rockiso.scenario import scenarios_dir

    return build_fmu("SeaWave", tmp_path_factory.mktemp("table"),
                     data={"roll_rao.csv": scenarios_dir() / "sea-state-5-barge" / "resources" / "roll_rao.csv"})


@pytest.mark.parametrize("value", LONG_NAMES, ids=["300-chars", "4200-chars"])
def test_a_long_rao_file_through_fmi2setstring_is_fmi2error_and_the_instance_goes_on(table_seawave, value):
    fmu = FmuInstance(table_seawave, "long")
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.set(roll_model=2, rao_file=value)
    assert _status(fmu.slave.exitInitializationMode) == FMI_ERROR
    assert any(s == FMI_ERROR and "rao_file" in m and "File name too long" in m for s, m in fmu.messages), fmu.messages
    assert not any(s == FMI_FATAL for s, _ in fmu.messages)
    fmu.set(rao_file="roll_rao.csv", heading=120.0)
    fmu.slave.exitInitializationMode()
    fmu.slave.doStep(0.0, 0.5)
    assert math.isfinite(fmu.get("theta")[0])
    fmu.free()


@pytest.mark.parametrize("value", LONG_NAMES, ids=["300-chars", "4200-chars"])
def test_a_crafted_state_with_a_long_rao_file_and_a_valid_crc_is_fmi2error(table_seawave, value):
    fmu = FmuInstance(table_seawave, "state").initialize(roll_model=2, heading=120.0, rao_file="roll_rao.csv")
    fmu.slave.doStep(0.0, 0.5)
    own = bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))
    values = fmu_state.decode(own, "SeaWave", fmu.md.guid)
    assert values["var.rao_file"] == "roll_rao.csv"
    blob = fmu_state.encode("SeaWave", fmu.md.guid, dict(values, **{"var.rao_file": value}))
    state = fmu.slave.deSerializeFMUstate(blob)
    before = len(fmu.messages)
    assert _status(lambda: fmu.slave.setFMUstate(state)) == FMI_ERROR
    new = fmu.messages[before:]
    assert new and all(s == FMI_ERROR for s, _ in new) and any("rao_file" in m for _, m in new), new
    assert bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())) == own  # nothing changed
    fmu.slave.doStep(0.5, 0.5)
    fmu.free()
