"""MEMS inclinometer error model: noise statistics (scipy Welch, allantools), quantisation, saturation,
low-pass, lever arm, step-size independence and parameter checks."""
import math
import pickle

import allantools
import numpy as np
import pytest
from scipy.signal import welch

from rockiso.models.tilt_sensor import (
    BLOCK, G, TiltSensorParameters, TiltSensorState, TiltSensorStepper, measure_samples,
)
from rockiso.models.validation import ParameterError

ND = math.radians(0.001)  # SCL3300 noise density


def quiet(**kw):
    """A sensor with every error source off except those given."""
    base = dict(noise_density=0.0, bandwidth=0.0, resolution=0.0)
    base.update(kw)
    return TiltSensorParameters(**base)


def loglog_slope(taus, adev, lo, hi):
    m = (taus >= lo) & (taus <= hi)
    return np.polyfit(np.log(taus[m]), np.log(adev[m]), 1)[0]


def test_defaults_are_the_scl3300_figures():
    p = TiltSensorParameters()
    assert p.sample_rate == 100.0 and p.bandwidth == 10.0
    assert math.degrees(p.noise_density) == pytest.approx(0.001)
    assert math.degrees(p.resolution) == pytest.approx(0.0055)
    assert math.degrees(p.range) == pytest.approx(90.0)


def test_white_noise_psd_equals_noise_density_squared():
    x = measure_samples(TiltSensorParameters(resolution=0.0, seed=1), 2 ** 17)
    f, pxx = welch(x, fs=100.0, nperseg=256)
    ratio = pxx[1:-1] / ND ** 2  # one-sided PSD, DC and Nyquist bins excluded
    assert abs(np.mean(ratio) - 1.0) < 0.05
    assert np.all(np.abs(ratio - 1.0) < 0.3)  # flat (white), not only right on average
    assert np.std(x) == pytest.approx(ND * math.sqrt(50.0), rel=0.02)


def test_allan_white_noise_slope_minus_half():
    x = measure_samples(TiltSensorParameters(resolution=0.0, seed=2), 2 ** 17)
    taus, adev, _, _ = allantools.oadev(x, rate=100.0, data_type="freq", taus="octave")
    assert loglog_slope(taus, adev, 0.05, 20.0) == pytest.approx(-0.5, abs=0.05)
    t1, a1, _, _ = allantools.oadev(x, rate=100.0, data_type="freq", taus=[1.0])
    assert a1[0] / ND == pytest.approx(1 / math.sqrt(2), rel=0.05)  # sqrt(h0 / (2 tau)), tau = 1 s


def test_allan_gauss_markov_peak():
    sigma_b, tau_c = math.radians(0.01), 10.0
    peaks, where = [], []
    for seed in range(3):
        p = quiet(bias_instability=sigma_b, bias_tau=tau_c, sample_rate=10.0, seed=seed)
        x = measure_samples(p, 200_000)  # 2000 correlation times
        taus, adev, _, _ = allantools.oadev(x, rate=10.0, data_type="freq",
                                            taus=np.logspace(0, 2.3, 40))
        i = int(np.argmax(adev))
        peaks.append(adev[i] / sigma_b)
        where.append(taus[i] / tau_c)
    assert np.mean(peaks) == pytest.approx(0.62, abs=0.05)
    assert 1.4 < np.mean(where) < 2.5
    # The process itself: stationary variance sigma_b^2, lag-one correlation exp(-dt/tau).
    b = measure_samples(quiet(bias_instability=sigma_b, bias_tau=tau_c, sample_rate=10.0, seed=9),
                        200_000)
    assert np.std(b) == pytest.approx(sigma_b, rel=0.1)
    assert np.corrcoef(b[:-1], b[1:])[0, 1] == pytest.approx(math.exp(-0.1 / tau_c), abs=2e-3)


def test_allan_random_walk_slope_plus_half():
    K = 1e-5
    x = measure_samples(quiet(random_walk=K, sample_rate=10.0, seed=4), 200_000)
    taus, adev, _, _ = allantools.oadev(x, rate=10.0, data_type="freq", taus="octave")
    assert loglog_slope(taus, adev, 1.0, 500.0) == pytest.approx(0.5, abs=0.07)
    m = (taus >= 1.0) & (taus <= 100.0)
    np.testing.assert_allclose(adev[m], K * np.sqrt(taus[m] / 3.0), rtol=0.15)


