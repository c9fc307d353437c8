"""The end stop on psi: an optional travel limit with a linear spring-dashpot or a
Hunt-Crossley contact, checked against independent formulations.

(a) an elastic stop conserves the mechanism's energy (kinetic + spring + the stop's potential) over
    many contacts, to the integrator's tolerance, and the error shrinks with the tolerance;
(b) a free body on a linear spring-dashpot stop: contact duration pi/omega_d and restitution
    exp(-zeta pi/sqrt(1 - zeta^2)) (the closed form of a damped half-oscillation); on a Hunt-Crossley
    stop, the exact relation between the speeds in and out, a (v_in + v_out) + ln((1 - a v_out) /
    (1 + a v_in)) = 0 with a = 3/2 alpha, which follows from integrating I v dv/ddelta =
    -k delta (1 + a v) over the contact, and its small-damping limit e = 1 - alpha v_in (Hunt and
    Crossley 1975);
(c) the FMU (through fmpy) gives the pure model's result with the stop engaged, and with the stop
    off the default changes nothing.

The reference for (c) is ``qzs_dynamics.simulate``: scipy's DOP853, mode by mode, the contacts
located by solve_ivp's events; the stepper locates them on its own dense output.
"""
from __future__ import annotations

import gc
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from rockiso.models.excitation import Harmonic
from rockiso.models.qzs_dynamics import (FullMechanism, FullMechanismWithStop, ReducedModel,
                                         simulate)
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.qzs_stepper import DOPRI5, RK4, IsolatorStepper, StepperSettings
from rockiso.models.validation import ParameterError

sys.path.insert(0, str(Path(__file__).parent))
from fmu_harness import FmuInstance, run_isolator  # noqa: E402

FMI_ERROR = 3
ZERO = lambda t: (0.0, 0.0, 0.0)  # noqa: E731  (a base at rest)
# A free body: no spring, no damper; gravity's torque vanishes at the default h = h_c
FREE = dict(k=0.0, c=0.0, c_t=0.0)
LIMIT = 0.2  # rad
# The harmonic accuracy case of the FMU tests with a stop at 10 deg: isolation needs |psi| up to
# about 14 deg there, so the platform hits the stop twice per period
CASE = Harmonic(math.radians(15.0), 12.0, ramp_time=36.0)
ENGAGED = dict(stop_law=1, psi_limit=math.radians(10.0), stop_stiffness=100.0, stop_damping=0.3)


def stepped(model, T, H=0.01, phi0=0.0, phi_dot0=0.0, excitation=ZERO, rate_inputs=True,
            **settings):
    """The FMU's stepper run from 0 to T in communication steps of H."""
    st = IsolatorStepper(model, StepperSettings(use_rate_inputs=rate_inputs, **settings))
    st.start(0.0, phi0, phi_dot0, *excitation(0.0))
    rows = [(st.phi, st.phi_dot, st.stop_contacts, st.stop_time)]
    for i in range(int(round(T / H))):  # the FMU harness's grid: t_i = i H, steps t_i+1 - t_i
        e = excitation(i * H)
        assert st.step(i * H, (i + 1) * H - i * H, *(e if rate_inputs else (e[0], 0.0, 0.0))), \
            st.failure
        rows.append((st.phi, st.phi_dot, st.stop_contacts, st.stop_time))
    return st, np.array(rows)


# ----------------------------------------------------------------------------- parameters
def test_the_stop_is_off_by_default_and_off_changes_nothing():
    p = IsolatorParameters()
    assert p.stop_law == 0
    assert type(FullMechanism(p)) is FullMechanism and type(ReducedModel(p)) is ReducedModel
    # stop parameters without stop_law: the very same bits as the default mechanism
    other = IsolatorParameters(psi_limit=0.01, stop_stiffness=1e5, stop_damping=3.0)
    _, a = stepped(FullMechanism(p), 20.0, excitation=CASE)
    _, b = stepped(FullMechanism(other), 20.0, excitation=CASE)
    assert a.tolist() == b.tolist()
    assert not a[:, 2].any() and not a[:, 3].any()  # no contacts, no time at the stop


