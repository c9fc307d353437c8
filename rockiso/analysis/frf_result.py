"""The result of a co-simulated frequency response (rockiso.analysis.frf): both stepped-sine sweeps
on one ascending grid, their jump frequencies and the references beside them; its contract outputs
(``frf.json`` keys, ``frf.csv`` columns, the table ``rockiso frf`` prints) and its figure.

The references:

* the linearised model's python-control Bode, left out (with a note) where it is identically zero
  (no linear stiffness or damping on psi: the reduced model without c_t and friction), so that no
  "-inf dB" is printed or drawn;
* the *linear isolator* the designer would compare with: the mechanism's inertia and inertial
  coupling C(0) on one linear spring and damper on psi (``coupled_spring_damper`` of ``rockiso
  linear``; the bare ``spring_damper`` for the reduced model, which has no coupling), its stiffness
  the static torque's secant and its damping the describing function's, both matched at the base
  amplitude (the stroke of a platform that stays level);
* for the reduced model, the averaging branches of Eq. (18), whose jump frequencies are reported
  only inside the swept range.

Phases are kept in (-180, 180] deg (``phase_deg``) and, unwrapped along frequency, in
``phase_unwrapped_deg`` and the figure."""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..models.stepped_sine import SteppedSine, SweepProtocol
from ..files import atomic_write_files
from ..models.qzs_harmonic import curve_jumps, equivalent_axial_damping, fixed_points_on_curve, response_curve
from ..plots import frf_figure, png
from .linear import linearised_full_mechanism, linearised_reduced_model
from .linear_compare import linear_models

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
        return (linearised_full_mechanism if self.model == "full" else linearised_reduced_model)(self.params)

    def linearised_note(self) -> str:
        """Why the linearised model is left out, or ''."""
        G = self.linearised_model()
        if not np.any(np.asarray(G.num[0][0], dtype=float)):
            return ("linearised model left out: G(s) = 0, no linear stiffness or damping on psi at the "
                    "central position (a cubic torque and no c_t or friction)")
        return ""

    def linearised_response(self, f_hz) -> np.ndarray | None:
        """The linearised model's complex G(j 2 pi f) at ``f_hz``; None where it is identically zero
        (:meth:`linearised_note`). Non-finite values (a pole on the axis) are NaN."""
        if self.linearised_note():
            return None
        G = self.linearised_model()
        with np.errstate(all="ignore"):
            out = np.array([complex(G(2j * math.pi * float(f))) for f in np.atleast_1d(f_hz)])
        return np.where(np.isfinite(out), out, np.nan + 0j)

    def linear_isolator(self):
        """The linear isolator of the module docstring as a ``rockiso linear`` LinearModel (matched at
        rho = the base amplitude; a friction's rate amplitude at the grid's geometric centre)."""
        f_mid = math.sqrt(float(self.frequency_hz[0]) * float(self.frequency_hz[-1]))
        refs = linear_models(self.params, self.model, rho=self.amplitude,
                             rate_amplitude=self.amplitude * 2 * math.pi * f_mid)
        return refs["coupled_spring_damper" if self.model == "full" else "spring_damper"]

    def linear_isolator_response(self, f_hz) -> np.ndarray:
        return self.linear_isolator().response(f_hz)

    def unwrapped_phase_deg(self, s: SteppedSine) -> np.ndarray:
        """A sweep's phase [deg] unwrapped along the ascending grid, the first point within 180 deg of
        the linear isolator's phase there (NaN where the sweep has no point)."""
        out = np.full(self.frequency_hz.size, np.nan)
        ok = np.isfinite(s.response)
        if not ok.any():
            return out
        ph = np.unwrap(np.angle(s.response[ok]))
        ref = float(np.angle(self.linear_isolator_response(self.frequency_hz[ok][0])[0]))
        ph += 2 * math.pi * round((ref - ph[0]) / (2 * math.pi))
        out[ok] = np.degrees(ph)
        return out

    def settled_both(self) -> np.ndarray:
        """The points where both directions settled: the ones jump detection uses."""
        return self.up.settled & self.down.settled

    def averaging(self):
        """The reduced model's averaged response curve in SI (Omega = omega, w0 = 1 rad/s), or None
        for the full mechanism. The damping is c_t plus the spring-axis damper's describing function;
        joint friction is left out of it (``averaging_note``)."""
        if self.model != "reduced":
            return None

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

        wu, wd = curve_jumps(curve)
        iso, res = [], []
        for f in self.frequency_hz:
            pts = [p for p in fixed_points_on_curve(curve, 2 * math.pi * f) if p["stable"]]
            iso.append(pts[0]["transmissibility"] if pts else None)
            res.append(pts[-1]["transmissibility"] if len(pts) > 1 else None)
        lo, hi = float(self.frequency_hz[0]), float(self.frequency_hz[-1])
        notes = [self.averaging_note()] if self.averaging_note() else []
        jumps = {}
        for key, w, what in (("up_sweep_jump_hz", wd, "up"), ("down_sweep_jump_hz", wu, "down")):
            f = None if w is None else w / (2 * math.pi)
            if f is not None and not lo <= f <= hi:
                notes.append(f"the {what}-sweep fold at {f:.4g} Hz lies outside the swept {lo:.4g}-{hi:.4g} Hz")
                f = None
            jumps[key] = f
        return {**jumps, "isolation_branch": iso, "resonant_branch": res,
                "note": "; ".join(notes) or None}

    def summary(self) -> dict:
        """The result as a JSON-ready dict (the contract keys first; no NaN: null)."""
        lin = self.linearised_response(self.frequency_hz)
        iso = self.linear_isolator()
        G_iso = iso.response(self.frequency_hz)

        def sweep(s: SteppedSine) -> dict:
            return {"transmissibility": _finite(s.transmissibility), "phase_deg": _finite(s.phase_deg),
                    "phase_unwrapped_deg": _finite(self.unwrapped_phase_deg(s)),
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
            "linearised": None if lin is None else
            {"transmissibility": _finite(np.abs(lin)), "phase_deg": _finite(np.degrees(np.angle(lin)))},
            "linearised_note": self.linearised_note() or None,
            "linear_isolator": {"name": iso.name, **iso.describe(),
                                "transmissibility": _finite(np.abs(G_iso)),
                                "phase_deg": _finite(np.degrees(np.unwrap(np.angle(G_iso)))),
                                **{k: float(v) for k, v in iso.info.items()}},
            "averaging": self.averaging_summary(),
            "protocol": asdict(self.protocol),
            "settle_criterion": self.protocol.criterion(),
            "jump_detection_points": int(self.settled_both().sum()),
            "wall_time_s": self.wall_time,
            "parallel": self.parallel,
        }

    def json_bytes(self) -> bytes:
        return (json.dumps(self.summary(), indent=2, allow_nan=False) + "\n").encode()

    def csv_bytes(self) -> bytes:
        """frf.csv: a row a frequency; a cell without a value (the linearised model left out, a point
        not run) is empty."""
        lin = self.linearised_response(self.frequency_hz)
        G_iso = self.linear_isolator_response(self.frequency_hz)
        iso_deg = np.degrees(np.unwrap(np.angle(G_iso)))
        num = lambda x: repr(float(x)) if math.isfinite(x) else ""  # noqa: E731
        lines = ["frequency_hz,up_transmissibility,up_phase_deg,up_settled,down_transmissibility,"
                 "down_phase_deg,down_settled,linearised_transmissibility,linearised_phase_deg,"
                 "linear_isolator_transmissibility,linear_isolator_phase_deg"]
        for i, f in enumerate(self.frequency_hz):
            lines.append(",".join([num(f), num(self.up.transmissibility[i]),
                                   num(self.up.phase_deg[i]), str(bool(self.up.settled[i])).lower(),
                                   num(self.down.transmissibility[i]), num(self.down.phase_deg[i]),
                                   str(bool(self.down.settled[i])).lower(),
                                   "" if lin is None else num(abs(lin[i])),
                                   "" if lin is None else num(np.degrees(np.angle(lin[i]))),
                                   num(abs(G_iso[i])), num(iso_deg[i])]))
        return ("\n".join(lines) + "\n").encode()

    def markdown(self) -> str:
        """The table ``rockiso frf`` prints."""
        lin = self.linearised_response(self.frequency_hz)
        G_iso = self.linear_isolator_response(self.frequency_hz)
        db = lambda x: 20 * math.log10(x) if x > 0 else math.nan  # noqa: E731
        head = (f"rockiso frf: QzsIsolator model {self.model}, theta amplitude "
                f"{math.degrees(self.amplitude):.4g} deg, {len(self.frequency_hz)} frequencies "
                f"{self.frequency_hz[0]:.4g}..{self.frequency_hz[-1]:.4g} Hz"
                + (f", {self.label}" if self.label else f", {' '.join(self.sets)}" if self.sets else ""))
        lines = [head, "first-harmonic transmissibility |phi_1|/|theta_1| and phase of phi against theta "
                 "(* = not settled within max_periods; left out of the jump detection)",
                 f"{'f [Hz]':>9} {'up [dB]':>9} {'up [deg]':>9} {'down [dB]':>10} {'down [deg]':>10} "
                 f"{'lin. [dB]':>10} {'lin. [deg]':>10} {'lin.iso [dB]':>12}"]
        def cell(sw: SteppedSine, i: int, width: int) -> str:
            if sw.info.get("not_run"):
                return f"{'-':>{width}} {'-':>{width - 1}} "
            return (f"{db(sw.transmissibility[i]):{width}.2f}{' ' if sw.settled[i] else '*'}"
                    f"{sw.phase_deg[i]:{width - 1}.1f} ")

        for i, f in enumerate(self.frequency_hz):
            ref = (f"{'-':>10} {'-':>10}" if lin is None or not np.isfinite(lin[i]) else
                   f"{db(abs(lin[i])):10.2f} {math.degrees(np.angle(lin[i])):10.1f}")
            lines.append(f"{f:9.4g} {cell(self.up, i, 9)}{cell(self.down, i, 10)}{ref} {db(abs(G_iso[i])):12.2f}")
        j = lambda v: "does not jump" if v is None else f"jumps at {v:.4g} Hz"  # noqa: E731
        if self.up.info.get("not_run") or self.down.info.get("not_run"):
            lines.append("one direction only: no jump frequencies (they need both sweeps)")
        else:
            lines.append(f"up sweep {j(self.up_sweep_jump_hz)}; down sweep {j(self.down_sweep_jump_hz)}")
        av = self.averaging_summary()
        if av is not None:
            lines.append(f"averaging (Eq. 18): up sweep {j(av['up_sweep_jump_hz'])}; down sweep "
                         f"{j(av['down_sweep_jump_hz'])}" + (f" ({av['note']})" if av["note"] else ""))
        if self.linearised_note():
            lines.append(self.linearised_note())
        iso = self.linear_isolator()
        lines.append(f"lin.iso: {iso.label} ({iso.matched['stiffness']}; damping {iso.matched['damping']}), "
                     f"matched at the base amplitude")
        runs = [x for x in (self.up, self.down) if not x.info.get("not_run")]
        n_bad = sum(int((~x.settled).sum()) for x in runs)
        n_all = sum(x.settled.size for x in runs)
        lines.append(f"settled at {n_all - n_bad} of {n_all} points: {self.protocol.criterion()}")
        if n_bad:
            lines.append(f"warning: {n_bad} point(s) did not settle within {self.protocol.max_periods} "
                         f"periods (tolerance {self.protocol.tolerance:g})")
        lines.append(f"wall time {self.wall_time:.1f} s ({'two processes' if self.parallel else 'serial'})")
        return "\n".join(lines)

    def plot(self, ax=None):
        """Both sweeps, the linearised Bode and the averaging branches: a matplotlib Figure with
        magnitude and phase, or the magnitude panel drawn into ``ax`` (rockiso.plots.frf_figure)."""
        return frf_figure(self, ax)

    def plot_png(self) -> bytes:
        return png(self.plot())

    def write(self, out_dir) -> dict[str, Path]:
        """frf.json, frf.csv and frf.png in ``out_dir``, written together (atomically)."""
        return atomic_write_files(out_dir, {"frf.json": self.json_bytes(), "frf.csv": self.csv_bytes(),
                                            "frf.png": self.plot_png()})


def _finite(values) -> list:
    """A list of floats with NaN and infinities as None (strict JSON)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]