def test_quantisation():
    D = math.radians(0.0055)
    phi = np.linspace(-0.01, 0.01, 5001)
    y = measure_samples(quiet(resolution=D), phi.size, phi)
    np.testing.assert_array_equal(y, D * np.floor(phi / D + 0.5))
    assert np.all(np.abs(y - phi) <= D / 2 * (1 + 1e-12))
    # Noise well below one step: the output sticks at the nearest level (and is biased).
    y = measure_samples(quiet(resolution=D, noise_density=ND / 100), 1000, 0.3 * D)
    assert np.all(y == 0.0)
    # Noise above one step dithers: the mean is recovered.
    y = measure_samples(TiltSensorParameters(resolution=D, seed=3), 20000, 0.3 * D)
    assert np.mean(y) == pytest.approx(0.3 * D, abs=0.05 * D)


def test_saturation():
    R = math.radians(90.0)
    phi = np.array([-3.0, -R - 1e-3, -1.0, 0.0, 1.0, R + 1e-3, 3.0])
    y = measure_samples(quiet(), phi.size, phi)
    np.testing.assert_array_equal(y, [-R, -R, -1.0, 0.0, 1.0, R, R])
    y = measure_samples(quiet(range=0.1), 3, np.array([-0.2, 0.05, 0.2]))
    np.testing.assert_array_equal(y, [-0.1, 0.05, 0.1])


def test_low_pass_gain_and_phase_match_first_order_filter():
    f, fc, odr = 2.0, 10.0, 100.0
    k = np.arange(4000)
    phi = np.sin(2 * np.pi * f * k / odr)
    y = measure_samples(quiet(bandwidth=fc, sample_rate=odr), k.size, phi)
    h = 1.0 / (1.0 + 1j * f / fc)  # continuous-time reference
    tail = slice(1000, None)
    fit = np.linalg.lstsq(np.column_stack([np.sin(2 * np.pi * f * k / odr), np.cos(2 * np.pi * f * k / odr)])[tail],
                          y[tail], rcond=None)[0]
    got = fit[0] + 1j * fit[1]
    assert abs(got) == pytest.approx(abs(h), rel=2e-3)
    assert np.angle(got) == pytest.approx(np.angle(h), abs=3e-3)
    # DC: a constant passes unchanged (the filter starts settled).
    np.testing.assert_allclose(measure_samples(quiet(bandwidth=fc), 50, 0.2), 0.2, rtol=1e-14)


def test_lever_arm_coupling():
    h = 1.0
    # Harmonic rocking: the reading is phi - h phi''/g = phi (1 + h w^2/g) for small angles.
    w, A = 2 * np.pi / 3.0, 1e-3
    t = np.arange(3000) / 100.0
    phi, phid, phidd = A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t)
    y = measure_samples(quiet(lever_arm=h), t.size, phi, phid, phidd)
    gain = np.dot(y, phi) / np.dot(phi, phi)
    assert gain == pytest.approx(1 + h * w * w / G, rel=1e-4)
    # Large angle, the exact atan2 form (independent evaluation).
    y = measure_samples(quiet(lever_arm=0.5), 1, 0.6, 0.8, -2.0)
    assert y[0] == pytest.approx(math.atan2(G * math.sin(0.6) + 0.5 * 2.0, G * math.cos(0.6) - 0.5 * 0.64))


def run_stepper(p, step, t_end, motion):
    """Drive a stepper as an FMU master does: inputs at t_k, advance to t_{k+1} = (k+1) step."""
    s = TiltSensorStepper(p)
    s.start(0.0, *motion(0.0))
    n = int(round(t_end / step))
    out = np.empty(n)
    for k in range(n):
        out[k] = s.advance_to((k + 1) * step, *motion(k * step))
    return out


@pytest.mark.parametrize("lever_arm", [0.0, 0.7])
def test_same_output_for_steps_1ms_10ms_250ms(lever_arm):
    p = TiltSensorParameters(bias_instability=1e-4, bias_tau=5.0, random_walk=1e-5, bias=1e-3,
                             lever_arm=lever_arm, seed=12)
    t_end = 21.0  # crosses two random-block boundaries (BLOCK samples = 10.24 s)
    assert t_end > 2 * BLOCK / p.sample_rate
    zero = lambda t: (0.0, 0.0, 0.0)
    outs = {h: run_stepper(p, h, t_end, zero) for h in (0.001, 0.01, 0.25)}
    common = {h: o[int(round(0.25 / h)) - 1::int(round(0.25 / h))] for h, o in outs.items()}
    assert np.array_equal(common[0.001], common[0.25]) and np.array_equal(common[0.01], common[0.25])
    # Every sample, not only those at 0.25 s: the 1 ms run holds sample k from k/ODR on.
    n = int(round(t_end * 100)) + 1
    ref = measure_samples(p, n)
    np.testing.assert_array_equal(outs[0.01], ref[1:])
    np.testing.assert_array_equal(outs[0.001][9::10], ref[1:])
    # A quadratic motion is placed exactly inside any step by the Taylor extrapolation.
    quad = lambda t: (0.01 + 0.02 * t + 0.003 * t * t, 0.02 + 0.006 * t, 0.006)
    pq = TiltSensorParameters(resolution=0.0, lever_arm=lever_arm, seed=12)
    outs = {h: run_stepper(pq, h, 10.0, quad) for h in (0.001, 0.01, 0.25)}
    common = {h: o[int(round(0.25 / h)) - 1::int(round(0.25 / h))] for h, o in outs.items()}
    np.testing.assert_allclose(common[0.001], common[0.25], rtol=0, atol=1e-14)
    np.testing.assert_allclose(common[0.01], common[0.25], rtol=0, atol=1e-14)