@pytest.mark.parametrize("name, value, text", [
    ("psi_limit", 0.0, "psi_limit = 0.0 rad is out of range: valid is 0 rad < psi_limit <= "
                       "3.14159 rad"),
    ("psi_limit", -0.1, "psi_limit = -0.1 rad is out of range"),
    ("stop_stiffness", math.nan, "stop_stiffness = nan N.m/rad is out of range: valid is "
                                 "0 N.m/rad < stop_stiffness <= 1e+06 N.m/rad"),
    ("stop_stiffness", 0.0, "stop_stiffness = 0.0 N.m/rad is out of range"),
    ("stop_damping", math.inf, "stop_damping = inf N.m.s/rad is out of range"),
    ("stop_alpha", -1.0, "stop_alpha = -1.0 s/rad is out of range"),
    ("stop_law", 3, "stop_law = 3 is out of range: valid is 0 <= stop_law <= 2"),
])
def test_bad_stop_parameters_are_one_clear_line(name, value, text):
    with pytest.raises(ParameterError) as err:
        IsolatorParameters(**{name: value})
    assert text in str(err.value) and "\n" not in str(err.value)


# ----------------------------------------------------------------------------- (a) energy
def elastic(**kw):
    return FullMechanism(IsolatorParameters(c=0.0, stop_law=1, psi_limit=LIMIT, stop_stiffness=100.0,
                                            stop_damping=0.0, **kw))


def test_an_elastic_stop_conserves_energy_over_many_contacts():
    m = elastic()
    E0 = m.energy(0.0, 1.0)
    drift = {}
    for rtol in (1e-8, 1e-10):
        st, rows = stepped(m, 40.0, phi_dot0=1.0, rtol=rtol, atol=rtol * 1e-2)
        E = np.array([m.energy(x, v) for x, v in rows[:, :2]])
        drift[rtol] = float(np.max(np.abs(E - E0)) / E0)
        assert st.stop_contacts >= 60  # the spring and the stop throw it from one stop to the other
    # measured: 1.2e-6 and 1.5e-8 relative
    assert drift[1e-8] < 1e-5 and drift[1e-10] < 1e-7, drift
    assert drift[1e-10] < drift[1e-8] / 20, drift  # the error control governs it through contacts
    # the reference integration (solve_ivp's events) conserves it to its tighter tolerance
    r = simulate(m, ZERO, 40.0, phi_dot0=1.0, rtol=1e-12, atol=1e-14)
    E = np.array([m.energy(x, v) for x, v in zip(r.phi, r.phi_dot)])
    assert np.max(np.abs(E - E0)) / E0 < 1e-9
    assert r.info["contacts"] == st.stop_contacts
    # and the stop does act: without it the same throw never comes back within 40 s
    r_free = simulate(FullMechanism(IsolatorParameters(c=0.0)), ZERO, 40.0, phi_dot0=1.0)
    assert np.max(np.abs(r_free.psi)) > 3 * LIMIT > np.max(np.abs(r.psi)) > LIMIT


def test_an_elastic_stop_on_the_reduced_model_conserves_its_energy():
    m = ReducedModel(IsolatorParameters(c=0.0, stop_law=1, psi_limit=LIMIT, stop_damping=0.0))
    st, rows = stepped(m, 30.0, phi_dot0=1.0, rtol=1e-10, atol=1e-12)
    E = np.array([m.energy(x, v) for x, v in rows[:, :2]])
    assert st.stop_contacts >= 20
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-7


