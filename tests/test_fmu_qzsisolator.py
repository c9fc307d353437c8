"""QzsIsolator.fmu: the real FMU, built by pythonfmu, run by fmpy and libcosim.

Accuracy is measured against an independent monolithic reference: scipy's DOP853 on the same model
with the exact base motion (rockiso.models.qzs_dynamics.simulate), at a tolerance far below the
figures checked. What every FMU keeps (validation, units, ranges, state round trip, refused bad
values, reset) is tests/test_fmu_contract.py.
"""
from __future__ import annotations

import gc
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from rockiso.fmu_src.make_reference import ISOLATOR_CASE, isolator_excitation
from rockiso.models.qzs_dynamics import FullMechanism, ReducedModel, simulate
from rockiso.models.qzs_params import IsolatorParameters

sys.path.insert(0, str(Path(__file__).parent))
from fmu_harness import FmuInstance, is_finite, run_isolator  # noqa: E402

FOLDER = Path(__file__).resolve().parents[1] / "fmu_src" / "QzsIsolator"
REFERENCE_CSV = FOLDER / "QzsIsolator_out.csv"
# The accuracy case: 15 deg, 12 s period, smooth 3-period ramp, 120 s, full mechanism
# (the case of the reference result fmu_src/make_reference.py writes)
CASE = isolator_excitation()
T_END = ISOLATOR_CASE["t_end"]
FMI_DISCARD, FMI_ERROR = 2, 3


@pytest.fixture(scope="module")
def fmu_path(built_fmus):
    return built_fmus["QzsIsolator"]


@pytest.fixture(scope="module")
def reference():
    """phi of the full mechanism at t = n * 10 ms, DOP853 at rtol 1e-13 (tighter than the 1e-11 asked)."""
    t = np.arange(int(round(T_END / 0.01)) + 1) * 0.01
    return simulate(FullMechanism(IsolatorParameters()), CASE, T_END, t_eval=t, rtol=1e-13, atol=1e-15)


def new(fmu_path, name="isolator", **params) -> FmuInstance:
    fmu = FmuInstance(fmu_path, name)
    return fmu.initialize(**params)


def max_phi_error(fmu_path, reference, step, rate_inputs, **params) -> float:
    fmu = new(fmu_path, use_rate_inputs=rate_inputs, **params)
    try:
        t, out = run_isolator(fmu, CASE, T_END, step, rate_inputs)
    finally:
        fmu.free()
    k = int(round(step / 0.01))
    ref = reference.phi[::k]
    assert len(ref) == len(t)
    return float(np.max(np.abs(out[:, 0] - ref)))


# ----------------------------------------------------------------------------- modelDescription


# The contract: name -> (causality, unit). Units as written in the modelDescription.
CONTRACT = {
    "theta": ("input", "rad"), "theta_dot": ("input", "rad/s"), "theta_ddot": ("input", "rad/s2"),
    "phi": ("output", "rad"), "phi_dot": ("output", "rad/s"), "phi_ddot": ("output", "rad/s2"),
    "psi": ("output", "rad"), "h": ("parameter", "m"), "k": ("parameter", "N/m"),
    "c": ("parameter", "N.s/m"), "c_t": ("parameter", "N.m.s/rad"), "phi0": ("parameter", "rad"),
    "phi_dot0": ("parameter", "rad/s"), "I_phi": ("parameter", "kg.m2"),
    "lambda1": ("parameter", "N.m"), "lambda2": ("parameter", "N.m"),
    "lambda3": ("parameter", "N.m"), "max_substep": ("parameter", "s"), "mu": ("parameter", None),
    "rtol": ("parameter", None), "atol": ("parameter", "rad"),
    # The end stop
    "psi_limit": ("parameter", "rad"), "stop_stiffness": ("parameter", "N.m/rad"),
    "stop_damping": ("parameter", "N.m.s/rad"), "stop_alpha": ("parameter", "s/rad"),
    "stop_time": ("output", "s"), "stop_contacts": ("output", None),  # a whole number
}


@pytest.fixture(scope="module")
def variables(fmu_path):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    return md, {x.name: x for x in md.modelVariables}


@pytest.mark.parametrize("name", CONTRACT)
def test_contract_variable_has_its_causality_and_unit(variables, name):
    _, v = variables
    assert (v[name].causality, v[name].unit) == CONTRACT[name]