def test_zero_order_hold_between_samples():
    p = TiltSensorParameters(seed=5)
    s = TiltSensorStepper(p)
    s.start(0.0, 0.0)
    ref = measure_samples(p, 3)
    assert s.output == ref[0]
    assert s.advance_to(0.004, 0.0) == ref[0]  # no new sample before 0.01 s
    assert s.advance_to(0.0099999999999, 0.0) == ref[1]  # round-off in t is tolerated
    assert s.advance_to(0.015, 0.0) == ref[1]
    assert s.advance_to(0.02, 0.0) == ref[2]


def test_state_round_trip_continues_bit_identically():
    p = TiltSensorParameters(bias_instability=1e-4, bias_tau=3.0, random_walk=1e-5, lever_arm=0.3, seed=8)
    motion = lambda t: (0.1 * math.sin(t), 0.1 * math.cos(t), -0.1 * math.sin(t))
    a = TiltSensorStepper(p)
    a.start(0.0, *motion(0.0))
    for k in range(1, 1000):
        a.advance_to(k * 0.01, *motion((k - 1) * 0.01))
    blob = pickle.dumps(a.get_state())
    assert len(blob) < 400
    cont_a = [a.advance_to(k * 0.01, *motion((k - 1) * 0.01)) for k in range(1000, 2500)]
    b = TiltSensorStepper(p)  # a fresh instance (as after FMU instantiate + set state)
    b.set_state(pickle.loads(blob))
    cont_b = [b.advance_to(k * 0.01, *motion((k - 1) * 0.01)) for k in range(1000, 2500)]
    assert cont_a == cont_b
    assert isinstance(a.get_state(), TiltSensorState)


def test_seed_changes_the_noise_and_blocks_are_independent():
    a = measure_samples(TiltSensorParameters(resolution=0.0, seed=1), 4 * BLOCK)
    b = measure_samples(TiltSensorParameters(resolution=0.0, seed=2), 4 * BLOCK)
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.05
    blocks = a.reshape(4, BLOCK)
    c = np.corrcoef(blocks)
    assert np.max(np.abs(c - np.eye(4))) < 0.1
    # A window starting mid-stream is the same part of the stream.
    np.testing.assert_array_equal(
        measure_samples(quiet(noise_density=ND, seed=1), 100, first_sample=BLOCK - 30),
        measure_samples(quiet(noise_density=ND, seed=1), BLOCK + 70)[BLOCK - 30:])


@pytest.mark.parametrize("kwargs, text", [
    (dict(sample_rate=0.0), "sample_rate = 0.0 Hz is out of range: valid is 0 Hz < sample_rate <= 100000 Hz"),
    (dict(noise_density=-1e-6), "noise_density = -1e-06 rad/sqrt(Hz) is out of range: valid is 0 rad/sqrt(Hz) <= noise_density <= 1 rad/sqrt(Hz)"),
    (dict(random_walk=-1.0), "random_walk = -1.0 rad/sqrt(s) is out of range: valid is 0 rad/sqrt(s) <= random_walk <= 1 rad/sqrt(s)"),
    (dict(bias_instability=-1.0), "bias_instability = -1.0 rad is out of range: valid is 0 rad <= bias_instability <= 3.14159 rad"),
    (dict(bias_tau=0.0), "bias_tau = 0.0 s is out of range: valid is bias_tau > 0 s"),
    (dict(bandwidth=-10.0), "bandwidth = -10.0 Hz is out of range: valid is bandwidth >= 0 Hz"),
    (dict(resolution=-1.0), "resolution = -1.0 rad is out of range: valid is resolution >= 0 rad"),
    (dict(range=0.0), "range = 0.0 rad is out of range: valid is 0 rad < range <= 3.14159 rad"),
    (dict(seed=-1), "seed = -1 is out of range: valid is 0 <= seed <= 2147483647"),
    (dict(seed=1.5), "seed = 1.5 is out of range: valid is an integer"),
])
def test_bad_parameters_are_rejected_with_name_value_and_range(kwargs, text):
    with pytest.raises(ParameterError) as err:
        TiltSensorParameters(**kwargs)
    assert text in str(err.value)