# ----------------------------------------------------------------------------- (b) closed forms
@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.5])
def test_a_free_body_on_a_linear_stop_matches_the_closed_form(zeta):
    k_s, v = 100.0, 0.5
    I = FullMechanism(IsolatorParameters(**FREE)).I_eff
    m = FullMechanism(IsolatorParameters(**FREE, stop_law=1, psi_limit=LIMIT, stop_stiffness=k_s,
                                         stop_damping=2.0 * zeta * math.sqrt(k_s * I)))
    omega_d = math.sqrt(k_s / I) * math.sqrt(1.0 - zeta ** 2)
    duration = math.pi / omega_d
    e = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta ** 2))
    T = LIMIT / v + duration + 0.3  # one contact, then free flight back
    st, _ = stepped(m, T, phi_dot0=v)
    assert (st.stop_contacts, st.stop_mode) == (1, 0)
    assert abs(st.stop_time - duration) < 1e-8  # measured 7e-11 .. 5e-10
    assert abs(-st.phi_dot / v - e) < 1e-7  # measured 2e-9 .. 1.2e-8
    r = simulate(m, ZERO, T, phi_dot0=v, rtol=1e-12, atol=1e-14)
    assert abs(r.info["time_at_stop"] - duration) < 1e-12
    assert abs(-r.phi_dot[-1] / v - e) < 1e-10


@pytest.mark.parametrize("alpha", [0.01, 0.3, 2.0])
def test_a_free_body_on_a_hunt_crossley_stop_obeys_its_exact_restitution(alpha):
    v = 0.5
    m = FullMechanism(IsolatorParameters(**FREE, stop_law=2, psi_limit=LIMIT, stop_stiffness=100.0,
                                         stop_alpha=alpha))
    T = LIMIT / v + 0.6
    a = 1.5 * alpha
    for v_out in (-simulate(m, ZERO, T, phi_dot0=v, rtol=1e-12, atol=1e-14).phi_dot[-1],
                  -stepped(m, T, phi_dot0=v)[0].phi_dot):
        assert abs(a * (v + v_out) + math.log((1.0 - a * v_out) / (1.0 + a * v))) < 1e-7
        if alpha * v < 0.01:  # Hunt and Crossley's e = 1 - alpha v_in, to O((alpha v_in)^2)
            assert abs(v_out / v - (1.0 - alpha * v)) < 2 * (alpha * v) ** 2
        assert 0.0 < v_out < v
    st, _ = stepped(m, T, phi_dot0=v)
    assert (st.stop_contacts, st.stop_mode) == (1, 0)


def test_rk4_resolves_contacts_to_a_sub_step():
    v = 0.5
    I = FullMechanism(IsolatorParameters(**FREE)).I_eff
    m = FullMechanism(IsolatorParameters(**FREE, stop_law=1, psi_limit=LIMIT, stop_damping=0.0))
    duration = math.pi / math.sqrt(100.0 / I)
    st, _ = stepped(m, LIMIT / v + duration + 0.3, phi_dot0=v, integrator=RK4, max_substep=1e-3)
    assert (st.stop_contacts, st.stop_mode) == (1, 0)
    assert abs(st.stop_time - duration) < 1e-3 and abs(-st.phi_dot / v - 1.0) < 1e-3


# ----------------------------------------------------------------------------- the reference
# 60 s: 11 contacts. Longer runs are compared with less: contacts make the motion sensitive (the
# next test), so that integration errors of 1e-12 grow to 1e-4 rad by 120 s
T_ENGAGED = 60.0


@pytest.fixture(scope="module")
def engaged_reference():
    t = np.arange(int(T_ENGAGED * 100) + 1) * 0.01
    return simulate(FullMechanism(IsolatorParameters(**ENGAGED)), CASE, T_ENGAGED, t_eval=t,
                    rtol=1e-12, atol=1e-14)


def test_contacts_make_the_motion_sensitive_to_a_tiny_perturbation():
    # why stops make this isolator worse (docs/physics.md, "End stops"): every contact kicks the
    # neutrally stable mode, and nothing returns it. 1e-9 rad/s at the start, measured over 120 s:
    # 5.8e-4 rad with the stop, 1.3e-8 without
    t = np.arange(12001) * 0.01
    growth = {}
    for name, params in (("stop", ENGAGED), ("none", {})):
        m = FullMechanism(IsolatorParameters(**params))
        a, b = (simulate(m, CASE, 120.0, t_eval=t, rtol=1e-12, atol=1e-14, phi_dot0=v)
                for v in (0.0, 1e-9))
        growth[name] = float(np.abs(a.phi - b.phi)[-1]) / 1e-8  # against 1e-9 rad/s over 10 s
    assert growth["stop"] > 1e4 and growth["none"] < 10, growth


