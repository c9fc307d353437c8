"""The FMI-generic base slave (fmu_src/base.py and its parts): units, the state machine, what to_xml
writes, usage errors."""
from __future__ import annotations

import math
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest

from rockiso.fmu_src.units import NO_BASE_UNIT, parse_unit

E = dict(kg=0, m=1, s=2, A=3, K=4, mol=5, cd=6, rad=7)


def exps(**kw):
    e = [0] * 8
    for k, v in kw.items():
        e[E[k]] = v
    return tuple(e)


@pytest.mark.parametrize("unit, expected, factor", [
    ("N.s/m", exps(kg=1, s=-1), 1.0),
    ("N.m.s/rad", exps(kg=1, m=2, s=-1, rad=-1), 1.0),
    ("kg.m2", exps(kg=1, m=2), 1.0),
    ("rad/s2", exps(s=-2, rad=1), 1.0),
    ("m2/s^3", exps(m=2, s=-3), 1.0),
    ("deg/s", exps(s=-1, rad=1), math.pi / 180),
    ("mm", exps(m=1), 1e-3),
    ("Hz", exps(s=-1), 1.0),
    ("1/s", exps(s=-1), 1.0),
])
def test_parse_unit(unit, expected, factor):
    got, f = parse_unit(unit)
    assert got == expected and f == pytest.approx(factor, rel=1e-15)


def test_unknown_unit_symbol_is_an_error():
    with pytest.raises(ValueError, match="unknown symbol 'furlong'"):
        parse_unit("furlong/s")


def test_unit_definitions_match_the_units_used(built_fmus):
    """Every FMU: each Real's unit is defined once, with the base-unit exponents parse_unit gives."""
    names = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
    for path in built_fmus.values():
        with zipfile.ZipFile(path) as z:
            root = ElementTree.fromstring(z.read("modelDescription.xml"))
        defined = {}
        for unit in root.find("UnitDefinitions") or []:
            base = unit.find("BaseUnit")
            if base is None:  # half-integer exponents, which FMI 2 cannot state
                assert unit.get("name") in NO_BASE_UNIT
                continue
            defined[unit.get("name")] = (tuple(int(base.get(n, 0)) for n in names),
                                         float(base.get("factor", 1.0)))
        used = {r.get("unit") for r in root.iter("Real") if r.get("unit")}
        assert used == set(defined) | (used & set(NO_BASE_UNIT)), path.name
        for name, (e, f) in defined.items():
            pe, pf = parse_unit(name)
            assert e == pe and f == pytest.approx(pf), (path.name, name)


