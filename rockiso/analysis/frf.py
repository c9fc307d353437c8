"""Co-simulated frequency response: stepped-sine sweeps of the QzsIsolator FMU driven by SeaWave.

``run_frf`` sweeps the isolator FMU up and down through frequency (in two worker processes), with
the protocol of :mod:`rockiso.models.stepped_sine`: each frequency is held until the first harmonic of
phi settles, then measured over whole periods; the isolator's state carries from one frequency to
the next through a phase-continuous change. Per frequency it reports the first-harmonic
transmissibility |phi_1|/|theta_1| and phase of each direction, and the jump frequencies where the
two directions part; beside them the python-control Bode of the linearised model with the same
parameters and, for the reduced model, the averaging branches of Eq. (18).

How the FMUs are driven (fmpy's low-level FMI 2.0 API, one process per sweep):

* one QzsIsolator instance runs the whole sweep, with ``use_rate_inputs = true`` and its inputs set
  from SeaWave's outputs at every communication point (SeaWave has no inputs, so this is the
  fixed-step master's Jacobi and Gauss-Seidel order alike);
* SeaWave's parameters are fixed after initialization, so each frequency gets a fresh SeaWave
  simulation: ``fmi2Terminate``, ``fmi2Reset`` (FMI 2.0: the instance returns to the state right
  after ``fmi2Instantiate``), then ``fmi2SetupExperiment(startTime = t_k)`` with mode 1, the new
  period and the phase that puts a peak of theta at t_k (theta and theta' continuous);
* the communication step is period/``steps_per_period`` at each frequency (the FMUs declare
  ``canHandleVariableCommunicationStepSize``), so every period has the same whole number of
  samples and the first harmonic is an exact projection.

Example::

    from rockiso.analysis.frf import run_frf
    r = run_frf(math.radians(2.0), model="full", f_min=0.1, f_max=1.0, points=10,
                sets=["isolator.h=-0.025", "isolator.c_t=0.3"])
    r.up.transmissibility, r.up_sweep_jump_hz
"""
from __future__ import annotations

import ctypes
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import RockisoError
from ..models.excitation import Harmonic
from ..models.stepped_sine import SteppedSine, SweepProtocol, find_jumps, stepped_sine

__all__ = ["FrfResult", "run_frf", "eq18_sets", "FmuPlant", "MODELS"]

MODELS = {"full": 1, "reduced": 2}


class _Stopped(Exception):
    """The parent asked a worker to stop (Ctrl-C)."""


# ----------------------------------------------------------------------------------- the plant