@pytest.mark.parametrize("rate_inputs", [True, False])
def test_the_stepper_gives_the_reference_with_the_stop_engaged(engaged_reference, rate_inputs):
    r = engaged_reference
    assert r.info["contacts"] >= 10 and np.max(np.abs(r.psi)) > ENGAGED["psi_limit"]
    st, rows = stepped(FullMechanism(IsolatorParameters(**ENGAGED)), T_ENGAGED, excitation=CASE,
                       rate_inputs=rate_inputs)
    # measured: 9.9e-8 / 9.8e-8 rad, the counters exact and the time at the stop to 1.8e-7 s
    assert np.max(np.abs(rows[:, 0] - r.phi)) < 1e-6
    assert rows[:, 2].tolist() == r.info["stop_contacts"].tolist()
    assert np.max(np.abs(rows[:, 3] - r.info["stop_time"])) < 2e-6


def test_a_restored_state_continues_bit_identically_with_the_stop_engaged():
    m = FullMechanism(IsolatorParameters(**ENGAGED))
    a = IsolatorStepper(m, integrator=DOPRI5)
    for i in range(5000):
        a.step(i * 0.01, 0.01, *CASE(i * 0.01))
    assert a.stop_contacts > 0
    state = a.get_state()
    assert len(state) == IsolatorStepper.STATE_LENGTH and all(type(x) is float for x in state[1:])
    b = IsolatorStepper(m)
    b.set_state(state)
    out = []
    for st in (a, b):
        for i in range(5000, 6000):
            st.step(i * 0.01, 0.01, *CASE(i * 0.01))
        out.append((st.get_state(), st.stop_contacts, st.stop_time))
    assert out[0] == out[1]
    bad = list(state)
    bad[-3] = 2.0  # the output mode
    with pytest.raises(ParameterError, match="stop mode"):
        b.set_state(bad)
    bad = list(state)
    bad[-2] = 1.5  # the contacts
    with pytest.raises(ParameterError, match="stop contacts"):
        b.set_state(bad)


def test_a_model_with_a_stop_pickles():
    import pickle

    m = FullMechanism(IsolatorParameters(**ENGAGED))
    m2 = pickle.loads(pickle.dumps(m))
    assert type(m2) is FullMechanismWithStop
    args = (0.3, 0.1, 0.05, 0.02, 0.01)
    assert m2.acceleration(*args) == m.acceleration(*args) != FullMechanism(
        IsolatorParameters()).acceleration(*args)


# ----------------------------------------------------------------------------- (c) the FMU
@pytest.fixture(scope="module")
def fmu_path(built_fmus):
    return built_fmus["QzsIsolator"]


def test_the_fmu_gives_the_pure_models_result_with_the_stop_engaged(fmu_path, engaged_reference):
    fmu = FmuInstance(fmu_path, "stop").initialize(use_rate_inputs=True, **ENGAGED)
    try:
        t, out = run_isolator(fmu, CASE, T_ENGAGED, 0.01, True,
                              outputs=("phi", "stop_time", "stop_contacts"))
    finally:
        fmu.free()
    r = engaged_reference
    assert np.max(np.abs(out[:, 0] - r.phi)) < 1e-6
    assert abs(out[-1, 1] - r.info["time_at_stop"]) < 2e-6
    assert out[:, 2].tolist() == r.info["stop_contacts"].tolist() and out[-1, 2] >= 10
    # the FMU is the models' stepper bit for bit
    _, rows = stepped(FullMechanism(IsolatorParameters(**ENGAGED)), T_ENGAGED, excitation=CASE)
    assert out.tolist() == rows[:, [0, 3, 2]].tolist()