def test_model_and_rate_switches_are_fixed_integer_and_boolean(variables):
    _, v = variables
    assert (v["model"].type, v["model"].variability, v["model"].start) == ("Integer", "fixed", "1")
    assert (v["model"].min, v["model"].max) == ("1", "2")
    assert (v["use_rate_inputs"].type, v["use_rate_inputs"].variability,
            v["use_rate_inputs"].start) == ("Boolean", "fixed", "false")


def test_integrator_switch_and_tolerances(variables):
    _, v = variables
    assert (v["integrator"].type, v["integrator"].start, v["integrator"].variability) == \
        ("Integer", "1", "fixed")
    assert (v["integrator"].min, v["integrator"].max) == ("1", "2")
    assert (float(v["rtol"].start), float(v["atol"].start)) == (1e-8, 1e-10)
    assert float(v["max_substep"].start) == 10.0


def test_defaults_and_ranges(variables):
    _, v = variables
    starts = {n: float(v[n].start) for n in ("k", "c", "c_t", "mu")}
    assert starts == {"k": 200.0, "c": 10.0, "c_t": 0.0, "mu": 0.0}
    assert float(v["h"].start) == IsolatorParameters().h  # the critical height, round-tripped exactly
    assert abs(float(v["h"].start) + 0.036870) < 1e-6
    assert float(v["k"].min) == 0.0
    # (up to 10 s, so that one error-controlled step can cover a long window)
    assert (float(v["max_substep"].min), float(v["max_substep"].max)) == (1e-6, 10.0)


def test_outputs_are_calculated_and_every_real_has_a_defined_unit(variables):
    md, v = variables
    outputs = ["phi", "phi_dot", "phi_ddot", "psi", "stop_time", "stop_contacts"]
    for out in outputs:
        assert v[out].start is None and v[out].initial == "calculated"
    assert [u.variable.name for u in md.initialUnknowns] == outputs
    assert (v["stop_contacts"].type, v["stop_law"].type, v["stop_law"].start) == \
        ("Real", "Integer", "0")  # the end stop is off by default
    reals = [x for x in md.modelVariables if x.type == "Real"
             and x.name not in ("mu", "rtol", "stop_contacts")]
    assert all(x.unit for x in reals), [x.name for x in reals if not x.unit]
    assert {u.name for u in md.unitDefinitions} >= {x.unit for x in reals}


# ----------------------------------------------------------------------------- accuracy
def test_accuracy_with_rate_inputs(fmu_path, reference):
    assert max_phi_error(fmu_path, reference, 0.01, True) <= 1e-7


def test_accuracy_with_estimated_rates(fmu_path, reference):
    assert max_phi_error(fmu_path, reference, 0.01, False) <= 1e-6


@pytest.mark.parametrize("rate_inputs, steps", [(True, (0.16, 0.08, 0.04)),
                                                (False, (0.08, 0.04, 0.02))])
def test_error_shrinks_at_fourth_order(fmu_path, reference, rate_inputs, steps):
    errors = [max_phi_error(fmu_path, reference, h, rate_inputs) for h in steps]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(3.6 <= p <= 4.6 for p in orders), (errors, orders)


def test_matches_checked_in_reference_result(fmu_path):
    data = np.genfromtxt(REFERENCE_CSV, delimiter=",", names=True)
    fmu = new(fmu_path)
    try:
        t, out = run_isolator(fmu, CASE, T_END, 0.01, False, outputs=("phi", "phi_dot", "psi"))
    finally:
        fmu.free()
    idx = np.rint(data["time"] / 0.01).astype(int)
    assert np.allclose(t[idx], data["time"], atol=1e-12)
    assert np.allclose([CASE(x)[0] for x in data["time"]], data["theta"], rtol=0, atol=1e-15)
    assert np.max(np.abs(out[idx, 0] - data["phi"])) <= 1e-6
    assert np.max(np.abs(out[idx, 1] - data["phi_dot"])) <= 1e-5
    assert np.max(np.abs(out[idx, 2] - data["psi"])) <= 1e-6
    assert np.max(np.abs(data["phi"])) > 0.05  # the case is not trivially zero


