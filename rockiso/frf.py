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

    from rockiso.frf import run_frf
    r = run_frf(math.radians(2.0), model="full", f_min=0.1, f_max=1.0, points=10,
                sets=["isolator.h=-0.025", "isolator.c_t=0.3"])
    r.up.transmissibility, r.up_sweep_jump_hz
"""
from __future__ import annotations

import ctypes
import io
import json
import math
import re
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import RockisoError
from .models.excitation import Harmonic
from .models.stepped_sine import SteppedSine, SweepProtocol, find_jumps, stepped_sine

__all__ = ["FrfResult", "run_frf", "eq18_sets", "FmuPlant", "MODELS"]

MODELS = {"full": 1, "reduced": 2}
_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
_PROTO_DOSTEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                 ctypes.c_int)
_PROTO_RW = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                             ctypes.c_void_p)


class _Stopped(Exception):
    """The parent asked a worker to stop (Ctrl-C)."""


# ------------------------------------------------------------------------------------- one FMU

class _Fmu:
    """One co-simulation instance on fmpy's FMU2Slave, with its log kept for error messages, and raw
    doStep/getReal/setReal entry points for the step loop (fmpy's wrappers convert arguments and
    check the status on every call, several microseconds each)."""

    def __init__(self, path: Path, name: str, unzip_root: Path):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
            defaultCallbacks

        self.path, self.name = Path(path), name
        self.md = read_model_description(str(path), validate=False)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        unzip = extract(str(path), unzipdir=str(unzip_root / name))
        self.messages: list[tuple[int, str]] = []

        def log(env, inst, status, category, message):
            try:
                self.messages.append((int(status), message.decode("utf-8", "replace") if message else ""))
                del self.messages[:-20]
            except Exception:  # pragma: no cover - never raise into C
                pass

        self._log = fmi2CallbackLoggerTYPE(log)  # kept alive as long as the instance
        self._cb = fmi2CallbackFunctions()
        self._cb.logger = self._log
        self._cb.allocateMemory = defaultCallbacks.allocateMemory
        self._cb.freeMemory = defaultCallbacks.freeMemory
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.instantiated = False
        # a plain file:/// URI: fmpy's percent-escaped one crashes pythonfmu (see rockiso.engine)
        uri = "file://" + Path(unzip, "resources").resolve().as_posix()
        if re.search("%[0-9A-Fa-f]{2}", uri):  # pythonfmu would decode it and crash
            raise RockisoError(f"{self.path.name}: unpacked into {unzip}, whose name holds a %-escape; "
                               f"set TMPDIR to a folder without one")
        s = self.slave
        s.callbacks = self._cb
        s.component = s.fmi2Instantiate(name.encode(), 1, s.guid.encode(), uri.encode(),
                                        ctypes.byref(self._cb), 0, 1)
        if not s.component:
            self.free()
            raise RockisoError(f"{self.path.name} ('{name}'): fmi2Instantiate failed{self._last()}")
        self.instantiated = True
        self.addr = s.component if isinstance(s.component, int) else \
            ctypes.cast(s.component, ctypes.c_void_p).value
        self.do_step = _PROTO_DOSTEP(("fmi2DoStep", s.dll))
        self.get_real = _PROTO_RW(("fmi2GetReal", s.dll))
        self.set_real = _PROTO_RW(("fmi2SetReal", s.dll))

    def _last(self) -> str:
        generic = ("unknown error", "Fatal py exception")
        for st, text in reversed(self.messages):
            if st >= 2 and text.strip() and not any(g in text for g in generic):
                return ": " + text.strip().splitlines()[-1]
        return ""

    def call(self, what: str, fn, *args):
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args)
        except FMICallException as exc:
            st = _STATUS[exc.status] if 0 <= exc.status < len(_STATUS) else exc.status
            raise RockisoError(f"{self.path.name} ('{self.name}'): {what} failed with status {st}"
                               f"{self._last()}") from None

    def set_values(self, values: dict) -> None:
        s = self.slave
        setters = {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean,
                   "String": s.setString}
        for name, value in values.items():
            self.call(f"setting {name} = {value!r}", setters[self.types[name]], [self.vr[name]], [value])

    def initialize(self, start_time: float, values: dict) -> None:
        self.set_values(values)
        self.call("fmi2SetupExperiment", self.slave.setupExperiment, None, start_time)
        self.call("fmi2EnterInitializationMode", self.slave.enterInitializationMode)
        self.call("fmi2ExitInitializationMode", self.slave.exitInitializationMode)

    def free(self) -> None:
        s = self.slave
        if self.instantiated:
            for fn in (s.fmi2Terminate, s.fmi2FreeInstance):
                try:
                    fn(s.component)
                except Exception:
                    pass
            self.instantiated = False
        try:
            s.freeLibrary()
        except Exception:
            pass


class FmuPlant:
    """The stepped-sine plant (see :mod:`rockiso.models.stepped_sine`) made of a QzsIsolator and a
    SeaWave FMU. ``isolator_values``: {FMU parameter name: value} set before initialization."""

    WAVE_OUT = ("theta", "theta_dot", "theta_ddot")

    def __init__(self, fmus: dict[str, str | Path], isolator_values: dict):
        self._tmp = Path(tempfile.mkdtemp(prefix="rockiso-frf-"))
        self.wave = self.iso = None
        try:
            self.iso = _Fmu(Path(fmus["QzsIsolator"]), "isolator", self._tmp)
            self.wave = _Fmu(Path(fmus["SeaWave"]), "wave", self._tmp)
            self._iso_values = dict(isolator_values)
            self._wave_out_vr = (ctypes.c_uint * 3)(*(self.wave.vr[n] for n in self.WAVE_OUT))
            self._iso_in_vr = (ctypes.c_uint * 3)(*(self.iso.vr[n] for n in self.WAVE_OUT))
            self._phi_vr = (ctypes.c_uint * 1)(self.iso.vr["phi"])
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
        if self._started:
            wave.call("fmi2Terminate", wave.slave.terminate)
            wave.call("fmi2Reset", wave.slave.reset)
        wave.initialize(t0, values)
        self._read_wave()
        if not self._started:
            # inputs before initialization: the isolator's initial outputs follow theta(t0)
            iso = self.iso
            iso.set_values(self._iso_values)
            iso.call("fmi2SetupExperiment", iso.slave.setupExperiment, None, t0)
            iso.call("fmi2EnterInitializationMode", iso.slave.enterInitializationMode)
            self._write_iso()
            iso.call("fmi2ExitInitializationMode", iso.slave.exitInitializationMode)
            self._started = True
        self.excitation, self.t0, self.step, self.i = excitation, t0, step, 0

    def _read_wave(self) -> None:
        w = self.wave
        if w.get_real(w.addr, self._wave_out_vr, 3, self._buf) > 1:
            w.call("fmi2GetReal", w.slave.getReal, list(self._wave_out_vr))

    def _write_iso(self) -> None:
        iso = self.iso
        if iso.set_real(iso.addr, self._iso_in_vr, 3, self._buf) > 1:
            iso.call("fmi2SetReal", iso.slave.setReal, list(self._iso_in_vr), list(self._buf))

    def run(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        wave, iso = self.wave, self.iso
        theta, phi = np.empty(n), np.empty(n)
        buf, pbuf = self._buf, self._phi
        t0, h = self.t0, self.step
        for j in range(n):
            i = self.i + j
            t = t0 + i * h
            dt = (t0 + (i + 1) * h) - t  # so that t + dt lands on the grid exactly
            if iso.set_real(iso.addr, self._iso_in_vr, 3, buf) > 1:
                self._write_iso()
            if iso.do_step(iso.addr, t, dt, 1) != 0:
                raise RockisoError(f"{iso.path.name}: fmi2DoStep from t = {t:.6g} s (h = {dt:g} s) did "
                                   f"not complete{iso._last()}")
            if wave.do_step(wave.addr, t, dt, 1) != 0:
                raise RockisoError(f"{wave.path.name}: fmi2DoStep from t = {t:.6g} s did not "
                                   f"complete{wave._last()}")
            if wave.get_real(wave.addr, self._wave_out_vr, 3, buf) > 1:
                self._read_wave()
            if iso.get_real(iso.addr, self._phi_vr, 1, pbuf) > 1:
                iso.call("fmi2GetReal", iso.slave.getReal, [self._phi_vr[0]])
            theta[j] = buf[0]
            phi[j] = pbuf[0]
        self.i += n
        return theta, phi

    def free(self) -> None:
        for f in (self.iso, self.wave):
            if f is not None:
                f.free()
        shutil.rmtree(self._tmp, ignore_errors=True)
        # pythonfmu puts each instance's resources folder on sys.path and never takes it off
        sys.path[:] = [p for p in sys.path if not p.startswith(str(self._tmp))]


# ---------------------------------------------------------------------------------- workers

_QUEUE = None
_STOP = None


def _init_worker(queue, stop) -> None:
    import signal

    global _QUEUE, _STOP
    _QUEUE, _STOP = queue, stop
    # Ctrl-C reaches the whole process group: the parent asks the workers to stop through ``stop``
    # instead, so that no KeyboardInterrupt is raised inside FMU code (pythonfmu crashes on it)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _sweep_job(job: dict) -> dict:
    """Run one direction (in a worker process, or in-process with ``report``/``stop`` given)."""
    report = job.pop("report", None) or (lambda *a: _QUEUE.put(a) if _QUEUE is not None else None)
    stop = job.pop("stop", None) or _STOP
    direction = job["direction"]
    n = len(job["frequencies"])

    def check():
        if stop is not None and stop.is_set():
            raise _Stopped()

    def progress(k, f, periods, ok):
        report(direction, k + 1, n, f, periods, ok)

    t_start = time.perf_counter()
    plant = FmuPlant(job["fmus"], job["isolator_values"])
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
    import threading

    if not parallel:
        stop = threading.Event()
        out = []
        for job in jobs:
            out.append(_sweep_job({**job, "report": lambda *a: progress and progress(*a), "stop": stop}))
        return out
    import multiprocessing
    import queue as queue_mod
    from concurrent.futures import ProcessPoolExecutor

    # spawn, not fork: a forked child would inherit the parent's threads and loaded libraries
    ctx = multiprocessing.get_context("spawn")
    q, stop = ctx.Queue(), ctx.Event()
    with ProcessPoolExecutor(max_workers=len(jobs), mp_context=ctx, initializer=_init_worker,
                             initargs=(q, stop)) as pool:
        futures = [pool.submit(_sweep_job, job) for job in jobs]
        try:
            while not all(f.done() for f in futures):
                try:
                    msg = q.get(timeout=0.2)
                except queue_mod.Empty:
                    continue
                if progress:
                    progress(*msg)
        except KeyboardInterrupt:
            stop.set()
            for f in futures:
                try:
                    f.result()
                except Exception:
                    pass
            raise
        while progress:
            try:
                progress(*q.get_nowait())
            except queue_mod.Empty:
                break
        return [f.result() for f in futures]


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
    params: object  # IsolatorParams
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
        from .models.qzs_harmonic import equivalent_axial_damping, response_curve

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
        from .models.qzs_harmonic import curve_jumps, fixed_points_on_curve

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

    def plot_png(self) -> bytes:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure

        f = self.frequency_hz
        fig = Figure(figsize=(10, 8), layout="constrained")
        a1, a2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
        fd = np.geomspace(f[0] / 1.08, f[-1] * 1.08, 400)
        lin = self.linearised_response(fd)
        with np.errstate(divide="ignore"):
            a1.plot(fd, 20 * np.log10(np.abs(lin)), color="k", lw=1.0,
                    label="linearised model (python-control Bode)" if np.any(lin != 0) else
                    "linearised model: G(s) = 0 (no linear stiffness or damping)")
        # phases drawn continuous: the Bode unwrapped along frequency, every other phase within
        # 180 deg of it at the same frequency (the JSON keeps (-180, 180])
        ref_deg = np.degrees(np.unwrap(np.angle(lin)))

        def near_ref(x, deg):
            ref = np.interp(np.log(np.clip(x, fd[0], fd[-1])), np.log(fd), ref_deg)
            return ref + (np.asarray(deg) - ref + 180.0) % 360.0 - 180.0

        a2.plot(fd, ref_deg, color="k", lw=1.0)
        curve = self.averaging()
        if curve is not None:
            W = curve.Omega / (2 * math.pi)
            note = self.averaging_note()
            for col in range(2):
                for stable, ls in ((True, "-"), (False, "--")):
                    m = curve.stable[:, col] if stable else ~curve.stable[:, col] & np.isfinite(W[:, col])
                    x = np.where(m, W[:, col], np.nan)
                    lbl = (f"averaging, {'stable' if stable else 'unstable'}"
                           + (f" ({note})" if note else "")) if col == 0 else None
                    a1.plot(x, 20 * np.log10(curve.transmissibility[:, col]), ls, color="0.55", lw=1.6,
                            label=lbl, zorder=1)
                    a2.plot(x, near_ref(np.nan_to_num(x, nan=fd[0]), np.degrees(curve.phase[:, col]))
                            + np.where(np.isfinite(x), 0.0, np.nan), ls, color="0.55", lw=1.6, zorder=1)
        phases = [ref_deg]
        for s, name, mk, col in ((self.up, "up sweep", "^", "C0"), (self.down, "down sweep", "v", "C3")):
            if s.info.get("not_run"):
                continue
            T = 20 * np.log10(np.maximum(s.transmissibility, 1e-300))
            a1.plot(f, T, "-", color=col, lw=0.8, alpha=0.6)
            a1.plot(f[s.settled], T[s.settled], mk, color=col, ms=6, label=f"co-simulation, {name}")
            if (~s.settled).any():
                a1.plot(f[~s.settled], T[~s.settled], mk, mfc="none", color=col, ms=8,
                        label=f"{name}: not settled")
            a2.plot(f, near_ref(f, s.phase_deg), mk + "-", color=col, ms=5, lw=0.8)
            phases.append(near_ref(f, s.phase_deg))
        for v, name, col, y in ((self.up_sweep_jump_hz, "up-sweep jump", "C0", 0.10),
                                (self.down_sweep_jump_hz, "down-sweep jump", "C3", 0.02)):
            if v is not None:
                for a in (a1, a2):
                    a.axvline(v, color=col, ls=":", lw=1.2)
                a1.annotate(f"{name} {v:.4g} Hz", (v, y), xycoords=("data", "axes fraction"),
                            color=col, fontsize=8, ha="center", va="bottom",
                            bbox=dict(fc="white", ec="none", alpha=0.8))
        T_all = np.concatenate([self.up.transmissibility, self.down.transmissibility])
        T_all = T_all[np.isfinite(T_all) & (T_all > 0)]
        if T_all.size:
            lo, hi = 20 * np.log10(T_all.min()), 20 * np.log10(T_all.max())
            a1.set_ylim(min(lo - 10, -20), max(hi + 10, 10))
        a1.set_xscale("log")
        a1.set_xlim(f[0] / 1.08, f[-1] * 1.08)
        a1.set_ylabel("transmissibility |phi_1|/|theta_1| [dB]")
        a1.set_title(f"QzsIsolator ({self.model} model), stepped sine, theta amplitude "
                     f"{math.degrees(self.amplitude):.4g} deg"
                     + (f"\n{self.label}" if self.label else _sets_caption(self.sets)), fontsize=10)
        a1.grid(True, which="both", alpha=0.3)
        a1.legend(fontsize=8, loc="best")
        a2.set_ylabel("phase of phi against theta [deg]")
        a2.set_xlabel("frequency [Hz]")
        ph = np.concatenate(phases)
        ph = ph[np.isfinite(ph)]
        lo, hi = np.floor(ph.min() / 45.0) * 45.0, np.ceil(ph.max() / 45.0) * 45.0
        if lo == hi:
            lo, hi = lo - 45.0, hi + 45.0
        a2.set_ylim(lo - 5, hi + 5)
        span = hi - lo
        a2.set_yticks(np.arange(lo, hi + 1, 15.0 if span <= 90 else 30.0 if span <= 180 else
                                45.0 if span <= 360 else 90.0))
        a2.grid(True, which="both", alpha=0.3)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
        return buf.getvalue()

    def write(self, out_dir) -> dict[str, Path]:
        """frf.json, frf.csv and frf.png in ``out_dir``, written together (atomically)."""
        from .results import atomic_write_files

        return atomic_write_files(out_dir, {"frf.json": self.json_bytes(), "frf.csv": self.csv_bytes(),
                                            "frf.png": self.plot_png()})


def _sets_caption(sets) -> str:
    """The --set values for a plot title: short numbers, wrapped."""
    import textwrap

    if not sets:
        return ""
    parts = []
    for text in sets:
        name, _, value = text.partition("=")
        try:
            value = f"{float(value):.4g}"
        except ValueError:
            pass
        parts.append(f"{name.split('.', 1)[-1]} = {value}")
    return "\n" + "\n".join(textwrap.wrap(", ".join(parts), 110))


def _finite(values) -> list:
    """A list of floats with NaN and infinities as None (strict JSON)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]


