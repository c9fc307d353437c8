"""The isolator's compiled communication step (fmu_src/QzsIsolator/qzs_step.c) against the Python
step of rockiso.models.qzs_stepper, bit for bit.

Randomised cases: both models (the reduced one with either torque), friction, dampers, the
paper's damper, asymmetric masses (gSx), both end-stop laws, both integrators, tolerances,
sub-step limits, rate inputs or not; inputs from smooth motions with noise, steps of random
sizes, repeated communication points, a host going back in time, steps too long for an
fmi2DoStep, and states saved from one stepper and restored into fresh ones mid-run. After every
step the whole state (IsolatorStepper.get_state: history, settled state, step size, outputs, stop
counters), the result (True / False / the exception and its text) and the failure message must be
the same to the bit. The compiled step is compiled alone (rockiso.native_loader.step_library), as
the FMU's native binary carries it.
"""
from __future__ import annotations

import ctypes
import math
import random

import pytest

from rockiso import native_loader
from rockiso.fmu_src import compiled, compiled_isolator
from rockiso.models import qzs_dynamics, qzs_params, qzs_stepper

pytestmark = pytest.mark.skipif(native_loader.find_compiler() is None, reason="needs a C compiler")


@pytest.fixture(scope="module")
def handle():
    path = native_loader.step_library("QzsIsolator")
    return ctypes.CDLL(str(path))._handle


def _random_case(rng: random.Random):
    p = {}
    if rng.random() < 0.5:
        p["mu"] = rng.choice([8e-4, 0.01, 0.2])
        p["friction_rate"] = rng.choice([1e-4, 1e-3, 0.05])
    p["c"] = rng.choice([0.0, 10.0, 300.0])
    p["c_t"] = rng.choice([0.0, 0.003, 0.5])
    if rng.random() < 0.25:
        p["c_paper"] = rng.choice([0.1, 5.0])
    if rng.random() < 0.2:
        p["m3"] = 0.9  # asymmetric masses: gSx != 0
    if rng.random() < 0.4:
        p["stop_law"] = rng.choice([1, 2])
        p["psi_limit"] = rng.choice([0.02, 0.05, 0.15])
        p["stop_stiffness"] = rng.choice([50.0, 1e3, 3e4])
        p["stop_damping"] = rng.choice([0.0, 0.3, 5.0])
        p["stop_alpha"] = rng.choice([0.0, 0.3, 3.0])
    if rng.random() < 0.3:
        p["h"] = rng.choice([-0.01, 0.02])  # away from the critical height: gravity acts
    kind = rng.choice(["full", "full", "reduced"])
    params = qzs_params.IsolatorParameters(**p)
    if kind == "reduced" and rng.random() < 0.3:
        model = qzs_dynamics.ReducedModel(params, torque="exact")
    else:
        model = qzs_dynamics.make_model(kind, params)
    settings = qzs_stepper.StepperSettings(
        use_rate_inputs=rng.random() < 0.4, integrator=rng.choice([1, 1, 1, 2]),
        rtol=rng.choice([1e-3, 1e-6, 1e-8, 1e-10]), atol=rng.choice([1e-6, 1e-10, 1e-12]),
        max_substep=rng.choice([10.0, 0.05, 0.013]))
    return model, settings


def _outcome(stepper, *args):
    try:
        return ("ok" if stepper.step(*args) else "failed", stepper.failure)
    except Exception as exc:  # the Python step's exceptions: the compiled one must fail there too
        return (type(exc).__name__, str(exc))


def _same(a, b) -> bool:
    return len(a) == len(b) and all(x == y or (x != x and y != y) for x, y in zip(a, b))


def _run(handle, seed: int, steps: int = 40):
    rng = random.Random(seed)
    model, settings = _random_case(rng)
    py = qzs_stepper.IsolatorStepper(model, settings)
    cc = compiled_isolator.CompiledStepper(handle, model, settings)
    t = rng.choice([0.0, -3.0, 1e4])
    amplitude = rng.choice([0.01, 0.1, 0.4])
    w = rng.uniform(0.3, 3.0)
    noise = rng.choice([0.0, 1e-7])
    phi0 = rng.uniform(-0.1, 0.1)
    for s in (py, cc):
        s.start(t, phi0, 0.0, amplitude * math.sin(0.3), 0.0, 0.0)
    assert _same(py.get_state(), cc.get_state())
    outcomes, failed = [], 0
    for i in range(steps):
        r = rng.random()
        if r < 0.06:
            H = rng.choice([1e-9, 3.0, 2e5])  # tiny; long; longer than one fmi2DoStep may take
        else:
            H = rng.choice([0.01, 0.1, 0.25, 0.8]) * rng.uniform(0.5, 1.5)
        t_step = t - rng.choice([0.0, 0.3]) if r > 0.96 and i > 3 else t  # the same point, or back
        th = amplitude * math.sin(w * t_step + 0.3) + noise * rng.gauss(0, 1)
        thd = amplitude * w * math.cos(w * t_step + 0.3)
        thdd = -amplitude * w * w * math.sin(w * t_step + 0.3)
        args = (t_step, H, th, thd, thdd)
        a, b = _outcome(py, *args), _outcome(cc, *args)
        assert a == b, (seed, i, args, a, b)
        assert _same(py.get_state(), cc.get_state()), (seed, i, args, py.get_state(), cc.get_state())
        outcomes.append(a[0])
        failed = 0 if a[0] == "ok" else failed + 1
        if a[0] == "ok":
            t = t_step + H
        if failed >= 3:  # a state the motion cannot leave: start again from rest
            for s in (py, cc):
                s.start(t, 0.0, 0.0, th, 0.0, 0.0)
        if rng.random() < 0.08:  # save and restore into fresh steppers
            state = py.get_state()
            py = qzs_stepper.IsolatorStepper(model, settings)
            cc = compiled_isolator.CompiledStepper(handle, model, settings)
            py.set_state(state)
            cc.set_state(state)
    return outcomes


