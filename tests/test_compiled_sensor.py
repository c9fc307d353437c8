"""TiltSensor's compiled sample loop (fmu_src/TiltSensor/sensor_step.c) against the Python loop of
rockiso.models.tilt_sensor.TiltSensorStepper, bit for bit: random parameters (lever arm, filter,
biases, random walk, quantisation, saturation), steps holding no sample to thousands (across noise
blocks, before t = 0 too), states saved and restored into fresh steppers; and the thin path's
step, which takes a step only when its noise blocks are held and otherwise leaves it to Python."""
from __future__ import annotations

import ctypes
import math
import random

import numpy as np
import pytest

from rockiso import native_loader
from rockiso.fmu_src import compiled_sensor
from rockiso.models import tilt_sensor

pytestmark = pytest.mark.skipif(native_loader.find_compiler() is None, reason="needs a C compiler")
MAX_SAMPLES = 100_000


@pytest.fixture(scope="module")
def handle():
    return ctypes.CDLL(str(native_loader.step_library("TiltSensor")))._handle


def _params(rng):
    return tilt_sensor.TiltSensorParameters(
        sample_rate=rng.choice([100.0, 33.3, 1000.0]), bandwidth=rng.choice([0.0, 10.0, 2.0]),
        bias=rng.choice([0.0, 2e-3]), bias_instability=rng.choice([0.0, 1e-4]), bias_tau=rng.choice([5.0, 100.0]),
        random_walk=rng.choice([0.0, 1e-5]), resolution=rng.choice([0.0, math.radians(0.0055), 1e-300]),
        range=rng.choice([math.radians(90.0), 0.01]), lever_arm=rng.choice([0.0, 0.4]), seed=rng.randrange(1000))


def _motion(t):
    return 0.05 * math.sin(0.9 * t), 0.045 * math.cos(0.9 * t), -0.0405 * math.sin(0.9 * t)


@pytest.mark.parametrize("seed", range(12))
def test_the_compiled_loop_is_the_python_loop_to_the_bit(handle, seed):
    rng = random.Random(seed)
    params = _params(rng)
    py = tilt_sensor.TiltSensorStepper(params)
    cc = compiled_sensor.CompiledSensor(handle, params, MAX_SAMPLES)
    t = rng.choice([0.0, -12.5, 3.3e4])
    for s in (py, cc):
        s.start(t, *_motion(t))
    assert py.get_state() == cc.get_state()
    for i in range(250):
        h = rng.choice([0.01, 0.1, 0.03, 1e-4]) if rng.random() > 0.03 else rng.choice([12.0, 31.0])
        assert py.samples_until(t + h) == cc.samples_until(t + h)
        a = py.advance_to(t + h, *_motion(t), t)
        b = cc.advance_to(t + h, *_motion(t), t)
        assert a == b and py.get_state() == cc.get_state(), (seed, i, t, h)
        t += h
        if rng.random() < 0.05:
            state = py.get_state()
            py, cc = tilt_sensor.TiltSensorStepper(params), compiled_sensor.CompiledSensor(handle, params, MAX_SAMPLES)
            py.set_state(state)
            cc.set_state(state)


def test_the_thin_step_takes_a_step_only_with_its_noise_held(handle):
    """rockiso_sensor_fast_step: with the blocks of its samples held it is the Python loop's step;
    without them it changes nothing and returns 0 (the loader then forwards the step)."""
    params = tilt_sensor.TiltSensorParameters(seed=3, lever_arm=0.2, bias_instability=1e-4)
    py = tilt_sensor.TiltSensorStepper(params)
    cc = compiled_sensor.CompiledSensor(handle, params, MAX_SAMPLES)
    for s in (py, cc):
        s.start(0.0, *_motion(0.0))
    values = (ctypes.c_double * 8)()
    limits = (ctypes.c_double * 8)(*([math.inf] * 7 + [math.pi]))
    step, kernel, _ = cc.thin_step([0, 1, 2], 7)
    fast = compiled_sensor.compiled.function(handle, compiled_sensor.FAST_STEP, ctypes.c_int, ctypes.c_void_p,
                                             ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_double)
    t, taken, left = 0.0, 0, 0
    for _ in range(3000):
        values[0:3] = _motion(t)
        want = py.advance_to(t + 0.1, *_motion(t), t)
        before = cc.get_state()
        if fast(kernel, ctypes.addressof(values), ctypes.addressof(limits), t, 0.1):
            taken += 1
            assert values[7] == want
        else:
            left += 1
            assert cc.get_state() == before
            assert cc.advance_to(t + 0.1, *_motion(t), t) == want
        assert cc.get_state() == py.get_state()
        t += 0.1
    # 30,000 samples, blocks of 1024 held two at a time: about one step in 200 left to Python
    assert taken > 2900 and 10 <= left <= 20, (taken, left)
