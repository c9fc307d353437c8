"""MEMS inclinometer error model on the sensor's own sample grid t_k = k / sample_rate.

measured[k] = saturate(quantize(LPF(indicated[k]) + bias + b_GM[k] + b_RW[k] + sigma_w n_w[k]))

- indicated: the angle an accelerometer at height ``lever_arm`` h above the rotation axis reads,
  atan2(g sin(phi) - h phi'', g cos(phi) - h phi'^2) ~ phi - h phi''/g (exactly phi when h = 0).
- LPF: first-order low-pass 1/(1 + s/(2 pi bandwidth)), exact (ramp-invariant) discretisation for an
  input linear between samples; started settled (y[k0] = x[k0]); off when bandwidth = 0.
- white noise: sigma_w = noise_density sqrt(sample_rate / 2) (one-sided density, so the one-sided
  PSD of the output is noise_density^2 up to Nyquist); added after the filter.
- b_GM: first-order Gauss-Markov, exact for the sample interval dt:
  b <- exp(-dt/tau) b + sigma_b sqrt(1 - exp(-2 dt/tau)) n, started from its stationary law.
- b_RW: random walk b <- b + K sqrt(dt) n, starting at 0.
- quantize: resolution * floor(x / resolution + 1/2) (off when resolution = 0); saturate to +-range.

Random numbers: sample k uses row k % BLOCK of ``default_rng([seed, k // BLOCK]).standard_normal
((BLOCK, 3))`` (columns: white, Gauss-Markov, random walk), a counter-based stream: the samples do
not depend on how time is cut into communication steps. Samples before t = 0 (a negative start
time: k < 0, blocks b = k // BLOCK < 0) use ``default_rng(SeedSequence([seed, -b], spawn_key=(1,)))``,
a stream apart from every block after t = 0 (numpy's SeedSequence keeps a spawn key apart from the
entropy). Between samples the output is held (ZOH).

Two entry points share these formulas: :class:`TiltSensorStepper` (stateful, plain floats, for the
FMU) and :func:`measure_samples` (vectorised, for statistics).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from .validation import (MAX_ACCELERATION_ABS, MAX_ANGLE_ABS, MAX_RATE_ABS, ParameterError, check_motion, derive, spec,
                         validate_dataclass)

G = 9.80665  # m/s^2, standard gravity
BLOCK = 1024  # samples per random block (10 s at 100 Hz)
# |v / resolution| from which quantisation changes nothing (every double is a whole number there):
# skipping it keeps a tiny resolution (5e-324 rad) from overflowing v / resolution.
QUANTUM_LIMIT = 2.0 ** 52

__all__ = ["G", "BLOCK", "TiltSensorParameters", "TiltSensorState", "TiltSensorStepper",
           "measure_samples", "noise_block", "samples_until"]


@dataclass(frozen=True)
class TiltSensorParameters:
    """Inclinometer parameters, SI units (angles in rad). Defaults: a Murata SCL3300-D01-like part."""

    sample_rate: float = spec(100.0, "Hz", "output data rate ODR (SCL3300 mode 1 output rate class)",
                              0.0, 1.0e5, lo_open=True)
    noise_density: float = spec(math.radians(0.001), "rad/sqrt(Hz)",
                                "one-sided white-noise density (SCL3300: 0.001 deg/sqrt(Hz))", 0.0, 1.0)
    bandwidth: float = spec(10.0, "Hz", "first-order low-pass -3 dB frequency, 0 = off "
                            "(SCL3300 mode 3/4: 10 Hz)", 0.0, None)
    bias: float = spec(0.0, "rad", "constant offset (SCL3300: +-0.57 deg over temperature)",
                       -math.pi, math.pi)
    bias_instability: float = spec(0.0, "rad", "Gauss-Markov bias sigma (no datasheet value)",
                                   0.0, math.pi)
    bias_tau: float = spec(100.0, "s", "Gauss-Markov correlation time", 0.0, None, lo_open=True)
    random_walk: float = spec(0.0, "rad/sqrt(s)", "bias random-walk coefficient K", 0.0, 1.0)
    resolution: float = spec(math.radians(0.0055), "rad", "quantisation step, 0 = off "
                             "(SCL3300: 0.0055 deg/LSB)", 0.0, None)
    range: float = spec(math.radians(90.0), "rad", "saturation limit +-range (SCL3300: +-90 deg)",
                        0.0, math.pi, lo_open=True)
    lever_arm: float = spec(0.0, "m", "accelerometer height above the rotation axis, 0 = off",
                            -100.0, 100.0)
    seed: int = spec(0, "1", "key of the counter-based random stream", 0, 2 ** 31 - 1,
                     kind="integer")

    def __post_init__(self) -> None:
        validate_dataclass(self)

    @property
    def sigma_white(self) -> float:
        """Standard deviation of the white noise per sample, rad."""
        return self.noise_density * math.sqrt(self.sample_rate / 2.0)


class _Coefficients:
    """Per-sample constants derived once from the parameters (plain floats)."""

    def __init__(self, p: TiltSensorParameters):
        dt = 1.0 / p.sample_rate
        self.odr = float(p.sample_rate)
        if p.bandwidth > 0.0:
            wc_dt = 2.0 * math.pi * p.bandwidth * dt
            a = math.exp(-wc_dt)
            # Ramp-invariant (first-order hold) discretisation of 1/(1 + s/wc): exact for an input
            # linear between samples; a + b0 + b1 = 1 (unit DC gain). r = (1 - a)/wc_dt by its series
            # where wc_dt is tiny (bandwidth = 5e-324 Hz divided by zero).
            r = -math.expm1(-wc_dt) / wc_dt if wc_dt > 1e-8 else 1.0 - 0.5 * wc_dt
            self.lp_a = a
            self.lp_b0 = 1.0 - r
            self.lp_b1 = r - a
            self.lp_on = True
        else:
            self.lp_a, self.lp_b0, self.lp_b1, self.lp_on = 0.0, 1.0, 0.0, False
        self.sigma_w = derive("the white noise per sample", "noise_density sqrt(sample_rate / 2)", p,
                              ("noise_density", "sample_rate"), lambda: p.sigma_white)
        self.gm_phi = math.exp(-dt / p.bias_tau)
        self.gm_q = p.bias_instability * math.sqrt(-math.expm1(-2.0 * dt / p.bias_tau))
        self.gm_sigma = float(p.bias_instability)
        self.rw_q = p.random_walk * math.sqrt(dt)
        self.bias = float(p.bias)
        self.res = float(p.resolution)
        self.rng_max = float(p.range)
        self.h = float(p.lever_arm)
        self.seed = int(p.seed)


def noise_block(seed: int, block: int) -> np.ndarray:
    """Standard normals (BLOCK, 3) of block ``block`` (any integer; negative before t = 0):
    columns white, Gauss-Markov, random walk."""
    block = int(block)
    if block >= 0:
        return np.random.default_rng([int(seed), block]).standard_normal((BLOCK, 3))
    key = np.random.SeedSequence([int(seed), -block], spawn_key=(1,))
    return np.random.default_rng(key).standard_normal((BLOCK, 3))


def _noise(seed: int, k0: int, n: int) -> np.ndarray:
    """Rows k0 .. k0+n-1 of the counter-based normal stream, shape (n, 3)."""
    if n <= 0:
        return np.empty((0, 3))
    b0, b1 = k0 // BLOCK, (k0 + n - 1) // BLOCK
    z = np.concatenate([noise_block(seed, b) for b in range(b0, b1 + 1)])
    r = k0 - b0 * BLOCK
    return z[r:r + n]


@dataclass
class TiltSensorState:
    """The whole state of a :class:`TiltSensorStepper` (plain numbers, picklable, a few bytes)."""

    started: bool = False
    time: float = 0.0  # time reached by the last call, s
    k_next: int = 0  # index of the next sample to produce
    lp_y: float = 0.0  # low-pass output at the last sample
    lp_x: float = 0.0  # low-pass input at the last sample
    b_gm: float = 0.0
    b_rw: float = 0.0
    output: float = 0.0  # last measured sample (held until the next one), rad


def _last_sample_index(t: float, odr: float) -> int:
    """Largest k with k/odr <= t, tolerant to round-off in t (1e-6 sample + 1e-9 relative)."""
    x = t * odr
    return math.floor(x + 1e-6 + 1e-9 * abs(x))


def samples_until(k_next: int, t: float, odr: float) -> int:
    """How many samples from index ``k_next`` have k/odr <= t (the largest int for a t past the
    floats' range)."""
    x = t * odr
    if not math.isfinite(x):
        return sys.maxsize
    return max(0, _last_sample_index(t, odr) - k_next + 1)


def _reach(max_step: float) -> float:
    """The largest angle an input within MOTION_LIMITS extrapolates to over ``max_step`` s (what
    the low-pass filter of a sensor without lever arm can hold)."""
    return (MAX_ANGLE_ABS + MAX_RATE_ABS * max_step + 0.5 * MAX_ACCELERATION_ABS * max_step * max_step) * (1 + 1e-12)


def _quantize_saturate(v: float, c: "_Coefficients") -> float:
    """The output stage of one sample: quantization to the resolution, then saturation."""
    if c.res > 0.0:
        q = v / c.res
        if abs(q) < QUANTUM_LIMIT:  # beyond it every double is a whole number of steps already
            v = c.res * math.floor(q + 0.5)
    if v > c.rng_max:
        return c.rng_max
    if v < -c.rng_max:
        return -c.rng_max
    return v


class TiltSensorStepper:
    """Stateful sensor for a co-simulation step loop, in plain floats.

    ``start(t0, phi, phi_dot, phi_ddot)`` produces the sample at the last grid point k0/ODR <= t0;
    ``advance_to(t, phi, phi_dot, phi_ddot)`` then produces every sample with k/ODR <= t, where the
    inputs are the true angle and its rates at the time reached by the previous call (the start of the
    communication step): a sample at t_k inside the step sees phi + phi_dot d + phi_ddot d^2/2,
    phi_dot + phi_ddot d, phi_ddot, d = t_k - t_previous. It returns the held output.
    """

    def __init__(self, params: TiltSensorParameters):
        self.params = params
        self._c = _Coefficients(params)
        self._block_index: int | None = None  # the block in _block (block indices are any integer)
        self._block: list[float] = []
        self.set_state(TiltSensorState())

    # --- pickling: the parameters and the state only (the random block is a cache, rebuilt lazily)
    def __getstate__(self) -> dict:
        return {"params": self.params, "state": self.get_state()}

    def __setstate__(self, d: dict) -> None:
        self.__init__(d["params"])
        self.set_state(d["state"])

    # --- state (for FMU get/set state) ---
    def get_state(self) -> TiltSensorState:
        return TiltSensorState(self._started, self._time, self._k, self._lp_y, self._lp_x,
                               self._b_gm, self._b_rw, self._out)

    def set_state(self, s: TiltSensorState) -> None:
        self._started, self._time, self._k = bool(s.started), float(s.time), int(s.k_next)
        self._lp_y, self._lp_x = float(s.lp_y), float(s.lp_x)
        self._b_gm, self._b_rw, self._out = float(s.b_gm), float(s.b_rw), float(s.output)

    def check_state(self, s: TiltSensorState, t_start: float, t_now: float, max_step: float) -> None:
        """Raise :class:`ParameterError` naming the entry unless ``s`` is a state this sensor can be
        in, started at ``t_start`` and advanced to ``t_now`` in steps of at most ``max_step`` s:
        started, at ``t_now``, the next sample the one after ``t_now``; the output that of its
        last sample (filter, biases and that sample's noise, quantised and saturated); the
        Gauss-Markov bias within 40 of its sigmas, the random walk within 40 of its sigmas after
        the samples so far (0 where they are off); the filter's values finite and, as angles the
        sensor can see, within +-pi (lever arm) or what inputs within their limits reach over a
        step."""
        c = self._c
        if s.started is not True:
            raise ParameterError("sensor started", s.started, "true after initialization")
        for name in ("time", "lp_y", "lp_x", "b_gm", "b_rw", "output"):
            check_motion(f"sensor {name}", getattr(s, name), "s" if name == "time" else "")
        if s.time != t_now:
            raise ParameterError("sensor time", s.time, f"the state's time {t_now!r} s", "s")
        k_expected = _last_sample_index(t_now, c.odr) + 1
        if s.k_next != k_expected:
            raise ParameterError("sensor k_next", s.k_next, f"{k_expected}, the sample after t = {t_now!r} s")
        bound = MAX_ANGLE_ABS * (1 + 1e-12) if c.h != 0.0 else _reach(max_step)
        for name in ("lp_x", "lp_y"):
            check_motion(f"sensor {name}", getattr(s, name), "rad", bound)
        check_motion("sensor b_gm", s.b_gm, "rad", 40.0 * c.gm_sigma)
        k_first = _last_sample_index(t_start, c.odr)
        check_motion("sensor b_rw", s.b_rw, "rad", 40.0 * c.rw_q * math.sqrt(max(1, s.k_next - k_first)))
        _, r = divmod(s.k_next - 1, BLOCK)
        white = noise_block(c.seed, (s.k_next - 1) // BLOCK)[r, 0]
        out = _quantize_saturate(s.lp_y + c.bias + s.b_gm + s.b_rw + c.sigma_w * float(white), c)
        if s.output != out:
            raise ParameterError("sensor output", s.output, f"{out!r}, that of its last sample", "rad")

    @property
    def output(self) -> float:
        return self._out

    def samples_until(self, t: float) -> int:
        """How many samples :meth:`advance_to` ``(t)`` would produce (a bound for a step's cost)."""
        return samples_until(self._k, t, self._c.odr)

    @property
    def coefficients(self) -> "_Coefficients":
        """The per-sample constants derived from the parameters (what a compiled copy of the loop
        takes from the model: rockiso.fmu_src.compiled_sensor)."""
        return self._c

    @property
    def time(self) -> float:
        return self._time

    # --- stepping ---
    def start(self, t0: float, phi: float, phi_dot: float = 0.0, phi_ddot: float = 0.0) -> float:
        k0 = _last_sample_index(t0, self._c.odr)
        self._time = float(t0)
        self._k = k0
        self._started = False
        d = k0 / self._c.odr - t0  # <= 0: the sample just before (or at) t0
        self._sample(phi + phi_dot * d + 0.5 * phi_ddot * d * d, phi_dot + phi_ddot * d, phi_ddot)
        return self._out

    def advance_to(self, t: float, phi: float, phi_dot: float = 0.0, phi_ddot: float = 0.0,
                   t_input: float | None = None) -> float:
        """Produce the samples with k/ODR <= t; the inputs refer to ``t_input`` (default: the time
        reached by the previous call). Returns the held output."""
        if not self._started:
            self.start(self._time if t_input is None else t_input, phi, phi_dot, phi_ddot)
        c = self._c
        k, k_last = self._k, _last_sample_index(t, c.odr)
        if k <= k_last:
            self._advance_samples(k, k_last, self._time if t_input is None else t_input, phi,
                                  phi_dot, phi_ddot)
        self._time = float(t)
        return self._out

    def _advance_samples(self, k: int, k_last: int, t_prev: float, phi: float, phi_dot: float,
                         phi_ddot: float) -> None:
        """Samples k .. k_last: what :meth:`_sample` does for each, in one loop over local floats.

        Only the filter, the two biases and the last input are state; the output of every sample but
        the last is overwritten before anyone sees it, so only the last is quantized and saturated.
        The expressions and their order are :meth:`_sample`'s, so the result is the same to the bit
        (tests/test_tilt_sensor.py); with many samples per step (0.8 s steps at 100 Hz: 80) this
        costs about a third of calling :meth:`_sample` for each."""
        c = self._c
        odr, h = c.odr, c.h
        lp_on, b0, b1, a = c.lp_on, c.lp_b0, c.lp_b1, c.lp_a
        gm_q, gm_phi, rw_q = c.gm_q, c.gm_phi, c.rw_q
        x_prev, y, b_gm, b_rw = self._lp_x, self._lp_y, self._b_gm, self._b_rw
        z, block = self._block, self._block_index
        i = 0
        x = x_prev
        while k <= k_last:
            b, r = divmod(k, BLOCK)
            if b != block:
                z = noise_block(c.seed, b).ravel().tolist()
                block = b
            i = 3 * r
            d = k / odr - t_prev
            p = phi + phi_dot * d + 0.5 * phi_ddot * d * d
            if h != 0.0:
                pd = phi_dot + phi_ddot * d
                x = math.atan2(G * math.sin(p) - h * phi_ddot, G * math.cos(p) - h * pd * pd)
            else:
                x = p
            # Same operation order as scipy.signal.lfilter's transposed direct form II.
            y = b0 * x + (b1 * x_prev + a * y) if lp_on else x
            b_gm = gm_q * z[i + 1] + gm_phi * b_gm
            b_rw = b_rw + rw_q * z[i + 2]
            x_prev = x
            k += 1
        self._block, self._block_index = z, block
        self._lp_x, self._lp_y, self._b_gm, self._b_rw, self._k = x, y, b_gm, b_rw, k
        self._out = _quantize_saturate(y + c.bias + b_gm + b_rw + c.sigma_w * z[i], c)

    def _normals(self, k: int) -> tuple[float, float, float]:
        b, r = divmod(k, BLOCK)
        if b != self._block_index:
            # One numpy draw per BLOCK samples; tolist() so the per-sample path reads Python floats.
            self._block = noise_block(self._c.seed, b).ravel().tolist()
            self._block_index = b
        z = self._block
        i = 3 * r
        return z[i], z[i + 1], z[i + 2]

    def _sample(self, phi: float, phi_dot: float, phi_ddot: float) -> None:
        """Produce sample self._k from the true motion at its instant, then advance k."""
        c = self._c
        n_w, n_gm, n_rw = self._normals(self._k)
        if c.h != 0.0:
            x = math.atan2(G * math.sin(phi) - c.h * phi_ddot, G * math.cos(phi) - c.h * phi_dot * phi_dot)
        else:
            x = phi
        if not self._started:
            y = x
            b_gm = c.gm_sigma * n_gm
            b_rw = 0.0
            self._started = True
        else:
            # Same operation order as scipy.signal.lfilter's transposed direct form II.
            y = c.lp_b0 * x + (c.lp_b1 * self._lp_x + c.lp_a * self._lp_y) if c.lp_on else x
            b_gm = c.gm_q * n_gm + c.gm_phi * self._b_gm
            b_rw = self._b_rw + c.rw_q * n_rw
        self._lp_x, self._lp_y, self._b_gm, self._b_rw = x, y, b_gm, b_rw
        self._out = _quantize_saturate(y + c.bias + b_gm + b_rw + c.sigma_w * n_w, c)
        self._k += 1


def measure_samples(params: TiltSensorParameters, n_samples: int, phi: Any = 0.0,
                    phi_dot: Any = 0.0, phi_ddot: Any = 0.0, first_sample: int = 0) -> np.ndarray:
    """Vectorised sensor output for samples k = first_sample .. first_sample + n_samples - 1.

    ``phi``, ``phi_dot``, ``phi_ddot`` are the true motion at the sample instants k/ODR (scalars or
    arrays of length n_samples). The same samples as a :class:`TiltSensorStepper` started at
    first_sample/ODR and fed the same motion (equal up to round-off in the lever-arm term).
    """
    from scipy.signal import lfilter  # not at the top: the TiltSensor FMU imports this module (0.6 s CPU)

    c = _Coefficients(params)
    n = int(n_samples)
    z = _noise(c.seed, int(first_sample), n)
    phi = np.broadcast_to(np.asarray(phi, dtype=float), (n,))
    if c.h != 0.0:
        phi_dot = np.broadcast_to(np.asarray(phi_dot, dtype=float), (n,))
        phi_ddot = np.broadcast_to(np.asarray(phi_ddot, dtype=float), (n,))
        x = np.arctan2(G * np.sin(phi) - c.h * phi_ddot, G * np.cos(phi) - c.h * phi_dot * phi_dot)
    else:
        x = np.array(phi)
    if c.lp_on and n > 1:
        y = np.empty(n)
        y[0] = x[0]
        zi = [c.lp_b1 * x[0] + c.lp_a * x[0]]
        y[1:], _ = lfilter([c.lp_b0, c.lp_b1], [1.0, -c.lp_a], x[1:], zi=zi)
    else:
        y = x
    b_gm = np.empty(n)
    if n:
        b_gm[0] = c.gm_sigma * z[0, 1]
    if n > 1:
        b_gm[1:], _ = lfilter([c.gm_q], [1.0, -c.gm_phi], z[1:, 1], zi=[c.gm_phi * b_gm[0]])
    b_rw = np.empty(n)
    if n:
        b_rw[0] = 0.0
        np.cumsum(c.rw_q * z[1:, 2], out=b_rw[1:])
    v = y + c.bias + b_gm + b_rw + c.sigma_w * z[:, 0]
    if c.res > 0.0:
        with np.errstate(over="ignore"):
            q = v / c.res
        v = np.where(np.abs(q) < QUANTUM_LIMIT, c.res * np.floor(q + 0.5), v)
    return np.clip(v, -c.rng_max, c.rng_max)