def test_reduced_model_with_derived_coefficients_and_initial_state(fmu_path):
    # k changed and lambda1..3 not set: the FMU derives them for k = 1000, as IsolatorParameters does.
    fmu = new(fmu_path, "reduced", model=2, k=1000.0, phi0=0.05, phi_dot0=-0.02)
    try:
        derived = dict(zip(("lambda1", "lambda2", "lambda3", "I_phi"),
                           fmu.get("lambda1", "lambda2", "lambda3", "I_phi")))
        t, out = run_isolator(fmu, CASE, 30.0, 0.01, False)
    finally:
        fmu.free()
    params = IsolatorParameters(k=1000.0)
    for name, value in derived.items():
        assert value == getattr(params, name), name
    assert derived["lambda1"] == pytest.approx(5 * IsolatorParameters().lambda1, rel=1e-12)
    ref = simulate(ReducedModel(params), CASE, 30.0, t_eval=t, phi0=0.05, phi_dot0=-0.02,
                   rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(out[:, 0] - ref.phi)) < 1e-9
    assert out[0, 0] == 0.05


def test_a_parameter_that_is_set_is_not_derived(fmu_path):
    fmu = new(fmu_path, "given", model=2, k=1000.0, lambda1=0.5)
    try:
        assert fmu.get("lambda1")[0] == 0.5
        t, out = run_isolator(fmu, CASE, 20.0, 0.01, False)
    finally:
        fmu.free()
    params = IsolatorParameters(k=1000.0, lambda1=0.5)
    ref = simulate(ReducedModel(params), CASE, 20.0, t_eval=t, rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(out[:, 0] - ref.phi)) < 1e-9


def test_a_derived_parameter_set_to_its_start_value_is_never_replaced_silently(fmu_path):
    """h (and every derived parameter) set to exactly its declared start value: honoured where the
    parameters given derive the same value, refused in one line where they derive another; an
    importer that writes every start value back with m0 changed is told which, not given a
    re-derived h it never asked for (nor a frozen one it did not mean)."""
    from fmpy import read_model_description

    starts = {v.name: float(v.start) for v in read_model_description(str(fmu_path)).modelVariables
              if v.name in ("h", "lambda1", "joint_load", "l5", "I_phi")}
    fmu = new(fmu_path, "same", h=starts["h"])  # the default payload: h is h_c + dh either way
    try:
        assert fmu.get("h")[0] == starts["h"]
    finally:
        fmu.free()
    fmu = FmuInstance(fmu_path, "writes-starts")
    with pytest.raises(FMICallException):
        fmu.initialize(m0=40.0, k=1000.0, **starts)
    text = " ".join(m for _, m in fmu.messages)
    params = IsolatorParameters(m0=40.0, k=1000.0)
    assert f"h = {starts['h']!r} m is its start value" in text
    assert f"it derives as {params.h!r} m" in text and "m0 = 40.0 kg" in text
    assert "leave h unset to derive it" in text and "set dh" in text
    # the instance goes on: given other values than their starts, it initializes with them
    fmu.set(h=params.h, lambda1=params.lambda1, joint_load=params.joint_load, I_phi=params.I_phi)
    fmu.slave.exitInitializationMode()
    assert fmu.get("h", "lambda1") == [params.h, params.lambda1]
    fmu.free()
    # set to its start value one ulp away: an explicit h, honoured (and dh reports where it lies)
    h = math.nextafter(starts["h"], 0.0)
    fmu = new(fmu_path, "explicit", m0=40.0, h=h)
    try:
        assert fmu.get("h")[0] == h
        assert fmu.get("dh")[0] == pytest.approx(h - IsolatorParameters(m0=40.0).h, abs=1e-15)
    finally:
        fmu.free()


def test_dh_keeps_the_design_when_the_payload_changes(fmu_path):
    fmu = new(fmu_path, "payload", m0=200.0, Iz0=2.1, dh=1e-4)
    try:
        h, dh = fmu.get("h", "dh")
    finally:
        fmu.free()
    params = IsolatorParameters(m0=200.0, Iz0=2.1)
    assert dh == 1e-4 and h == params.h + 1e-4 and abs(params.h - (-5.53e-3)) < 1e-4