@pytest.mark.parametrize("block", [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow),
                                   pytest.param(3, marks=pytest.mark.slow)])
def test_compiled_step_equals_the_python_step_bit_for_bit(handle, block):
    outcomes = []
    for seed in range(block * 40, block * 40 + 40):
        outcomes += _run(handle, seed)
    # the cases reach both outcomes (a test that never fails a step would not test failures)
    assert outcomes.count("ok") > len(outcomes) // 2
    assert len(set(outcomes)) >= 2, set(outcomes)


def test_stops_are_reached_and_counted_alike(handle):
    """A case that hits the stop many times: the counters move, and stay equal."""
    params = qzs_params.IsolatorParameters(stop_law=2, psi_limit=0.02, stop_stiffness=1e4, stop_alpha=0.3,
                                           c=0.0)
    model = qzs_dynamics.FullMechanism(params)
    settings = qzs_stepper.StepperSettings(rtol=1e-6, atol=1e-9)
    py = qzs_stepper.IsolatorStepper(model, settings)
    cc = compiled_isolator.CompiledStepper(handle, model, settings)
    for s in (py, cc):
        s.start(0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(400):
        th = 0.3 * math.sin(1.2 * t)
        args = (t, 0.05, th, 0.0, 0.0)
        assert py.step(*args) and cc.step(*args)
        assert py.get_state() == cc.get_state()
        t += 0.05
    assert py.stop_contacts > 10 and py.stop_time > 0.5
    assert cc.nfev == py.nfev


def test_the_compiled_layout_is_the_python_mirrors(handle):
    compiled.check_layout(handle, compiled_isolator.LAYOUT, compiled_isolator.QzsKernel, ("state", "vr_in", "nfev"))
    with pytest.raises(RuntimeError, match="is not the Python mirror's"):
        compiled.check_layout(handle, compiled_isolator.LAYOUT, compiled_isolator.QzsKernel, ("state", "nfev", "vr_in"))


def test_a_python_step_error_is_the_python_one(handle):
    """Where the compiled step stops (here: a step of 2e5 s, more internal steps than an fmi2DoStep
    may take), the message is the Python step's."""
    model = qzs_dynamics.FullMechanism(qzs_params.IsolatorParameters())
    settings = qzs_stepper.StepperSettings()
    py = qzs_stepper.IsolatorStepper(model, settings)
    cc = compiled_isolator.CompiledStepper(handle, model, settings)
    for s in (py, cc):
        s.start(0.0, 0.0, 0.0)
    assert not cc.step(0.0, 2e5, 0.0) and not py.step(0.0, 2e5, 0.0)
    assert cc.failure == py.failure and "at most 10000 per fmi2DoStep" in cc.failure


@pytest.mark.parametrize("case", ["math domain", "overflow"])
def test_where_the_python_step_raises_the_compiled_one_stops(handle, case):
    """The Python step raises (ValueError from sin of an RK4 solution of a damper far too stiff
    for its sub-steps, which overflowed to inf;
    OverflowError from ceil of a step count past the floats); the compiled step stops there, and
    the caller gets the same exception from the Python rerun, with the state unchanged."""
    params = qzs_params.IsolatorParameters(c_t=1e6) if case == "math domain" else qzs_params.IsolatorParameters()
    model = qzs_dynamics.FullMechanism(params)
    settings = {"math domain": qzs_stepper.StepperSettings(integrator=2, max_substep=10.0),
                "overflow": qzs_stepper.StepperSettings(max_substep=1e-6)}[case]
    py = qzs_stepper.IsolatorStepper(model, settings)
    cc = compiled_isolator.CompiledStepper(handle, model, settings)
    for s in (py, cc):
        s.start(0.0, 0.3, 0.0, 0.01)
    steps = {"math domain": [(0.0, 1e5)],
             "overflow": [(0.0, 1e303)]}[case]
    for t, H in steps:
        a, b = _outcome(py, t, H, 0.01, 0.0, 0.0), _outcome(cc, t, H, 0.01, 0.0, 0.0)
        assert a == b
        assert _same(py.get_state(), cc.get_state())
    assert a[0] == {"math domain": "ValueError",
                    "overflow": "OverflowError"}[case], a
