"""FMU state without pickle (fmu_src/fmu_state.py, the base slave, the native loader's envelope
check) and the bounds on fmi2DoStep, through the real FMUs in fmpy."""
from __future__ import annotations

import pickle
import random
import struct
import sys
import zlib
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from rockiso.fmu_src import fmu_state
from rockiso.fmu_src.fmu_state import StateFormatError

sys.path.insert(0, str(Path(__file__).parent))
from fmu_harness import FmuInstance  # noqa: E402

FMI_DISCARD, FMI_ERROR = 2, 3
NAMES = ["QzsIsolator", "SeaWave", "TiltSensor"]
INPUTS = {"QzsIsolator": ("theta", 0.01), "SeaWave": None, "TiltSensor": ("phi", 0.02)}


def _status(call) -> int:
    try:
        call()
    except FMICallException as err:
        return err.status
    return 0


def _stepped(path, name, n=20, logging=False):
    fmu = FmuInstance(path, name, logging=logging).initialize()
    inputs = INPUTS[fmu.md.modelName]
    fmu.run_grid([u.variable.name for u in fmu.md.outputs], 0.01, n * 0.01,
                 inputs=(inputs[0],) if inputs else (), motion=(lambda t: [inputs[1] * t]) if inputs else None)
    return fmu


class _Exploit:
    """A pickle that would create a file when unpickled."""

    def __init__(self, target):
        self.target = target

    def __reduce__(self):
        return (open, (str(self.target), "w"))


# ----------------------------------------------------------------------------- the format itself
VALUES = {"var.x": 1.5, "var.n": -3, "var.on": True, "slave.history": (0.1, float("nan"), -0.0),
          "fmi.next_time": 1e300, "var.file": "tables/roll_rao \u00e9.csv"}


def test_encode_decode_round_trip_is_exact():
    data = fmu_state.encode("M", "{guid}", VALUES)
    got = fmu_state.decode(data, "M", "{guid}", like=VALUES)
    assert list(got) == list(VALUES)
    assert struct.pack("<3d", *got["slave.history"]) == struct.pack("<3d", *VALUES["slave.history"])
    assert got["var.n"] == -3 and got["var.on"] is True and fmu_state.encode("M", "{guid}", got) == data
    assert got["var.file"] == VALUES["var.file"]


@pytest.mark.parametrize("change, text", [
    (lambda d: d[:-1], "truncated|announces|CRC"),
    (lambda d: d[:20], "truncated|announces"),
    (lambda d: d[:-5] + bytes([d[-5] ^ 1]) + d[-4:], "CRC-32 does not match"),
    (lambda d: fmu_state.MAGIC + struct.pack("<H", 2) + d[10:], "format version 2"),
    (lambda d: pickle.dumps({"var.x": 1.5}), "not a rockiso FMU state"),
])
def test_damaged_bytes_are_refused(change, text):
    with pytest.raises(StateFormatError, match=text):
        fmu_state.decode(change(fmu_state.encode("M", "{guid}", VALUES)), "M", "{guid}", like=VALUES)


def test_every_truncation_and_random_bytes_are_refused():
    data = fmu_state.encode("M", "{guid}", VALUES)
    for n in range(len(data)):
        with pytest.raises(StateFormatError):
            fmu_state.decode(data[:n], "M", "{guid}")
    rng = random.Random(9)
    for _ in range(2000):
        junk = bytes(rng.randrange(256) for _ in range(rng.randrange(200)))
        if rng.random() < 0.5:  # past the magic, into the parser
            junk = fmu_state.MAGIC + struct.pack("<H", 1) + junk
        with pytest.raises(StateFormatError):
            fmu_state.decode(junk, "M", "{guid}")