@pytest.mark.parametrize("rate_inputs", [True, False])
def test_variable_communication_steps(fmu_path, rate_inputs):
    steps = np.tile([0.01, 0.02, 0.005, 0.015, 0.0125], 400)  # 30 s
    t = np.concatenate([[0.0], np.cumsum(steps)])
    fmu = new(fmu_path, "variable", use_rate_inputs=rate_inputs)
    try:
        phi = fmu.run_times(["phi"], t, ("theta", "theta_dot", "theta_ddot"), CASE)[:, 1]
    finally:
        fmu.free()
    ref = simulate(FullMechanism(IsolatorParameters()), CASE, t[-1], t_eval=t, rtol=1e-13, atol=1e-15)
    assert np.max(np.abs(np.array(phi) - ref.phi)) < (1e-10 if rate_inputs else 1e-8)


# ----------------------------------------------------------------------------- state
def _steps(fmu, n_from, n, step=0.01):
    """Outputs after each of n steps from t = n_from*step, theta only: a list of rows to compare."""
    rows = fmu.run_times(("phi", "phi_dot", "phi_ddot", "psi"), [k * step for k in range(n_from, n_from + n + 1)],
                         ("theta",), lambda t: CASE(t)[:1])
    return rows[1:, 1:].tolist()


# 10 ms: one Runge-Kutta step per communication step; 0.2 s at rtol 1e-9: the error control
# shortens the steps, so the step size carried from one communication step to the next (part of the
# state) decides the bits that follow; integrator 2: the fixed-step RK4
@pytest.mark.parametrize("step, params", [(0.01, {}), (0.2, dict(rtol=1e-9)),
                                          (0.01, dict(integrator=2, max_substep=0.004))])
def test_state_round_trip_is_bit_identical(fmu_path, step, params):
    a = new(fmu_path, "a", **params)
    b = new(fmu_path, "b", **params)
    n0, n = (1500, 300) if step == 0.01 else (300, 100)
    try:
        _steps(a, 0, n0, step)
        state = a.slave.getFMUstate()
        blob = a.slave.serializeFMUstate(state)
        first = _steps(a, n0, n, step)
        a.slave.setFMUstate(state)
        assert _steps(a, n0, n, step) == first
        a.slave.setFMUstate(state)  # a state can be restored more than once
        assert _steps(a, n0, n, step) == first
        # serialized: restored into another instance that never ran
        b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
        assert _steps(b, n0, n, step) == first
        a.slave.freeFMUstate(state)
    finally:
        a.free()
        b.free()


@pytest.mark.parametrize("rate_inputs", [True, False])
def test_fmu_is_the_models_stepper_bit_for_bit(fmu_path, rate_inputs):
    # the slave only maps variables: the pure stepper of rockiso.models gives the same bits
    from rockiso.models.qzs_stepper import IsolatorStepper

    fmu = new(fmu_path, "mapped", use_rate_inputs=rate_inputs)
    try:
        _, out = run_isolator(fmu, CASE, 30.0, 0.01, rate_inputs, outputs=("phi", "phi_dot",
                                                                           "phi_ddot", "psi"))
    finally:
        fmu.free()
    st = IsolatorStepper(FullMechanism(IsolatorParameters()), use_rate_inputs=rate_inputs)
    rows = [[st.phi, st.phi_dot, st.phi_ddot, st.phi - st.theta]]
    for i in range(3000):  # the harness's grid: t_k = k * 0.01, steps t_{k+1} - t_k
        e = CASE(i * 0.01)
        st.step(i * 0.01, (i + 1) * 0.01 - i * 0.01, *(e if rate_inputs else (e[0], 0.0, 0.0)))
        rows.append([st.phi, st.phi_dot, st.phi_ddot, st.phi - st.theta])
    assert out.tolist() == rows


@pytest.mark.parametrize("step", [0.1, 0.5, 1.0])
def test_default_integrator_at_long_steps_is_as_accurate_as_tiny_rk4(fmu_path, reference, step):
    # the base-motion extrapolation sets the error, not the integrator (rates connected, as in the
    # scenarios); measured ratios 1.00-1.06
    err = max_phi_error(fmu_path, reference, step, True)
    err_rk4 = max_phi_error(fmu_path, reference, step, True, integrator=2,
                            max_substep=min(step / 4, 0.0025))
    assert err <= 2.0 * err_rk4, (err, err_rk4)


