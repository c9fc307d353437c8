"""SeaWave's compiled signal (fmu_src/SeaWave/sea_step.c) against the models of rockiso.models:
the harmonic and the chirp to the bit; the irregular sea's phasor recurrence within its stated
bound (compiled_sea.bound) over long runs, on and off a regular grid, for few and many components,
the roll filter and an RAO table; a recurrence rebuilt from a state continues to the bit."""
from __future__ import annotations

import ctypes
import math
import random

import numpy as np
import pytest

from rockiso import native_loader
from rockiso.fmu_src import compiled_sea
from rockiso.models import excitation, rao_table, sea_wave
from rockiso.scenario import scenarios_dir

pytestmark = pytest.mark.skipif(native_loader.find_compiler() is None, reason="needs a C compiler")


@pytest.fixture(scope="module")
def handle():
    return ctypes.CDLL(str(native_loader.step_library("SeaWave")))._handle


def test_harmonic_and_chirp_are_the_models_to_the_bit(handle):
    rng = random.Random(5)
    for _ in range(60):
        if rng.random() < 0.5:
            model = excitation.Harmonic(rng.uniform(-1, 1), rng.uniform(0.1, 30), rng.uniform(-7, 7),
                                        rng.uniform(-0.5, 0.5), rng.choice([0.0, 3.0]))
        else:
            model = excitation.Chirp(rng.uniform(-1, 1), rng.uniform(0.01, 1), rng.uniform(0.01, 1),
                                     rng.uniform(1, 50), rng.uniform(-0.5, 0.5), rng.choice([0.0, 10.0]))
        sea = compiled_sea.CompiledSea(handle, model)
        t = rng.choice([-5.0, 0.0, 37.3])
        for _ in range(300):
            h = rng.choice([0.01, 0.1, 0.7])
            assert sea.step(t, h) == model(t + h)
            t += h


def _irregular(n, seed, **kw):
    return sea_wave.IrregularSea(n_components=n, seed=seed, **kw)


@pytest.mark.parametrize("n, h, t0, steps", [(200, 0.1, 0.0, 108_000), (7, 0.01, 1e4, 60_000),
                                             (3000, 0.37, -50.0, 3000), (200, 0.1, 1e6, 5000)])
def test_the_irregular_sea_stays_within_its_bound(handle, n, h, t0, steps):
    """On a regular grid (the fmpy master's times, t0 + i h), over up to 3 h of 0.1 s steps: the
    largest error of each output against the model, and the bound (compiled_sea.bound) at the
    run's end, which grows with |t| only."""
    model = _irregular(n, 3, random_amplitudes=True, ramp_time=10.0)
    sea = compiled_sea.CompiledSea(handle, model)
    times = t0 + h * np.arange(steps + 1)
    got = np.array([sea.step(float(times[i]), float(times[i + 1] - times[i])) for i in range(steps)])
    want = np.column_stack(model(np.array([float(times[i]) + float(times[i + 1] - times[i]) for i in range(steps)])))
    err = np.max(np.abs(got - want), axis=0)
    b = np.array([compiled_sea.bound(model, float(t)) for t in (times[-1], t0)]).max(axis=0)
    assert np.all(err <= b), (err, b)
    assert np.all(err > 0)  # the recurrence is not the model's to the bit: a bound that says something


def test_an_rao_table_sea_stays_within_its_bound(handle):
    path = scenarios_dir() / "sea-state-5-barge" / "resources"
    rao = rao_table.load_rao("roll_rao.csv", path)
    model = _irregular(300, 11, roll_model=2, rao=rao, heading=90.0)
    sea = compiled_sea.CompiledSea(handle, model)
    t, rows, ts = 0.0, [], []
    for i in range(20_000):
        rows.append(sea.step(t, 0.1))
        t = (i + 1) * 0.1
        ts.append(t)
    err = np.max(np.abs(np.array(rows) - np.column_stack(model(np.array(ts)))), axis=0)
    assert np.all(err <= np.array(compiled_sea.bound(model, t))), err


def test_off_the_grid_it_reseeds_and_stays_within_its_bound(handle):
    """Steps of changing size, repeated points and a host going back: every such step seeds the
    recurrence again (the model's value to the sums' rounding)."""
    model = _irregular(150, 4)
    sea = compiled_sea.CompiledSea(handle, model)
    rng = random.Random(9)
    t = 0.0
    for _ in range(3000):
        h = rng.choice([0.1, 0.1, 0.1, 0.05, 0.013])
        if rng.random() < 0.03:
            t -= rng.choice([0.0, 2.0])
        got = sea.step(t, h)
        want = model(t + h)
        assert all(abs(g - w) <= b for g, w, b in zip(got, want, compiled_sea.bound(model, t + h)))
        t += h


def test_a_rebuilt_recurrence_continues_to_the_bit(handle):
    model = _irregular(200, 8, random_amplitudes=True)
    a = compiled_sea.CompiledSea(handle, model)
    t = 0.0
    for i in range(1500):
        last = a.step(t, 0.1)
        t = (i + 1) * 0.1
    place = a.place()
    assert math.isfinite(place[0]) and 0 < place[1] <= compiled_sea.RESEED_EVERY
    b = compiled_sea.CompiledSea(handle, model)
    assert b.rebuild(*place, t) == last
    for i in range(1500, 3000):
        assert a.step(t, 0.1) == b.step(t, 0.1)
        t = (i + 1) * 0.1


def test_the_place_of_a_state_is_checked():
    compiled_sea.check_place(*compiled_sea.EMPTY, 5.0)
    compiled_sea.check_place(4.0, 10, 0.1, 5.0)
    for bad in [(math.nan, 1, 0.1), (4.0, 10, 0.2), (4.0, compiled_sea.RESEED_EVERY + 1, 0.1), (4.0, 10, -0.1),
                (math.inf, 0, 0.1), (math.nan, -1, 0.0), (0.0, -1, 0.1), (4.0, -2, 0.1)]:
        with pytest.raises(Exception) as err:
            compiled_sea.check_place(*bad, 5.0)
        assert "sea" in str(err.value)