def _slave_class():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "fmu_src" / "QzsIsolator" / "rockiso_qzs_isolator.py"
    spec = importlib.util.spec_from_file_location("rockiso_qzs_isolator_from_source", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.QzsIsolator


def test_exit_initialization_checks_every_parameter_again():
    """A value that bypassed the setter is still caught, with a message naming it and its range."""
    from rockiso.models.validation import ParameterError

    slave = _slave_class()(instance_name="inproc")
    slave.enter_initialization_mode()
    slave.c = -3.0  # not through fmi2SetReal
    with pytest.raises(ParameterError, match=r"c = -3.0 N.s/m is out of range: valid is 0 N.s/m <= c <= 1e\+06 N.s/m"):
        slave.exit_initialization_mode()
    assert any("c = -3.0 N.s/m" in m.msg and m.status == 3 for m in slave.log_queue)


@pytest.mark.parametrize("calls, refused, text", [
    ((), "exit_initialization_mode",
     "fmi2ExitInitializationMode is not allowed in state instantiated (allowed in: initialization mode)"),
    (("enter_initialization_mode",), "enter_initialization_mode",
     "fmi2EnterInitializationMode is not allowed in state initialization mode (allowed in: instantiated)"),
    (("enter_initialization_mode",), "setup_experiment",
     "fmi2SetupExperiment is not allowed in state initialization mode (allowed in: instantiated)"),
    ((), "terminate", "fmi2Terminate is not allowed in state instantiated (allowed in: stepComplete)"),
    (("enter_initialization_mode", "exit_initialization_mode", "terminate"), "terminate",
     "fmi2Terminate is not allowed in state terminated (allowed in: stepComplete)"),
])
def test_state_machine_refuses_calls_out_of_order(calls, refused, text):
    """The table of allowed calls (fmu_src/fmi_states.py), in process: each refusal names the call,
    the state and where the call is allowed, and leaves the state as it was."""
    from rockiso.fmu_src.fmi_states import UsageError

    slave = _slave_class()(instance_name="order")
    for call in calls:
        getattr(slave, call)(*((0.0,) if call == "setup_experiment" else ()))
    state = slave._fmi.state
    with pytest.raises(UsageError) as err:
        getattr(slave, refused)(*((0.0,) if refused == "setup_experiment" else ()))
    assert str(err.value) == text
    assert any(text in m.msg for m in slave.log_queue)
    assert slave._fmi.state is state


def test_guid_is_deterministic_from_source():
    cls = _slave_class()
    a = cls(instance_name="a").to_xml().get("guid")
    b = cls(instance_name="b").to_xml().get("guid")
    assert a == b and len(a) == 38


FMI_DISCARD, FMI_ERROR = 2, 3
# (FMU, a fixed Real parameter, an output)
USAGE_CASES = [("QzsIsolator", "k", "phi"), ("SeaWave", "period", "theta"),
               ("TiltSensor", "sample_rate", "phi_measured")]


def _harness():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from fmu_harness import FmuInstance

    return FmuInstance


def _refused(fmu, call, text, status=FMI_ERROR):
    """``call`` returns ``status`` (fmi2Error: FMI 2.0's "the instance can go on") and the log names
    what was wrong."""
    from fmpy.fmi1 import FMICallException

    before = len(fmu.messages)
    with pytest.raises(FMICallException) as err:
        call()
    assert err.value.status == status
    assert any(text in m for _, m in fmu.messages[before:]), fmu.messages[before:]


@pytest.mark.parametrize("name, param, output", USAGE_CASES)
def test_fixed_parameter_and_output_cannot_be_set_after_initialization(built_fmus, name, param,
                                                                       output):
    """Otherwise fmi2GetReal would report a value the model does not use (or a forged output); each
    refusal is fmi2Error and the same instance goes on."""
    FmuInstance = _harness()
    fmu = FmuInstance(built_fmus[name], "fixed").initialize()
    unit = {"k": " N/m", "period": " s", "sample_rate": " Hz"}[param]
    _refused(fmu, lambda: fmu.set(**{param: 7.0}),
             f"{param} cannot be set to 7.0{unit}: it is a fixed parameter")
    _refused(fmu, lambda: fmu.set(**{output: 5.0}), f"{output} cannot be set to 5.0")
    fmu.slave.doStep(0.0, 0.01)  # raises unless OK
    assert fmu.get(output)[0] != 5.0
    fmu.slave.terminate()
    _refused(fmu, lambda: fmu.slave.doStep(0.01, 0.01),
             "fmi2DoStep called after fmi2Terminate (fmi2Reset first)")
    # fmi2Reset makes a terminated instance usable again
    fmu.slave.reset()
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.slave.exitInitializationMode()
    assert fmu.slave.doStep(0.0, 0.01) is None  # fmpy raises on a non-OK status
    fmu.free()
    early = FmuInstance(built_fmus[name], "early")
    _refused(early, lambda: early.slave.doStep(0.0, 0.01),
             "fmi2DoStep called before fmi2ExitInitializationMode")
    early.initialize()
    early.slave.doStep(0.0, 0.01)
    early.free()


# With debug logging off, each rejection is fmi2Error with its message in the
# host's log, and the same instance then initializes and steps.
REJECTIONS = [
    ("QzsIsolator", "k", -5.0, "k = -5.0 N/m is out of range: valid is 0 N/m <= k <= 1e+08 N/m"),
    ("SeaWave", "mode", 3.0, "fmi2SetReal on mode = 3.0: mode is an Integer variable"),
    ("TiltSensor", "phi_measured", 0.5, "phi_measured cannot be set to 0.5 rad: it is an output"),
    ("QzsIsolator", "use_rate_inputs", 1.0,
     "fmi2SetReal on use_rate_inputs = 1.0: use_rate_inputs is a Boolean variable"),
    ("SeaWave", "theta", 0.1, "theta cannot be set to 0.1 rad: it is an output"),
]


@pytest.mark.parametrize("name, var, value, text", REJECTIONS)
def test_rejection_is_an_error_logged_without_debug_logging(built_fmus, name, var, value, text):
    FmuInstance = _harness()
    fmu = FmuInstance(built_fmus[name], "reject", logging=False)
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    vr = fmu.vr[var]
    _refused(fmu, lambda: fmu.slave.setReal([vr], [value]), text)
    assert [s for s, _ in fmu.messages] == [FMI_ERROR]  # only the error: debug logging is off
    fmu.slave.exitInitializationMode()
    rows = fmu.run_grid([u.variable.name for u in fmu.md.outputs], 0.01, 0.05)
    assert np.isfinite(rows).all() and rows[-1, 0] == pytest.approx(0.05)
    fmu.free()


@pytest.mark.parametrize("name", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_unknown_value_references_are_errors(built_fmus, name):
    """pythonfmu raised a KeyError (fmi2Fatal) for them."""
    FmuInstance = _harness()
    fmu = FmuInstance(built_fmus[name], "vr", logging=False).initialize()
    n = len(fmu.md.modelVariables)
    _refused(fmu, lambda: fmu.slave.setReal([n + 7], [1.0]),
             f"fmi2SetReal: no variable has value reference {n + 7} (valid: 0 to {n - 1})")
    _refused(fmu, lambda: fmu.slave.getReal([n]), f"fmi2GetReal: no variable has value reference {n}")
    _refused(fmu, lambda: fmu.slave.setInteger([n], [1]), "fmi2SetInteger: no variable")
    fmu.slave.doStep(0.0, 0.01)
    fmu.free()


@pytest.mark.parametrize("name", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_outputs_declare_no_direct_feedthrough(built_fmus, name):
    from fmpy import read_model_description

    md = read_model_description(str(built_fmus[name]))
    assert md.outputs and all(u.dependencies == [] for u in md.outputs)
    # initialization mode: outputs follow the inputs, so InitialUnknowns keep "depends on all"
    assert {u.variable.name for u in md.initialUnknowns} == {u.variable.name for u in md.outputs}


def _blowup_slave(**params):
    """A slave of the base class whose output is 4 gain at the start and grows by ``gain`` each
    step (mode 1: to inf), or whose step raises a math domain error (mode 2): what the base slave
    must catch, for any FMU built on it."""
    from rockiso.fmu_src.base import RockisoSlave

    class Blowup(RockisoSlave):
        def __init__(self, **kw):
            super().__init__(**kw)
            # (an angle without the motion limit of +-pi: only its overflow is to be caught here)
            self.declare_output("y", "rad", "an output that overflows", limit=math.inf)
            self.declare_parameter("gain", 1.0, "1", "growth per step", 0.0, None)
            self.declare_parameter("mode", 1, "", "1 overflow, 2 math domain error", 1, 2, kind="integer")

        def initialize(self):
            self.y = 4.0 * self.gain

        def step(self, t, h):
            if self.mode == 2:
                math.sqrt(-self.y)
            self.y = self.y * self.gain
            return True

    s = Blowup(instance_name="guard")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    for k, v in params.items():
        setattr(s, k, v)
    return s


def test_a_step_that_overflows_is_discarded_and_keeps_the_last_finite_output():
    s = _blowup_slave(gain=1e150)
    s.exit_initialization_mode()
    assert s.do_step(0.0, 0.5) is True and s.y == 4e150 * 1e150
    assert s.do_step(0.5, 0.5) is False  # 4e300 * 1e150 = inf
    assert s.y == 4e150 * 1e150  # never a non-finite output with OK: the last finite one is kept
    last = s.log_queue[-1]
    assert last.status == 2  # fmi2Discard
    assert "the step from t = 0.5 s (h = 0.5 s) gave y = inf rad, not a finite value" in last.msg
    assert "parameters set away from their defaults: gain = 1e+150" in last.msg


def test_a_step_that_raises_a_math_error_is_discarded_in_words():
    s = _blowup_slave(mode=2)
    s.exit_initialization_mode()
    assert s.do_step(0.0, 0.1) is False
    msg = s.log_queue[-1].msg
    assert "failed: a math function got an argument outside its domain" in msg
    assert "math domain error" not in msg and "mode = 2" in msg


def test_a_non_finite_start_value_is_refused_naming_the_output():
    from rockiso.models.validation import ParameterError

    s = _blowup_slave(gain=1e308)
    with pytest.raises(ParameterError, match=r"y cannot be derived from the parameters; given gain = 1e\+308: "
                                             r"it is inf at the start time, not a finite value"):
        s.exit_initialization_mode()