def test_fixed_step_rk4_is_kept_as_an_option(fmu_path, reference):
    assert max_phi_error(fmu_path, reference, 0.01, True, integrator=2, max_substep=0.01) <= 1e-7
    assert max_phi_error(fmu_path, reference, 0.01, False, integrator=2, max_substep=0.01) <= 1e-6


# ----------------------------------------------------------------------------- rejections
@pytest.mark.parametrize("name, value, text", [
    ("k", -1.0, "k = -1.0 N/m is out of range: valid is 0 N/m <= k <= 1e+08 N/m"),
    ("h", float("nan"), "h = nan m is out of range: valid is -0.5 m <= h <= 0.5 m"),
    ("max_substep", 0.0, "max_substep = 0.0 s is out of range: valid is 1e-06 s <= max_substep <= 10 s"),
    # a tiny positive value would make fmi2DoStep run ~1e298 sub-steps: the host would hang
    ("max_substep", 1e-300,
     "max_substep = 1e-300 s is out of range: valid is 1e-06 s <= max_substep <= 10 s"),
    ("model", 3, "model = 3 is out of range: valid is 1 <= model <= 2"),
])
def test_bad_parameter_is_rejected_with_its_range(fmu_path, name, value, text):
    fmu = FmuInstance(fmu_path, "bad")
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    with pytest.raises(FMICallException) as err:
        fmu.set(**{name: value})
    assert err.value.status == FMI_ERROR  # the instance goes on, with the value it had
    assert any(text in m for _, m in fmu.messages), fmu.messages
    fmu.slave.exitInitializationMode()
    assert is_finite(_steps(fmu, 0, 10)[-1])
    fmu.free()
    gc.collect()


@pytest.mark.parametrize("rate_inputs, name", [(False, "theta"), (True, "theta_ddot")])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_input_is_discarded_and_outputs_stay_finite(fmu_path, rate_inputs, name, bad):
    fmu = new(fmu_path, "nan", use_rate_inputs=rate_inputs)
    try:
        before = _steps(fmu, 0, 200)[-1]
        fmu.set(**{name: bad})
        with pytest.raises(FMICallException) as err:
            fmu.slave.doStep(2.0, 0.01)
        assert err.value.status == FMI_DISCARD
        assert any(f"{name} = {bad!r}" in m and "valid is a finite value" in m
                   for _, m in fmu.messages), fmu.messages
        after = fmu.get("phi", "phi_dot", "phi_ddot", "psi")
        assert after == before and is_finite(after)
        # a valid input lets the run go on, as if the bad step had never been tried
        fmu.set(**{name: 0.0})  # _steps sets theta; the rate inputs were 0 before
        resumed = _steps(fmu, 200, 50)
        assert is_finite(resumed[-1])
    finally:
        fmu.free()
    clean = new(fmu_path, "clean", use_rate_inputs=rate_inputs)
    try:
        assert _steps(clean, 0, 250)[-50:] == resumed
    finally:
        clean.free()


# ----------------------------------------------------------------------------- instances
def test_two_instances_with_different_k_keep_their_own_results(fmu_path):
    # Detuned h (positive stiffness) makes k visible; each instance must match its own solo run.
    params = dict(h=-0.030)
    solo = {}
    for k in (200.0, 20000.0):
        f = new(fmu_path, f"solo{k}", k=k, **params)
        solo[k] = _steps(f, 0, 1000)
        f.free()
    a = new(fmu_path, "a", k=200.0, **params)
    b = new(fmu_path, "b", k=20000.0, **params)
    rows = {200.0: [], 20000.0: []}
    try:
        for i in range(1000):  # interleaved, one step each
            rows[200.0] += _steps(a, i, 1)
            rows[20000.0] += _steps(b, i, 1)
    finally:
        a.free()
        b.free()
    assert rows == solo
    phi_a = np.array(solo[200.0])[:, 0]
    phi_b = np.array(solo[20000.0])[:, 0]
    assert np.max(np.abs(phi_a - phi_b)) > 1e-5  # >> the 1e-8 each matches its own k
    # and each is the physics of its own k
    t = np.arange(1, 1001) * 0.01
    for k, phi in ((200.0, phi_a), (20000.0, phi_b)):
        ref = simulate(FullMechanism(IsolatorParameters(k=k, **params)), CASE, 10.0, t_eval=t,
                       rtol=1e-12, atol=1e-14)
        assert np.max(np.abs(phi - ref.phi)) < 1e-8