def test_entries_must_match_the_instance():
    other = dict(VALUES, **{"var.n": 2.0})
    with pytest.raises(StateFormatError, match="'var.n' is of type d, this FMU's is q"):
        fmu_state.decode(fmu_state.encode("M", "{g}", other), "M", "{g}", like=VALUES)
    fewer = {k: v for k, v in VALUES.items() if k != "var.x"}
    with pytest.raises(StateFormatError, match="missing: var.x"):
        fmu_state.decode(fmu_state.encode("M", "{g}", fewer), "M", "{g}", like=VALUES)
    with pytest.raises(StateFormatError, match="another build of M"):
        fmu_state.decode(fmu_state.encode("M", "{h}", VALUES), "M", "{g}")


# ----------------------------------------------------------------------------- through the FMUs
@pytest.mark.parametrize("name", NAMES)
def test_serialized_state_round_trips_bit_identically(built_fmus, name):
    a = _stepped(built_fmus[name], "a")
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    assert bytes(blob).startswith(fmu_state.MAGIC)
    again = a.slave.deSerializeFMUstate(blob)
    assert a.slave.serializeFMUstate(again) == blob
    a.slave.setFMUstate(again)
    assert a.slave.serializeFMUstate(a.slave.getFMUstate()) == blob
    a.free()


@pytest.mark.parametrize("name", NAMES)
def test_foreign_damaged_and_random_state_bytes_are_refused(built_fmus, name, tmp_path):
    fmu = _stepped(built_fmus[name], "target")
    other = next(n for n in NAMES if n != name)
    src = _stepped(built_fmus[other], "source")
    foreign = bytes(src.slave.serializeFMUstate(src.slave.getFMUstate()))
    src.free()
    own = bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))
    md = fmu.md
    cases = [
        (foreign, f"a state of FMU {other}, not of {name}"),
        (own[:-9], "the header announces"),
        (own[:17], "truncated"),
        (own[:-4] + b"\0\0\0\0", "CRC-32 does not match"),
        (pickle.dumps(_Exploit(tmp_path / "pwned")), "not a rockiso FMU state"),
        (fmu_state.encode(name, "{00000000-0000-0000-0000-000000000000}", {"var.x": 1.0}),
         f"another build of {name}"),
    ]
    for blob, text in cases:
        before = len(fmu.messages)
        assert _status(lambda: fmu.slave.deSerializeFMUstate(blob)) == FMI_ERROR, text
        assert any(text in m for _, m in fmu.messages[before:]), (text, fmu.messages[before:])
    rng = random.Random(1000)
    for _ in range(1000):
        junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
        assert _status(lambda: fmu.slave.deSerializeFMUstate(junk)) == FMI_ERROR
    assert not (tmp_path / "pwned").exists()
    # a well-formed envelope (right model, GUID and CRC) around entries of another shape gets past
    # the loader and is refused by the slave when set
    crafted = fmu_state.encode(name, md.guid, {"var.x": 1.0})
    state = fmu.slave.deSerializeFMUstate(crafted)
    before = len(fmu.messages)
    assert _status(lambda: fmu.slave.setFMUstate(state)) == FMI_ERROR
    assert any("the state's entries do not match this FMU's" in m for _, m in fmu.messages[before:])
    # and after all that the instance goes on from where it was
    fmu.slave.doStep(20 * 0.01, 0.01)
    fmu.free()


# ----------------------------------------------------------------------------- doStep bounds
@pytest.mark.parametrize("name", NAMES)
def test_do_step_must_start_where_the_last_one_ended(built_fmus, name):
    """A forward jump (1e300 s) and a jump back without fmi2SetFMUstate are fmi2Error; the instance
    stays at its last communication point, and going back through a state is allowed."""
    fmu = _stepped(built_fmus[name], "jump", n=10)
    t = 10 * 0.01
    early = fmu.slave.getFMUstate()
    fmu.slave.doStep(t, 0.01)
    for bad in (1e300, t + 0.01 + 1e-3, t):
        before = len(fmu.messages)
        assert _status(lambda: fmu.slave.doStep(bad, 0.01)) == FMI_ERROR
        assert any(f"fmi2DoStep from currentCommunicationPoint = {bad!r} s: the last step ended at"
                   in m for _, m in fmu.messages[before:]), fmu.messages[before:]
    fmu.slave.doStep(t + 0.01, 0.01)
    fmu.slave.setFMUstate(early)  # back to t: now a step from t is the right one
    fmu.slave.doStep(t, 0.01)
    assert _status(lambda: fmu.slave.doStep(t, 0.01)) == FMI_ERROR
    fmu.free()


