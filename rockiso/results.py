"""Results of a scenario run: a structured numpy array in fmpy's conventions, its CSV, a summary and
a plot. Every file is written atomically (a temporary file in the same folder, then ``os.replace``),
and :func:`write_outputs` replaces its three files only after all three were written.

Summary conventions: ``rms`` and ``peak`` (max |x|) are over the whole run; the steady state is the
second half of the run, ``steady_amplitude`` = (max - min)/2 there and ``steady_rms`` the rms about
zero there. For the platform angles (``*.phi``, ``*.phi_measured``) the reduction against the base
angle (the output feeding the isolator's ``theta``) is ``reduction = 1 - A_phi / A_theta`` with the
steady amplitudes, and ``rms_reduction = 1 - rms_phi / rms_theta`` with the steady rms (the fitting
figure for an irregular sea).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import atomic_write_bytes, atomic_write_files
from .quantities import display, is_angle, is_platform_angle

__all__ = ["Results", "write_outputs", "format_summary"]


@dataclass
class Results:
    """A run's trajectories. ``array`` is structured: ``time`` then ``component.variable`` (float64)."""

    array: np.ndarray
    scenario: str = ""
    engine: str = ""
    algorithm: str = ""
    step_size: float = float("nan")
    units: dict[str, str] = field(default_factory=dict)
    reference: str | None = None          # the base angle column, e.g. "wave.theta"
    us_per_step: float | None = None

    @classmethod
    def from_columns(cls, columns: list[str], data: np.ndarray, **kw) -> "Results":
        dtype = np.dtype([(c, np.float64) for c in columns])
        arr = np.ascontiguousarray(data, dtype=np.float64).view(dtype).reshape(-1)
        return cls(arr, **kw)

    @property
    def columns(self) -> list[str]:
        return list(self.array.dtype.names)

    @property
    def time(self) -> np.ndarray:
        return self.array["time"]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.array[name]

    def matrix(self) -> np.ndarray:
        return self.array.view(np.float64).reshape(len(self.array), -1)

    # ----------------------------------------------------------------------------------- CSV
    def csv_bytes(self) -> bytes:
        """fmpy's CSV format: quoted header, ``time`` first, values round-trip exact (%.17g)."""
        import io
        buf = io.StringIO()
        buf.write(",".join(f'"{n}"' for n in self.columns) + "\n")
        np.savetxt(buf, self.matrix(), fmt="%.17g", delimiter=",")
        return buf.getvalue().encode()

    def write_csv(self, path: str | os.PathLike) -> Path:
        return atomic_write_bytes(path, self.csv_bytes())

    # ------------------------------------------------------------------------------- summary
    def steady_mask(self) -> np.ndarray:
        t = self.time
        return t >= t[0] + 0.5 * (t[-1] - t[0])

    def summary(self) -> dict:
        t = self.time
        ss = self.steady_mask()
        outputs = {}
        for name in self.columns[1:]:
            x = self.array[name]
            xs = x[ss]
            outputs[name] = {
                "unit": self.units.get(name, ""),
                "rms": float(np.sqrt(np.mean(x * x))),
                "peak": float(np.max(np.abs(x))),
                "steady_amplitude": float(0.5 * (xs.max() - xs.min())),
                "steady_rms": float(np.sqrt(np.mean(xs * xs))),
            }
        ref = self.reference if self.reference in outputs else None
        if ref:
            a_ref, r_ref = outputs[ref]["steady_amplitude"], outputs[ref]["steady_rms"]
            for name, o in outputs.items():
                if is_platform_angle(name):
                    o["reduction"] = float(1.0 - o["steady_amplitude"] / a_ref) if a_ref > 0 else None
                    o["rms_reduction"] = float(1.0 - o["steady_rms"] / r_ref) if r_ref > 0 else None
        return {
            "scenario": self.scenario,
            "engine": self.engine,
            "algorithm": self.algorithm,
            "start_time": float(t[0]),
            "stop_time": float(t[-1]),
            "step_size": self.step_size,
            "n_steps": len(t) - 1,
            "us_per_step": self.us_per_step,
            "steady_state_from": float(t[ss][0]),
            "reference": ref,
            "outputs": outputs,
        }

    # ---------------------------------------------------------------------------------- plot
    def plot_columns(self) -> list[str]:
        """What the plot shows: the base angle (the reference), then the platform angles."""
        cols = [self.reference] if self.reference in self.columns else []
        cols += [c for c in self.columns[1:] if is_platform_angle(c) and c not in cols]
        return cols or self.columns[1:4]

    def plot(self, ax=None):
        """A matplotlib Figure of the run (time series and spectra; into ``ax`` if given: time series)."""
        from .plots import run_figure

        return run_figure(self, ax)

    def plot_png(self) -> bytes:
        from .plots import png

        return png(self.plot())


def format_summary(summary: dict) -> str:
    """The summary as the few lines ``rockiso run`` prints (angles in degrees)."""
    s = summary
    speed = f", {s['us_per_step']:.0f} us/step" if s.get("us_per_step") else ""
    lines = [f"scenario {s['scenario']}: engine {s['engine']}, {s['algorithm']}, "
             f"t = {s['start_time']:g}..{s['stop_time']:g} s, h = {s['step_size']:g} s "
             f"({s['n_steps']} steps{speed}); steady state from t = {s['steady_state_from']:g} s",
             f"{'output':22s} {'rms':>10s} {'':6s} {'peak':>10s} {'':6s} {'steady amp.':>10s} {'':6s} "
             f"{'reduction':>10s} {'rms red.':>9s}"]

    def fmt(v, unit):
        shown, shown_unit = display(v, unit)
        return f"{shown:10.4f} {shown_unit:6s}" if is_angle(unit) else f"{shown:10.4g} {shown_unit:6s}"

    for name, o in s["outputs"].items():
        red = "" if o.get("reduction") is None else f"{100 * o['reduction']:.1f} %"
        rred = "" if o.get("rms_reduction") is None else f"{100 * o['rms_reduction']:.1f} %"
        lines.append(f"{name:22s} {fmt(o['rms'], o['unit'])} {fmt(o['peak'], o['unit'])} "
                     f"{fmt(o['steady_amplitude'], o['unit'])} {red:>10s} {rred:>9s}".rstrip())
    return "\n".join(lines)


def write_outputs(results: Results, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write results.csv, summary.json and plot.png into ``out_dir``: all three are first written to
    temporary files, and replace the final names only when all three succeeded."""
    payload = {
        "results.csv": results.csv_bytes(),
        "summary.json": (json.dumps(results.summary(), indent=2) + "\n").encode(),
        "plot.png": results.plot_png(),
    }
    return atomic_write_files(out_dir, payload)