# ---------------------------------------------------------------------------------- set-up

def _frf_scenario():
    """SeaWave -> QzsIsolator as a scenario, so that --set is checked exactly as for ``rockiso run``."""
    from .scenario import Component, Connection, Connector, Parameter, Scenario

    wave = Component("wave", "resources/SeaWave.fmu",
                     [Connector(n, "output", "Real") for n in FmuPlant.WAVE_OUT])
    iso = Component("isolator", "resources/QzsIsolator.fmu",
                    [Connector(n, "input", "Real") for n in FmuPlant.WAVE_OUT]
                    + [Connector("phi", "output", "Real"), Connector("use_rate_inputs", "parameter", "Boolean")],
                    {"use_rate_inputs": Parameter("use_rate_inputs", "Boolean", True)},
                    "resources/isolator.ssv")
    conns = [Connection("wave", n, "isolator", n) for n in FmuPlant.WAVE_OUT]
    return Scenario("frf", [wave, iso], conns)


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
    from .scenario import parse_set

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
    from .binding import bind
    from .linear_compare import isolator_params
    from .scenario import Connector, Parameter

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
    scn = _frf_scenario()
    iso_comp = scn.component("isolator")
    iso_comp.parameters["model"] = Parameter("model", "Integer", MODELS[model])
    iso_comp.connectors.append(Connector("model", "parameter", "Integer"))
    bound = bind(scn, sets, fmus=fmus, fmu_dir=fmu_dir)
    iso = bound.component("isolator")
    values = {n: p.value for n, p in iso.component.parameters.items()}
    params = isolator_params(values, origin={n: p.origin for n, p in iso.component.parameters.items()})
    paths = {c.component.model_identifier: str(c.fmu) for c in bound.components}
    jobs = []
    for d in directions:
        jobs.append({"direction": d, "fmus": paths, "isolator_values": values,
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