def test_the_fmu_state_carries_the_counters(fmu_path):
    a = FmuInstance(fmu_path, "a").initialize(use_rate_inputs=True, **ENGAGED)
    b = FmuInstance(fmu_path, "b").initialize(use_rate_inputs=True, **ENGAGED)

    def go(fmu, i0, n):
        rows = []
        for i in range(i0, i0 + n):
            fmu.set(**dict(zip(("theta", "theta_dot", "theta_ddot"), CASE(i * 0.01))))
            fmu.slave.doStep(i * 0.01, 0.01)
            rows.append(tuple(fmu.get("phi", "stop_time", "stop_contacts")))
        return rows

    try:
        go(a, 0, 5000)
        state = a.slave.getFMUstate()
        blob = a.slave.serializeFMUstate(state)
        first = go(a, 5000, 1000)
        assert first[-1][2] > first[0][2] > 0  # contacts before and after the saved state
        a.slave.setFMUstate(state)
        assert go(a, 5000, 1000) == first
        b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
        assert go(b, 5000, 1000) == first
        a.slave.freeFMUstate(state)
    finally:
        a.free()
        b.free()


@pytest.mark.parametrize("name, value, text", [
    ("psi_limit", 0.0, "psi_limit = 0.0 rad is out of range: valid is 0 rad < psi_limit"),
    ("stop_stiffness", math.inf, "stop_stiffness = inf N.m/rad is out of range"),
    ("stop_law", 5, "stop_law = 5 is out of range: valid is 0 <= stop_law <= 2"),
])
def test_the_fmu_refuses_a_bad_stop_with_fmi2error(fmu_path, name, value, text):
    fmu = FmuInstance(fmu_path, "bad")
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    with pytest.raises(FMICallException) as err:
        fmu.set(**{name: value})
    assert err.value.status == FMI_ERROR  # the instance goes on, with the value it had
    assert any(text in m for _, m in fmu.messages), fmu.messages
    fmu.slave.exitInitializationMode()
    fmu.free()
    gc.collect()


# ----------------------------------------------------------------------------- rockiso run --set
from cosim_helpers import fmu_env, scenario_fmus  # noqa: E402,F401


@pytest.mark.parametrize("setting, fragments", [
    ("isolator.psi_limit=0", ["component 'isolator'", "psi_limit = 0.0", "out of range",
                              "valid is 0 rad < psi_limit <= 3.14159 rad"]),
    ("isolator.stop_stiffness=-5", ["stop_stiffness = -5.0 N.m/rad is out of range"]),
    ("isolator.stop_law=3", ["stop_law = 3", "out of range"]),
])
def test_rockiso_run_refuses_a_bad_stop_in_one_line(setting, fragments, tmp_path, capsys, fmu_env):
    from rockiso.cli import main

    out = tmp_path / "out"
    code = main(["run", "paper-T3-A3", "--stop-time", "1", "--set", "isolator.stop_law=1",
                 "--set", setting, "--out", str(out)])
    stderr = capsys.readouterr().err
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rockiso run: error: "), stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    assert not out.exists() or list(out.iterdir()) == []


def test_rockiso_run_with_a_stop_records_its_outputs(tmp_path, capsys, fmu_env):
    from fmpy.util import read_csv

    from rockiso.cli import main

    out = tmp_path / "out"
    assert main(["run", "paper-T3-A3", "--stop-time", "20", "--set", "isolator.stop_law=1",
                 "--set", f"isolator.psi_limit={math.radians(1.0)!r}", "--out", str(out)]) == 0
    rows = read_csv(str(out / "results.csv"))
    contacts, time_at = rows["isolator.stop_contacts"], rows["isolator.stop_time"]
    assert contacts[-1] >= 1 and np.all(np.diff(contacts) >= 0)
    assert np.all(contacts == np.round(contacts)) and 0 < time_at[-1] < 20
    psi = rows["isolator.psi"]
    assert np.max(np.abs(psi)) > math.radians(1.0)  # a penalty stop: psi goes a little beyond