FOREIGN_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from models.qzs_dynamics import FullMechanism   # a foreign project's bare "models" package


class ForeignGain(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, t, h):
        self.y = FullMechanism().acceleration(self.u)
        return True
'''
FOREIGN_MODELS = '''
class FullMechanism:
    def acceleration(self, *args):
        return 3.0 * args[0]
'''


@pytest.fixture(scope="module")
def foreign_fmu(tmp_path_factory):
    """Another project's pythonfmu FMU bundling a package named ``models`` with a FullMechanism."""
    import subprocess

    src = tmp_path_factory.mktemp("foreign")
    (src / "models").mkdir()
    (src / "models" / "__init__.py").write_text("")
    (src / "models" / "qzs_dynamics.py").write_text(FOREIGN_MODELS)
    (src / "foreign_gain_slave.py").write_text(FOREIGN_SLAVE)
    out = src / "out"
    code = ("from pythonfmu.builder import FmuBuilder; FmuBuilder.build_FMU("
            f"{str(src / 'foreign_gain_slave.py')!r}, dest={str(out)!r}, "
            f"project_files=[{str(src / 'models')!r}])")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=src, capture_output=True)
    return out / "ForeignGain.fmu"


def test_beside_another_pythonfmu_fmu_in_one_process(fmu_path, foreign_fmu):
    foreign = FmuInstance(foreign_fmu, "foreign").initialize()  # its "models" loads first
    iso = new(fmu_path, "iso")
    solo_rows = None
    try:
        rows = []
        for i in range(500):
            foreign.slave.setReal([foreign.vr["u"]], [float(i)])
            foreign.slave.doStep(i * 0.01, 0.01)
            assert foreign.get("y") == [3.0 * i]
            rows += _steps(iso, i, 1)
    finally:
        foreign.free()
        iso.free()
    solo = new(fmu_path, "solo")
    solo_rows = _steps(solo, 0, 500)
    solo.free()
    assert rows == solo_rows
    ref = simulate(FullMechanism(IsolatorParameters()), CASE, 5.0,
                   t_eval=np.arange(1, 501) * 0.01, rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(np.array(rows)[:, 0] - ref.phi)) < 1e-8


# ----------------------------------------------------------------------------- other hosts
def test_fmpy_simulate_fmu_with_an_input_signal(fmu_path, reference):
    from fmpy import simulate_fmu

    t = np.arange(3001) * 0.01
    signal = np.array([(x, CASE(x)[0]) for x in t], dtype=[("time", float), ("theta", float)])
    res = simulate_fmu(str(fmu_path), start_time=0.0, stop_time=30.0, output_interval=0.01,
                       input=signal, output=["phi", "psi"])
    assert len(res) == 3001
    assert np.allclose(res["time"], t, rtol=0, atol=1e-9)
    assert np.max(np.abs(res["phi"] - reference.phi[:3001])) <= 1e-6
    assert np.max(np.abs(res["psi"] - reference.psi[:3001])) <= 1e-6


def test_libcosim_agrees_with_fmpy(fmu_path):
    libcosimpy = pytest.importorskip("libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    n, step = 1000, 0.01
    ex = CosimExecution.from_step_size(step_size=int(step * 1e9))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path), instance_name="iso"))
    slave_vars = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    override = CosimManipulator.create_override()
    ex.add_manipulator(override)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    out_vr = [slave_vars[x] for x in ("phi", "phi_dot", "psi")]
    cosim = []
    for i in range(n):
        override.slave_real_values(idx, [slave_vars["theta"]], [CASE(i * step)[0]])
        assert ex.step()
        cosim.append(observer.last_real_values(idx, out_vr))
    del ex

    fmu = new(fmu_path, "fmpy")
    try:
        _, out = run_isolator(fmu, CASE, n * step, step, False, outputs=("phi", "phi_dot", "psi"))
    finally:
        fmu.free()
    # not bit-identical: libcosim passes times as integer nanoseconds converted to double
    assert np.max(np.abs(np.array(cosim) - out[1:])) <= 1e-12
    assert CosimVariableType.REAL  # the enum used by time-series observers exists