class FmuPlant:
    """The stepped-sine plant (see :mod:`rockiso.models.stepped_sine`) made of the bound scenario's
    QzsIsolator and SeaWave, each one :class:`rockiso.engines.fmpy_instance.FmpyInstance` (the fmpy
    master's FMU handle: log, resource URI, raw entry points). The isolator gets the scenario's
    parameters once; SeaWave gets each frequency's."""

    WAVE_OUT = ("theta", "theta_dot", "theta_ddot")

    def __init__(self, bound):
        from fmpy import extract

        from ..engines.fmpy_instance import FmpyInstance, FmuLog, make_callbacks
        from ..files import TempFolder

        self._folder = TempFolder("rockiso-frf-")  # locked: a killed sweep's copy goes at the next one
        self._tmp = self._folder.path
        self.log = FmuLog()
        self._callbacks = make_callbacks(self.log)  # kept alive as long as the instances
        self.instances: list = []
        try:
            for i, bc in enumerate((bound.component("isolator"), bound.component("wave"))):
                unzip = Path(extract(str(bc.fmu), unzipdir=str(self._tmp / f"{i}_{bc.name}")))
                inst = FmpyInstance(bc, unzip, self._callbacks, self.log)
                self.instances.append(inst)
                inst.instantiate()
            self.iso, self.wave = self.instances
            wv, iv = self.wave.bc.variables, self.iso.bc.variables
            self._wave_vr = {n: v.valueReference for n, v in wv.items()}
            self._wave_out_vr = (ctypes.c_uint * 3)(*(wv[n].valueReference for n in self.WAVE_OUT))
            self._iso_in_vr = (ctypes.c_uint * 3)(*(iv[n].valueReference for n in self.WAVE_OUT))
            self._phi_vr = (ctypes.c_uint * 1)(iv["phi"].valueReference)
            self._buf = (ctypes.c_double * 3)()
            self._phi = (ctypes.c_double * 1)()
        except BaseException:
            self.free()
            raise
        self._started = False
        self.excitation: Harmonic | None = None
        self.t0 = self.step = 0.0
        self.i = 0

    def start(self, excitation: Harmonic, t0: float, step: float) -> None:
        wave = self.wave
        values = {"mode": 1, "amplitude": excitation.amplitude, "period": excitation.period,
                  "phase": excitation.phase, "offset": excitation.offset,
                  "ramp_time": excitation.ramp_time}
        f = wave.fmu
        if self._started:
            wave.call("fmi2Terminate", f.terminate)
            wave.call("fmi2Reset", f.reset)
        setters = {int: f.setInteger, float: f.setReal}
        for name, value in values.items():
            wave.call(f"setting {name} = {value!r}", setters[type(value)], [self._wave_vr[name]], [value])
        wave.setup(t0, None)
        wave.call("fmi2ExitInitializationMode", f.exitInitializationMode)
        self._read_wave()
        if not self._started:
            # the isolator's inputs are set before its initialization ends: its initial outputs
            # follow theta(t0)
            iso = self.iso
            iso.set_parameters()
            iso.setup(t0, None)
            self._write_iso()
            iso.call("fmi2ExitInitializationMode", iso.fmu.exitInitializationMode)
            self._started = True
        self.excitation, self.t0, self.step, self.i = excitation, t0, step, 0

    def _read_wave(self) -> None:
        w = self.wave
        st = w.raw_get_real(w.addr, self._wave_out_vr, 3, self._buf)
        if st > 1:
            raise w.fail("fmi2GetReal", st)

    def _write_iso(self) -> None:
        iso = self.iso
        st = iso.raw_set_real(iso.addr, self._iso_in_vr, 3, self._buf)
        if st > 1:
            raise iso.fail("fmi2SetReal", st)

    def run(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        wave, iso = self.wave, self.iso
        theta, phi = np.empty(n), np.empty(n)
        buf, pbuf = self._buf, self._phi
        t0, h = self.t0, self.step
        iso_set, iso_step, iso_get = iso.raw_set_real, iso.raw_do_step, iso.raw_get_real
        wave_step, wave_get = wave.raw_do_step, wave.raw_get_real
        ia, wa = iso.addr, wave.addr
        for j in range(n):
            i = self.i + j
            t = t0 + i * h
            dt = (t0 + (i + 1) * h) - t  # t + dt lands on the grid exactly (Sterbenz)
            if iso_set(ia, self._iso_in_vr, 3, buf) > 1:
                raise iso.fail(f"fmi2SetReal at t = {t:.6g} s")
            st = iso_step(ia, t, dt, 1)
            if st != 0:
                raise iso.fail(f"fmi2DoStep from t = {t:.6g} s (h = {dt:g} s)", st)
            st = wave_step(wa, t, dt, 1)
            if st != 0:
                raise wave.fail(f"fmi2DoStep from t = {t:.6g} s (h = {dt:g} s)", st)
            if wave_get(wa, self._wave_out_vr, 3, buf) > 1:
                raise wave.fail(f"fmi2GetReal at t = {t + dt:.6g} s")
            if iso_get(ia, self._phi_vr, 1, pbuf) > 1:
                raise iso.fail(f"fmi2GetReal at t = {t + dt:.6g} s")
            theta[j] = buf[0]
            phi[j] = pbuf[0]
        self.i += n
        return theta, phi

    def free(self) -> None:
        for inst in self.instances:
            inst.free()
        self._folder.cleanup()
        # pythonfmu puts each instance's resources folder on sys.path and never takes it off
        sys.path[:] = [p for p in sys.path if not p.startswith(str(self._tmp))]


# ---------------------------------------------------------------------------------- workers

def _sweep_job(job: dict, report: Callable | None = None) -> dict:
    """Run one direction: in a worker process of rockiso.workers (progress goes to the parent), or
    here with ``report``. Ctrl-C (SIGTERM in a worker) is deferred while FMU code runs and stops the
    sweep at the next period (a KeyboardInterrupt inside FMU code would crash the process:
    rockiso.engines.common.DeferredInterrupt), the FMUs freed on the way out."""
    from ..engines.common import DeferredInterrupt
    from ..workers import report as to_parent

    report = report or to_parent
    direction = job["direction"]
    n = len(job["frequencies"])

    def progress(k, f, periods, ok):
        report(direction, k + 1, n, f, periods, ok)

    t_start = time.perf_counter()
    with DeferredInterrupt() as di:
        def check():
            if di.flag[0]:
                raise _Stopped()

        plant = FmuPlant(_bind(job["model"], job["sets"], job["fmus"]))
        try:
            res = stepped_sine(plant, job["frequencies"], job["amplitude"], SweepProtocol(**job["protocol"]),
                               progress=progress, check=check)
        finally:
            plant.free()
    return {"frequency_hz": res.frequency_hz.tolist(), "re": res.response.real.tolist(),
            "im": res.response.imag.tolist(), "settled": res.settled.tolist(),
            "periods": res.periods.tolist(), "phi_mean": res.phi_mean.tolist(),
            "wall_time": time.perf_counter() - t_start}


def _not_run(freqs) -> SteppedSine:
    """The place of a direction that was not asked for: NaN everywhere (null in JSON)."""
    nan = np.full(len(freqs), np.nan)
    return SteppedSine(np.asarray(freqs), nan + 0j, np.zeros(len(freqs), dtype=bool),
                       np.zeros(len(freqs), dtype=int), nan, {"not_run": True})


def _to_sweep(d: dict) -> SteppedSine:
    return SteppedSine(np.array(d["frequency_hz"]), np.array(d["re"]) + 1j * np.array(d["im"]),
                       np.array(d["settled"], dtype=bool), np.array(d["periods"], dtype=int),
                       np.array(d["phi_mean"]), {"wall_time": d["wall_time"]}).sorted()


def _run_jobs(jobs: list[dict], parallel: bool, progress) -> list[dict]:
    """The sweeps' results: in worker processes of :class:`rockiso.workers.WorkerPool` (one per
    direction; Ctrl-C stops both at their next period, and neither outlives this process however it
    ends), or one after the other here."""
    if not parallel:
        return _run_here(jobs, progress)
    from ..workers import WorkerPool

    def on_message(tag, message) -> None:
        if progress:
            progress(*message)

    with WorkerPool(len(jobs), name="rockiso-frf-worker", on_message=on_message,
                    temp_prefixes=("rockiso-frf-",)) as pool:
        return pool.map(_sweep_job, jobs)


def _run_here(jobs: list[dict], progress) -> list[dict]:
    """The sweeps one after the other in this process."""
    out = []
    for job in jobs:
        try:
            out.append(_sweep_job(job, report=lambda *a: progress and progress(*a)))
        except _Stopped:
            raise KeyboardInterrupt from None
    return out


# ---------------------------------------------------------------------------------- result

@dataclass
class FrfResult:
    """Both sweeps on the ascending ``frequency_hz`` grid, the jumps and the references."""

    model: str
    amplitude: float  # rad
    frequency_hz: np.ndarray
    up: SteppedSine
    down: SteppedSine
    up_sweep_jump_hz: float | None
    down_sweep_jump_hz: float | None
    parted: np.ndarray
    params: object  # IsolatorParameters
    sets: list[str] = field(default_factory=list)
    protocol: SweepProtocol = field(default_factory=SweepProtocol)
    wall_time: float = 0.0
    parallel: bool = True
    label: str = ""  # what the sets mean, for titles (e.g. "Eq. (18), zeta = 0.17")

    def linearised_model(self):
        from .linear import linearised_full_mechanism, linearised_reduced_model

        return (linearised_full_mechanism if self.model == "full" else linearised_reduced_model)(self.params)

    def linearised_response(self, f_hz) -> np.ndarray:
        """The linearised model's complex G(j 2 pi f) at ``f_hz``."""
        G = self.linearised_model()
        return np.array([complex(G(2j * math.pi * float(f))) for f in np.atleast_1d(f_hz)])

    def averaging(self):
        """The reduced model's averaged response curve in SI (Omega = omega, w0 = 1 rad/s), or None
        for the full mechanism. The damping is c_t plus the spring-axis damper's describing function;
        joint friction is left out of it (``averaging_note``)."""
        if self.model != "reduced":
            return None
        from ..models.qzs_harmonic import equivalent_axial_damping, response_curve

        p = self.params
        lb = (p.lambda1 / p.I_phi, p.lambda2 / p.I_phi, p.lambda3 / p.I_phi)
        if p.c == 0.0:
            zeta = p.c_t / (2.0 * p.I_phi)
        else:
            zeta = np.vectorize(lambda r: (p.c_t + equivalent_axial_damping(p, r)) / (2.0 * p.I_phi))
        return response_curve(self.amplitude, zeta, lb)

    def averaging_note(self) -> str:
        if self.model != "reduced":
            return ""
        return "friction (mu > 0) not in the averaging" if self.params.mu > 0 else ""

    def averaging_summary(self) -> dict | None:
        curve = self.averaging()
        if curve is None:
            return None
        from ..models.qzs_harmonic import curve_jumps, fixed_points_on_curve

        wu, wd = curve_jumps(curve)
        iso, res = [], []
        for f in self.frequency_hz:
            pts = [p for p in fixed_points_on_curve(curve, 2 * math.pi * f) if p["stable"]]
            iso.append(pts[0]["transmissibility"] if pts else None)
            res.append(pts[-1]["transmissibility"] if len(pts) > 1 else None)
        to_hz = lambda w: None if w is None else w / (2 * math.pi)  # noqa: E731
        return {"up_sweep_jump_hz": to_hz(wd), "down_sweep_jump_hz": to_hz(wu),
                "isolation_branch": iso, "resonant_branch": res,
                "note": self.averaging_note() or None}

    def to_json(self) -> dict:
        """The result as a JSON-ready dict (the contract keys first; no NaN: null)."""
        lin = self.linearised_response(self.frequency_hz)

        def sweep(s: SteppedSine) -> dict:
            return {"transmissibility": _finite(s.transmissibility), "phase_deg": _finite(s.phase_deg),
                    "settled": [bool(x) for x in s.settled], "periods": [int(x) for x in s.periods],
                    "phi_mean_deg": _finite(np.degrees(s.phi_mean))}

        return {
            "frequency_hz": _finite(self.frequency_hz),
            "up": sweep(self.up),
            "down": sweep(self.down),
            "up_sweep_jump_hz": self.up_sweep_jump_hz,
            "down_sweep_jump_hz": self.down_sweep_jump_hz,
            "model": self.model,
            "amplitude_deg": math.degrees(self.amplitude),
            "sets": list(self.sets),
            "label": self.label or None,
            "linearised": {"transmissibility": _finite(np.abs(lin)),
                           "phase_deg": _finite(np.degrees(np.angle(lin)))},
            "averaging": self.averaging_summary(),
            "protocol": asdict(self.protocol),
            "wall_time_s": self.wall_time,
            "parallel": self.parallel,
        }

    def json_bytes(self) -> bytes:
        return (json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n").encode()

    def csv_bytes(self) -> bytes:
        lin = self.linearised_response(self.frequency_hz)
        lines = ["frequency_hz,up_transmissibility,up_phase_deg,up_settled,down_transmissibility,"
                 "down_phase_deg,down_settled,linearised_transmissibility,linearised_phase_deg"]
        for i, f in enumerate(self.frequency_hz):
            lines.append(",".join([repr(float(f)), repr(float(self.up.transmissibility[i])),
                                   repr(float(self.up.phase_deg[i])), str(bool(self.up.settled[i])).lower(),
                                   repr(float(self.down.transmissibility[i])),
                                   repr(float(self.down.phase_deg[i])),
                                   str(bool(self.down.settled[i])).lower(), repr(float(abs(lin[i]))),
                                   repr(float(np.degrees(np.angle(lin[i]))))]))
        return ("\n".join(lines) + "\n").encode()

    def text(self) -> str:
        """The table ``rockiso frf`` prints."""
        lin = self.linearised_response(self.frequency_hz)
        db = lambda x: 20 * math.log10(x) if x > 0 else (-math.inf if x == 0 else math.nan)  # noqa: E731
        head = (f"rockiso frf: QzsIsolator model {self.model}, theta amplitude "
                f"{math.degrees(self.amplitude):.4g} deg, {len(self.frequency_hz)} frequencies "
                f"{self.frequency_hz[0]:.4g}..{self.frequency_hz[-1]:.4g} Hz"
                + (f", {self.label}" if self.label else f", {' '.join(self.sets)}" if self.sets else ""))
        lines = [head, "first-harmonic transmissibility |phi_1|/|theta_1| and phase of phi against theta "
                 "(* = not settled within max_periods)",
                 f"{'f [Hz]':>9} {'up [dB]':>9} {'up [deg]':>9} {'down [dB]':>10} {'down [deg]':>10} "
                 f"{'lin. [dB]':>10} {'lin. [deg]':>10}"]
        def cell(sw: SteppedSine, i: int, width: int) -> str:
            if sw.info.get("not_run"):
                return f"{'-':>{width}} {'-':>{width - 1}} "
            return (f"{db(sw.transmissibility[i]):{width}.2f}{' ' if sw.settled[i] else '*'}"
                    f"{sw.phase_deg[i]:{width - 1}.1f} ")

        for i, f in enumerate(self.frequency_hz):
            lines.append(f"{f:9.4g} {cell(self.up, i, 9)}{cell(self.down, i, 10)}"
                         f"{db(abs(lin[i])):10.2f} {math.degrees(np.angle(lin[i])):10.1f}")
        j = lambda v: "does not jump" if v is None else f"jumps at {v:.4g} Hz"  # noqa: E731
        if self.up.info.get("not_run") or self.down.info.get("not_run"):
            lines.append("one direction only: no jump frequencies (they need both sweeps)")
        else:
            lines.append(f"up sweep {j(self.up_sweep_jump_hz)}; down sweep {j(self.down_sweep_jump_hz)}")
        av = self.averaging_summary()
        if av is not None:
            lines.append(f"averaging (Eq. 18): up sweep {j(av['up_sweep_jump_hz'])}; down sweep "
                         f"{j(av['down_sweep_jump_hz'])}" + (f" ({av['note']})" if av["note"] else ""))
        n_bad = sum(int((~x.settled).sum()) for x in (self.up, self.down) if not x.info.get("not_run"))
        if n_bad:
            lines.append(f"warning: {n_bad} point(s) did not settle within {self.protocol.max_periods} "
                         f"periods (tolerance {self.protocol.tolerance:g})")
        lines.append(f"wall time {self.wall_time:.1f} s ({'two processes' if self.parallel else 'serial'})")
        return "\n".join(lines)

    def plot(self, ax=None):
        """Both sweeps, the linearised Bode and the averaging branches: a matplotlib Figure with
        magnitude and phase, or the magnitude panel drawn into ``ax`` (rockiso.plots.frf_figure)."""
        from ..plots import frf_figure

        return frf_figure(self, ax)

    def plot_png(self) -> bytes:
        from ..plots import png

        return png(self.plot())

    def write(self, out_dir) -> dict[str, Path]:
        """frf.json, frf.csv and frf.png in ``out_dir``, written together (atomically)."""
        from ..files import atomic_write_files

        return atomic_write_files(out_dir, {"frf.json": self.json_bytes(), "frf.csv": self.csv_bytes(),
                                            "frf.png": self.plot_png()})


def _finite(values) -> list:
    """A list of floats with NaN and infinities as None (strict JSON)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]


# ---------------------------------------------------------------------------------- set-up

def _frf_scenario(model: str):
    """SeaWave -> QzsIsolator as a scenario, so that --set is checked exactly as for ``rockiso run``."""
    from ..scenario import Component, Connection, Connector, Parameter, Scenario

    wave = Component("wave", "resources/SeaWave.fmu",
                     [Connector(n, "output", "Real") for n in FmuPlant.WAVE_OUT])
    iso = Component("isolator", "resources/QzsIsolator.fmu",
                    [Connector(n, "input", "Real") for n in FmuPlant.WAVE_OUT]
                    + [Connector("phi", "output", "Real"), Connector("use_rate_inputs", "parameter", "Boolean"),
                       Connector("model", "parameter", "Integer")],
                    {"use_rate_inputs": Parameter("use_rate_inputs", "Boolean", True),
                     "model": Parameter("model", "Integer", MODELS[model])},
                    "resources/isolator.ssv")
    conns = [Connection("wave", n, "isolator", n) for n in FmuPlant.WAVE_OUT]
    return Scenario("frf", [wave, iso], conns)


def _bind(model: str, sets, fmus=None, fmu_dir=None):
    from ..binding import bind

    return bind(_frf_scenario(model), list(sets), fmus=fmus, fmu_dir=fmu_dir)


def frequencies(f_min: float, f_max: float, points: int, spacing: str = "log") -> np.ndarray:
    """The ascending frequency grid [Hz], both ends included."""
    if not (math.isfinite(f_min) and f_min > 0):
        raise RockisoError(f"--f-min = {f_min!r} Hz is out of range: valid is f_min > 0 Hz")
    if not (math.isfinite(f_max) and f_max > f_min):
        raise RockisoError(f"--f-max = {f_max!r} Hz is out of range: valid is f_max > f_min = {f_min:g} Hz")
    if not (isinstance(points, int) and 2 <= points <= 2000):
        raise RockisoError(f"--points = {points!r} is out of range: valid is a whole number 2..2000")
    if spacing == "log":
        return np.geomspace(f_min, f_max, points)
    if spacing == "linear":
        return np.linspace(f_min, f_max, points)
    raise RockisoError(f"--spacing = {spacing!r}: valid is 'log' or 'linear'")


def eq18_sets(zeta: float, w0_hz: float = 1.0, I_phi: float = 0.358, lb=(2.2, -0.18, 0.08)) -> list[str]:
    """``--set`` options that make the reduced model the paper's nondimensional Eq. (18) with damping
    ratio ``zeta`` and lambda_bar ``lb``, on the time scale w0 = 2 pi ``w0_hz``: then f [Hz] =
    Omega w0_hz. (I_phi psi'' + c_t psi' + lambda_i psi^(2i+1) = -I_phi theta'' with
    lambda_i = lb_i I_phi w0^2, c_t = 2 zeta I_phi w0; the spring-axis damper c and friction off.)"""
    w0 = 2 * math.pi * w0_hz
    K = I_phi * w0 ** 2
    return [f"isolator.I_phi={I_phi!r}", "isolator.c=0", "isolator.mu=0",
            f"isolator.c_t={2 * zeta * I_phi * w0!r}"] + \
        [f"isolator.lambda{i + 1}={lb[i] * K!r}" for i in range(3)]


def _check_sets(sets) -> None:
    from ..scenario import parse_set

    for text in sets:
        comp, name, _ = parse_set(text)
        if comp != "isolator":
            raise RockisoError(f"--set {text!r}: only the isolator's parameters can be set "
                               f"(isolator.PARAM=VALUE); the sweep drives the wave itself")
        if name == "model":
            raise RockisoError(f"--set {text!r}: choose the model with --model full|reduced")


def run_frf(amplitude: float, *, model: str = "full", f_min: float = 0.05, f_max: float = 0.5,
            points: int = 20, spacing: str = "log", sets=(), protocol: SweepProtocol | None = None,
            parallel: bool = True, fmus: dict | None = None, fmu_dir=None,
            progress: Callable | None = None, directions=("up", "down"), label: str = "") -> FrfResult:
    """Stepped-sine sweeps of the isolator FMU; see the module docstring.

    ============ =====================================================================================
    amplitude    theta amplitude [rad]
    model        "full" (model = 1) or "reduced" (model = 2, Eq. 17)
    f_min, f_max frequency range [Hz]; ``points`` frequencies, ``spacing`` "log" (default) or "linear"
    sets         ["isolator.PARAM=VALUE", ...], checked as ``rockiso run`` checks them
    protocol     :class:`~rockiso.models.stepped_sine.SweepProtocol` (hold, settle, measure)
    parallel     the two directions in two worker processes (default) or one after the other here
    fmus         {modelIdentifier: path} of built FMUs (default: built on demand, see binding)
    progress     f(direction, done, total, f_hz, periods, settled) after each frequency
    directions   ("up", "down") (default); one of them alone runs just that sweep (the other is
                 then a copy and no jumps are reported)
    ============ =====================================================================================
    """
    from .linear_compare import isolator_params

    if model not in MODELS:
        raise RockisoError(f"--model = {model!r}: valid is 'full' or 'reduced'")
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise RockisoError(f"--amplitude = {math.degrees(amplitude)!r} deg is out of range: valid is "
                           f"amplitude > 0 deg")
    if not set(directions) <= {"up", "down"} or not directions:
        raise RockisoError(f"directions = {directions!r}: valid is 'up', 'down' or both")
    freqs = frequencies(f_min, f_max, points, spacing)
    proto = protocol or SweepProtocol()
    sets = list(sets)
    _check_sets(sets)
    bound = _bind(model, sets, fmus, fmu_dir)
    iso = bound.component("isolator")
    values = {n: p.value for n, p in iso.component.parameters.items()}
    params = isolator_params(values, origin={n: p.origin for n, p in iso.component.parameters.items()})
    paths = {c.component.model_identifier: str(c.fmu) for c in bound.components}
    jobs = []
    for d in directions:
        jobs.append({"direction": d, "fmus": paths, "model": model, "sets": sets,
                     "frequencies": (freqs if d == "up" else freqs[::-1]).tolist(),
                     "amplitude": float(amplitude), "protocol": asdict(proto)})
    t0 = time.perf_counter()
    out = _run_jobs(jobs, parallel and len(jobs) > 1, progress)
    wall = time.perf_counter() - t0
    sweeps = {d: _to_sweep(o) for d, o in zip(directions, out)}
    up = sweeps.get("up") or _not_run(freqs)
    down = sweeps.get("down") or _not_run(freqs)
    if len(sweeps) == 2:
        uj, dj, parted = find_jumps(freqs, up.response, down.response,
                                    settled=up.settled & down.settled)
    else:
        uj = dj = None
        parted = np.zeros(freqs.size, dtype=bool)
    return FrfResult(model, float(amplitude), freqs, up, down, uj, dj, parted, params, sets, proto, wall,
                     parallel and len(jobs) > 1, label)
