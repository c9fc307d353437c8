"""The result of a co-simulated frequency response (rockiso.analysis.frf): both stepped-sine sweeps
on one ascending grid, their jump frequencies and the references beside them (the linearised
model's python-control Bode, the reduced model's averaging branches); its contract outputs
(``frf.json`` keys, ``frf.csv`` columns, the table ``rockiso frf`` prints) and its figure."""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..models.stepped_sine import SteppedSine, SweepProtocol

__all__ = ["FrfResult", "not_run", "sweep_from_job"]


def not_run(freqs) -> SteppedSine:
    """The place of a direction that was not asked for: NaN everywhere (null in JSON)."""
    nan = np.full(len(freqs), np.nan)
    return SteppedSine(np.asarray(freqs), nan + 0j, np.zeros(len(freqs), dtype=bool),
                       np.zeros(len(freqs), dtype=int), nan, {"not_run": True})


def sweep_from_job(d: dict) -> SteppedSine:
    """One direction as a worker returned it (plain lists), in ascending frequency."""
    return SteppedSine(np.array(d["frequency_hz"]), np.array(d["re"]) + 1j * np.array(d["im"]),
                       np.array(d["settled"], dtype=bool), np.array(d["periods"], dtype=int),
                       np.array(d["phi_mean"]), {"wall_time": d["wall_time"]}).sorted()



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