@pytest.mark.parametrize("lever_arm", [0.0, 0.8])
def test_a_step_of_many_samples_equals_one_sample_at_a_time(lever_arm):
    # advance_to runs the samples of a step in one loop; the reference is _sample, the
    # per-sample formula, called for each sample with the same Taylor-placed motion
    p = TiltSensorParameters(lever_arm=lever_arm, bias=0.001, bias_instability=2e-4, bias_tau=5.0,
                             random_walk=1e-4, resolution=math.radians(0.0055), seed=11,
                             range=math.radians(4.0))
    fast, ref = TiltSensorStepper(p), TiltSensorStepper(p)
    fast.start(0.0, 0.01, 0.0, 0.0)
    ref.start(0.0, 0.01, 0.0, 0.0)
    rng = np.random.default_rng(2)
    t = 0.0
    for H in rng.uniform(0.0, 1.7, 60):  # 0 to 170 samples a step, across noise blocks
        phi, phi_dot, phi_ddot = rng.normal(0.0, [0.05, 0.05, 0.2])
        out = fast.advance_to(t + H, phi, phi_dot, phi_ddot, t)
        k_last = math.floor((t + H) * 100.0 + 1e-6 + 1e-9 * abs((t + H) * 100.0))
        while ref._k <= k_last:
            d = ref._k / 100.0 - t
            ref._sample(phi + phi_dot * d + 0.5 * phi_ddot * d * d, phi_dot + phi_ddot * d, phi_ddot)
        ref._time = t + H
        assert out == ref.output and fast.get_state() == ref.get_state()
        t += H
    assert fast.get_state().k_next > 3 * BLOCK  # the run crossed several noise blocks


def test_when_the_samples_do_not_depend_on_the_step_and_by_how_much_they_do_otherwise():
    """At a 0.25 s step the default sensor under 5 deg at 8 s differs from the 1 ms run by
    one quantisation step in about half of the samples (135 of 241 over 60 s), although the readme
    promised the same output for steps of 1 ms, 10 ms or 0.25 s. The cause: a sample at t_k inside a
    step t -> t + H sees the inputs of t extrapolated by d = t_k - t (the FMU knows the motion only at
    communication points), which is off by phi''' d^3 / 6 for a motion that is not quadratic; at
    H = 0.25 s that is up to A w^3 H^3 / 6 = 1.1e-4 rad, 1.2 quantisation steps. What holds exactly:
    unquantised, every sample is within that bound of the true-motion sample (the low-pass has unit
    DC gain and a non-negative impulse response, so it does not enlarge the error), and quantised,
    every sample whose true-motion value lies farther than the bound from a quantisation threshold
    is bit-identical whatever the step."""
    A, T = math.radians(5.0), 8.0
    w = 2 * math.pi / T

    def motion(t):
        return A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)

    t_end = 60.0
    k = np.arange(int(t_end * 100) + 1)
    exact = np.array([motion(x) for x in k / 100.0]).T
    for resolution in (0.0, TiltSensorParameters().resolution):
        p = TiltSensorParameters(resolution=resolution)
        true = measure_samples(p, k.size, *exact)            # every sample from the true motion
        raw = measure_samples(TiltSensorParameters(resolution=0.0), k.size, *exact)
        for H in (0.001, 0.01, 0.02, 0.05, 0.25):
            bound = A * w ** 3 * H ** 3 / 6 * (1 + 1e-9) + 1e-15
            out = run_stepper(p, H, t_end, motion)
            # the output at t_{n+1} = (n+1) H is sample floor((n+1) H * 100)
            sample = np.floor(np.arange(1, out.size + 1) * H * 100 + 1e-6).astype(int)
            diff = out - true[sample]
            if resolution == 0.0:
                assert np.max(np.abs(diff)) <= bound, H
                continue
            # distance of the unquantised true value to the nearest threshold (res * (j + 1/2))
            x = raw[sample] / resolution
            margin = np.abs(x - np.floor(x) - 0.5) * resolution
            safe = margin > bound
            assert np.array_equal(out[safe], true[sample][safe]), H
            assert np.all(np.abs(diff) <= resolution * 1.000001), H  # at most one step, where not safe
            n_diff = int(np.count_nonzero(out != true[sample]))
            print(f"H = {H} s: {n_diff} of {out.size} samples differ, {np.count_nonzero(~safe)} near a threshold")
            if H == 0.25:
                assert 100 < n_diff < 240  # not a rounding accident: about half the samples (135)
