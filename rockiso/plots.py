"""Every figure rockiso draws, computed elsewhere and drawn here (matplotlib's object API: no pyplot
state, so figures can be made from threads and never need closing).

Each ``*_figure`` function returns a :class:`matplotlib.figure.Figure`; one that takes ``ax`` draws
its main panel into that Axes instead (and returns its figure), so users can compose figures.
:func:`png` turns a figure into PNG bytes for the result files.
"""
from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from .quantities import display_scale, is_angle

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["png", "run_figure", "sweep_figure", "statics_figure", "frequency_response_figure",
           "damping_figure", "experiments_figure"]


def _figure(**kw) -> "Figure":
    from matplotlib.figure import Figure

    return Figure(**kw)


def png(fig: "Figure", dpi: int = 100) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


# ------------------------------------------------------------------------------------------ a run

def _plot_time_series(ax: "Axes", results, cols: list[str]) -> None:
    t = results.time
    for c in cols:
        scale, _ = display_scale(results.units.get(c))
        ax.plot(t, results[c] * scale if scale != 1.0 else results[c], lw=0.8, label=c)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle [deg]" if all(is_angle(results.units.get(c)) for c in cols) else "value")
    ax.set_title(f"{results.scenario}: {results.engine}, {results.algorithm}, h = {results.step_size:g} s")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")


def _plot_spectrum(ax: "Axes", results, cols: list[str]) -> None:
    t = results.time
    ss = results.steady_mask()
    n = int(ss.sum())
    if n < 8:  # no spectrum (and no matplotlib warning about an empty legend)
        ax.text(0.5, 0.5, f"run too short for a spectrum ({n} steady-state samples)",
                ha="center", va="center", transform=ax.transAxes)
    else:
        dt = float(np.mean(np.diff(t[ss])))
        w = np.hanning(n)
        f = np.fft.rfftfreq(n, dt)
        top = 0.0
        for c in cols:
            x = results[c][ss]
            amp = 2.0 * np.abs(np.fft.rfft((x - x.mean()) * w)) / w.sum()
            a = (amp * display_scale(results.units.get(c))[0])[1:]
            top = max(top, float(a.max()))
            ax.semilogy(f[1:], a, lw=0.8, label=c)
        ax.set_xlim(0, min(f[-1], 2.0))
        if top > 0:
            ax.set_ylim(top * 1e-8, top * 3)  # eight decades: rounding-level tails hide nothing
        ax.legend(loc="upper right", fontsize="small")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude [deg] (steady state, Hann)")
    ax.grid(True, which="both", alpha=0.3)


def run_figure(results, ax: "Axes | None" = None) -> "Figure":
    """A run: the base and platform angles against time, and their steady-state spectra (a second
    panel, only when ``ax`` is None)."""
    cols = results.plot_columns()
    if ax is not None:
        _plot_time_series(ax, results, cols)
        return ax.figure
    fig = _figure(figsize=(10, 7), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1)
    _plot_time_series(ax1, results, cols)
    _plot_spectrum(ax2, results, cols)
    return fig


# ---------------------------------------------------------------------------------------- a sweep

def sweep_figure(sweep, metric: str, ax: "Axes | None" = None) -> "Figure":
    """A sweep's metric against its first axis, one line per combination of the other axes."""
    if ax is None:
        fig = _figure(figsize=(8, 5), layout="constrained")
        ax = fig.subplots()
    x_axis, others = sweep.axes[0], sweep.axes[1:]
    groups: dict[tuple, list[dict]] = {}
    for r in sweep.rows:
        groups.setdefault(tuple(r[a.name] for a in others), []).append(r)
    if "reduction" in metric:
        scale, unit = 100.0, "%"
    else:
        scale, unit = display_scale(sweep.metric_unit(metric))
    for key, rows in groups.items():
        rows = [r for r in rows if metric in r]
        x = np.array([float(r[x_axis.name]) for r in rows])
        y = np.array([r[metric] for r in rows]) * scale
        order = np.argsort(x)
        label = ", ".join(f"{a.name} = {v}" for a, v in zip(others, key)) or None
        ax.plot(x[order], y[order], "o-", label=label)
    ax.set_xlabel(x_axis.name)
    ax.set_ylabel(f"{metric} [{unit}]" if unit else metric)
    ax.set_title(f"sweep of {sweep.scenario} ({len(sweep.rows)} cases, {sweep.executor})")
    ax.grid(True, alpha=0.4)
    if others:
        ax.legend(fontsize=8)
    return ax.figure