@pytest.mark.parametrize("name, status, text", [
    ("QzsIsolator", FMI_DISCARD, "internal steps of max_substep = 10.0 s; at most 10000 per fmi2DoStep"),
    ("TiltSensor", FMI_DISCARD, "samples at 100.0 Hz; at most 100000 per fmi2DoStep"),
    # a closed form of t: one evaluation at any t, so a long step is as exact as a short one
    ("SeaWave", 0, None),
])
@pytest.mark.parametrize("size", [1e6, 1e300])
def test_huge_step_is_refused_with_a_bounded_cost(built_fmus, name, status, text, size):
    fmu = _stepped(built_fmus[name], "huge", n=3)
    before = len(fmu.messages)
    assert _status(lambda: fmu.slave.doStep(0.03, size)) == status
    if text:
        assert any(text in m for _, m in fmu.messages[before:]), fmu.messages[before:]
        fmu.slave.doStep(0.03, 0.01)  # the discarded step committed nothing
    fmu.free()


def _bundled_state_module(fmu) -> object:
    """The fmu_state module the FMU's slave runs (pythonfmu imports the FMU's own copy)."""
    # its package is resources/rockiso_<hash>/, imported under that name (by whichever copy of
    # the same build this process unpacked first)
    resources = Path(fmu.slave.unzipDirectory, "resources")
    package = next(p.name for p in resources.iterdir() if p.is_dir() and (p / "fmu_src").is_dir())
    return sys.modules[f"{package}.fmu_src.fmu_state"]


@pytest.mark.parametrize("name", NAMES)
def test_a_state_the_instance_wrote_is_restored_without_decoding_others_are_checked(
        built_fmus, name, monkeypatch):
    # A kept instance is reset by restoring its state after fmi2Instantiate; the bytes an
    # instance wrote itself hold values it held, so the base slave restores them without decoding
    # and checking them again. Any other bytes (a state with a valid CRC-32 but an altered value)
    # still go through fmu_state.decode and its checks.
    fmu = _stepped(built_fmus[name], "own")
    module = _bundled_state_module(fmu)
    decoded = []
    real = module.decode
    monkeypatch.setattr(module, "decode", lambda *a, **k: decoded.append(1) or real(*a, **k))
    outputs = [v.valueReference for v in fmu.md.modelVariables if v.causality == "output"]
    state = fmu.slave.getFMUstate()
    at_state = fmu.slave.getReal(outputs)
    blob = bytes(fmu.slave.serializeFMUstate(state))
    t = fmu_state.decode(blob, name, fmu.md.guid)["fmi.next_time"]
    fmu.slave.doStep(t, 0.05)
    assert fmu.slave.getReal(outputs) != at_state
    fmu.slave.setFMUstate(state)
    assert fmu.slave.getReal(outputs) == at_state and decoded == []
    copy = fmu.slave.deSerializeFMUstate(blob)  # the same bytes, from outside: the same values
    fmu.slave.setFMUstate(copy)
    assert fmu.slave.getReal(outputs) == at_state and decoded == []
    values = fmu_state.decode(blob, name, fmu.md.guid)
    key = next(k for k, v in values.items() if k.startswith("var.") and type(v) is float
               and fmu.vars[k[4:]].causality == "output")
    altered = fmu_state.encode(name, fmu.md.guid, dict(values, **{key: float("nan")}))
    assert _status(lambda: fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(altered))) == FMI_ERROR
    assert decoded == [1]
    assert fmu.slave.getReal(outputs) == at_state  # refused: the instance is as it was
    fmu.free()
