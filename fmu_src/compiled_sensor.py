"""TiltSensor's sample loop compiled (``TiltSensor/sensor_step.c``) behind the interface of
``rockiso.models.tilt_sensor.TiltSensorStepper`` that the slave uses.

The state lives in the C struct ``SensorKernel``; the loop is the Python loop's operation for
operation (the same samples to the bit: tests/test_compiled_sensor.py). The noise stays numpy's
(``tilt_sensor.noise_block``): this side draws the blocks a step needs, and the next one, into the
kernel's two slots. Starting, a state's checks and restoring it are the Python stepper's (a
reference :class:`TiltSensorStepper`), whose state is copied in and out.

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import ctypes

import numpy as np

from ..models import tilt_sensor
from . import compiled

BLOCK = tilt_sensor.BLOCK
ADVANCE, FAST_STEP, LAYOUT = "rockiso_sensor_advance", "rockiso_sensor_fast_step", "rockiso_sensor_layout"
_D = ctypes.c_double

COEFFICIENTS = ("odr", "lp_a", "lp_b0", "lp_b1", "sigma_w", "gm_phi", "gm_q", "rw_q", "bias", "res", "rng_max", "h")


class SensorKernel(ctypes.Structure):
    _fields_ = [*((name, _D) for name in COEFFICIENTS), ("quantum_limit", _D),
                ("lp_on", ctypes.c_int32), ("reserved", ctypes.c_int32),
                ("time", _D), ("k_next", ctypes.c_int64), ("lp_y", _D), ("lp_x", _D), ("b_gm", _D),
                ("b_rw", _D), ("output", _D), ("block_index", ctypes.c_int64 * 2),
                ("block_valid", ctypes.c_int32 * 2), ("blocks", ctypes.c_void_p * 2),
                ("max_samples", ctypes.c_int64), ("vr_in", ctypes.c_uint32 * 3), ("vr_out", ctypes.c_uint32)]


def available(handle: int | None) -> str | None:
    """None when the library ``handle`` carries the compiled step, else why the Python step runs."""
    return compiled.why_python(handle, ADVANCE, LAYOUT, SensorKernel, ("time", "blocks", "vr_out"))


class CompiledSensor:
    """:class:`TiltSensorStepper`'s interface over the compiled loop of the library ``handle``;
    ``max_samples``: the most samples one step may hold (the slave refuses more)."""

    def __init__(self, handle: int, params: tilt_sensor.TiltSensorParameters, max_samples: int):
        self.reference = tilt_sensor.TiltSensorStepper(params)
        self.params = params
        c = self.reference.coefficients
        self.seed = c.seed
        self.kernel = k = SensorKernel()
        for name in COEFFICIENTS:
            setattr(k, name, float(getattr(c, name)))
        k.quantum_limit = tilt_sensor.QUANTUM_LIMIT
        k.lp_on = int(c.lp_on)
        k.max_samples = max_samples
        self._blocks = [np.zeros(3 * BLOCK), np.zeros(3 * BLOCK)]
        k.blocks[0], k.blocks[1] = self._blocks[0].ctypes.data, self._blocks[1].ctypes.data
        self._address = ctypes.addressof(k)
        self._advance = compiled.function(handle, ADVANCE, ctypes.c_int64, ctypes.c_void_p, _D, _D, _D, _D, _D)
        self.fast_step = compiled.function(handle, FAST_STEP, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                           ctypes.c_void_p, _D, _D)
        self._load(self.reference.get_state())

    # ------------------------------------------------------------------ state
    def _load(self, s: tilt_sensor.TiltSensorState) -> None:
        k = self.kernel
        k.time, k.k_next = s.time, s.k_next
        k.lp_y, k.lp_x, k.b_gm, k.b_rw, k.output = s.lp_y, s.lp_x, s.b_gm, s.b_rw, s.output
        self._started = bool(s.started)

    def get_state(self) -> tilt_sensor.TiltSensorState:
        k = self.kernel
        return tilt_sensor.TiltSensorState(self._started, k.time, int(k.k_next), k.lp_y, k.lp_x, k.b_gm, k.b_rw,
                                           k.output)

    def set_state(self, s: tilt_sensor.TiltSensorState) -> None:
        self.reference.set_state(s)
        self._load(self.reference.get_state())

    def check_state(self, s, t_start: float, t_now: float, max_step: float) -> None:
        self.reference.check_state(s, t_start, t_now, max_step)

    @property
    def output(self) -> float:
        return self.kernel.output

    def samples_until(self, t: float) -> int:
        """As :meth:`TiltSensorStepper.samples_until`."""
        return tilt_sensor.samples_until(self.kernel.k_next, t, self.kernel.odr)

    # ------------------------------------------------------------------ stepping
    def start(self, t0: float, phi: float, phi_dot: float = 0.0, phi_ddot: float = 0.0) -> float:
        out = self.reference.start(t0, phi, phi_dot, phi_ddot)
        self._load(self.reference.get_state())
        return out

    def _hold(self, block: int) -> None:
        """Noise block ``block`` in a slot of the kernel (the other slot keeps its block), and the
        next one in the other slot when it is free for it."""
        k = self.kernel
        for b in (block, block + 1):
            if any(k.block_valid[s] and k.block_index[s] == b for s in (0, 1)):
                continue
            keep = [s for s in (0, 1) if k.block_valid[s] and k.block_index[s] in (block, block + 1)]
            slot = next(s for s in (0, 1) if s not in keep)
            self._blocks[slot][:] = tilt_sensor.noise_block(self.seed, b).ravel()
            k.block_index[slot], k.block_valid[slot] = b, 1

    def advance_to(self, t: float, phi: float, phi_dot: float = 0.0, phi_ddot: float = 0.0,
                   t_input: float | None = None) -> float:
        """As :meth:`TiltSensorStepper.advance_to` with the inputs at ``t_input``, the start of the
        step (the slave's call)."""
        k = self.kernel
        h = t - t_input
        end = t_input + h  # (the time the compiled loop reaches, as it computes it)
        while True:
            k_next = self._advance(self._address, t_input, h, phi, phi_dot, phi_ddot)
            if k.time == end:  # every sample produced
                break
            block = k_next // BLOCK
            if any(k.block_valid[s] and k.block_index[s] == block for s in (0, 1)):
                raise RuntimeError(f"the compiled sensor stopped at sample {k_next} with its noise block held")
            self._hold(block)
        k.time = t
        return k.output

    def thin_step(self, inputs, output: int) -> tuple:
        """The step for the native loader's thin path: the inputs phi, phi_dot, phi_ddot and the
        output phi_measured at these value references."""
        self.kernel.vr_in[:] = inputs
        self.kernel.vr_out = output
        return ctypes.cast(self.fast_step, ctypes.c_void_p).value, self._address, self