# ------------------------------------------------------------------------------ the paper's figures

def statics_figure(phi: np.ndarray, curves: dict[str, dict[str, np.ndarray]]) -> "Figure":
    """Fig. 3: torque and stiffness against the platform angle, one curve per load height."""
    fig = _figure(figsize=(11, 4.5), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    for label, c in curves.items():
        a1.plot(np.degrees(phi), c["torque"], label=label)
        a2.plot(np.degrees(phi), c["stiffness"], label=label)
    a1.set(xlabel="platform angle phi [deg]", ylabel="torque M_t [N m]", title="Fig. 3a: torque")
    a2.set(xlabel="platform angle phi [deg]", ylabel="stiffness K_t [N m/rad]",
           title="Fig. 3b: stiffness (h > h_c: positive)")
    for a in (a1, a2):
        a.grid(True, alpha=0.4)
    a2.legend(fontsize=8)
    return fig


def frequency_response_figure(W: np.ndarray, responses: dict, linear: np.ndarray, zeta: float) -> "Figure":
    """Figs. 5-8: the averaged transmissibility (isolation and resonant branches, jumps dotted)
    against the linear isolator. ``responses``: Theta -> qzs_frequency.FrequencyResponse."""
    fig = _figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    for Theta, fr in responses.items():
        line, = ax.plot(W, 20 * np.log10(fr.T_low), label=f"QZS, Theta = {Theta} (isolation branch)")
        if fr.multivalued.any():
            m = fr.multivalued
            ax.plot(W[m], 20 * np.log10(fr.T_high[m]), "--", color=line.get_color(),
                    label=f"QZS, Theta = {Theta} (resonant branch)")
        for w in (fr.up_jump, fr.down_jump):
            if w is not None:
                ax.axvline(w, color=line.get_color(), lw=0.8, ls=":")
    ax.plot(W, 20 * np.log10(linear), "k-", lw=1, label="linear isolator")
    ax.axhline(0, color="grey", lw=0.6)
    ax.set(xlabel="Omega = omega/omega0", ylabel="transmissibility |phi|/Theta [dB]",
           title=f"Eq. (18) by averaging, zeta = {zeta} (corrected Eq. 26)", ylim=(-40, 30))
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8)
    return fig


def damping_figure(zetas: np.ndarray, curves: dict[float, np.ndarray], linear: np.ndarray) -> "Figure":
    """Fig. 7: T_R at Omega = sqrt 2 against zeta on the isolation branch, per Theta."""
    fig = _figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.subplots()
    for Theta, T in curves.items():
        ax.plot(zetas, 20 * np.log10(T), label=f"QZS, Theta = {Theta}")
    ax.plot(zetas, 20 * np.log10(linear), "k-", lw=1, label="linear isolator")
    ax.set(xlabel="damping ratio zeta", ylabel="T_R at Omega = sqrt 2 [dB]",
           title="Fig. 7: transmissibility against damping (isolation branch)")
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8)
    return fig


def experiments_figure(cases: list[str], series: dict[str, list[float]], k_sweep: dict[float, float]) -> "Figure":
    """The four experiments (paper against the reconstructed models, bars) and the Fig. 12 k sweep."""
    fig = _figure(figsize=(12, 4.8), layout="constrained")
    a1, a2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2, 1]})
    x = np.arange(len(cases))
    w = 0.8 / len(series)
    for i, (name, vals) in enumerate(series.items()):
        a1.bar(x + (i - len(series) / 2 + 0.5) * w, vals, w, label=name)
    a1.set_xticks(x, cases, fontsize=8)
    a1.set(ylabel="platform amplitude |phi| [deg]", yscale="log",
           title="the four experiments: paper vs reconstructed models")
    a1.legend(fontsize=7)
    a1.grid(True, axis="y", alpha=0.4)
    a2.plot(list(k_sweep), list(k_sweep.values()), "o-", label="C2: full mechanism")
    a2.set(xlabel="spring stiffness k [N/m]", ylabel="|phi| [deg]",
           title="Fig. 12: T = 12 s, 8 deg, k sweep")
    a2.grid(True, alpha=0.4)
    a2.legend(fontsize=8)
    return fig
