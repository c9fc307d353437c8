"""Every figure rockiso draws, computed elsewhere and drawn here (matplotlib's object API: no pyplot
state, so figures can be made from threads and never need closing).

Each ``*_figure`` function returns a :class:`matplotlib.figure.Figure`; one that takes ``ax`` draws
its main panel into that Axes instead (and returns its figure), so users can compose figures.
:func:`png` turns a figure into PNG bytes for the result files.
"""
from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING
import textwrap

import numpy as np

from .quantities import display_scale, is_angle, show_fitted
from .scenario.values import value_as_number

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["png", "run_figure", "sweep_figure", "statics_figure", "frequency_response_figure",
           "damping_figure", "experiments_figure", "frf_figure", "linear_time_figure",
           "linear_transfer_figure", "calibration_figure", "assess_figure", "design_figure",
           "operability_figure", "operability_mark", "OPERABILITY_MARKS"]


def _figure(**kw) -> "Figure":
    # matplotlib (about 0.3 s) only when a figure is drawn: importing rockiso, its results or a
    # command's module does not pay for it
    from matplotlib.figure import Figure

    return Figure(**kw)


def png(fig: "Figure", dpi: int = 100) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


# ------------------------------------------------------------------------------------------ a run

def _plot_time_series(ax: "Axes", results, data) -> None:
    for c in data.columns:
        scale, _ = display_scale(results.units.get(c))
        y = data.series[c]
        ax.plot(data.t, y * scale if scale != 1.0 else y, lw=0.8, label=c)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle [deg]" if all(is_angle(results.units.get(c)) for c in data.columns) else "value")
    envelope = " (min/max envelope)" if data.envelope else ""
    ax.set_title(f"{results.scenario}: {results.engine}, {results.algorithm}, h = {results.step_size:g} s"
                 f"{envelope}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")


def _plot_spectrum(ax: "Axes", results, data) -> None:
    if data.f is None:  # no spectrum (and no matplotlib warning about an empty legend)
        ax.text(0.5, 0.5, f"run too short for a spectrum ({data.n_steady} steady-state samples)",
                ha="center", va="center", transform=ax.transAxes)
    else:
        top = 0.0
        for c in data.columns:
            a = data.spectra[c] * display_scale(results.units.get(c))[0]
            top = max(top, float(a.max()))
            ax.semilogy(data.f, a, lw=0.8, label=c)
        ax.set_xlim(0, min(data.f[-1], 2.0))
        if top > 0:
            ax.set_ylim(top * 1e-8, top * 3)  # eight decades: rounding-level tails hide nothing
        ax.legend(loc="upper right", fontsize="small")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude [deg] (steady state, Hann)")
    if data.segments > 1 and data.f is not None:
        seconds = 1.0 / float(data.f[0])  # one segment's duration
        ax.set_title(f"Welch average of {data.segments} segments of {seconds:.0f} s", fontsize="medium")
    ax.grid(True, which="both", alpha=0.3)


def run_figure(results, ax: "Axes | None" = None) -> "Figure":
    """A run: the base and platform angles against time, and their steady-state spectra (a second
    panel, only when ``ax`` is None)."""
    data = results.plot_data()
    if ax is not None:
        _plot_time_series(ax, results, data)
        return ax.figure
    fig = _figure(figsize=(10, 7), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1)
    _plot_time_series(ax1, results, data)
    _plot_spectrum(ax2, results, data)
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
        x = np.array([value_as_number(r[x_axis.name]) for r in rows])  # true/false as 1/0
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


# ---------------------------------------------------------------------- a co-simulated frequency response

def _sets_caption(sets) -> str:
    """The --set values for a plot title: short numbers, wrapped."""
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


def _frf_magnitude(ax: "Axes", frf, fd: np.ndarray, lin, iso, curve) -> None:
    f = frf.frequency_hz
    if lin is not None:
        g = np.abs(lin)
        ax.plot(fd, 20 * np.log10(np.where(g > 0, g, np.nan)), color="k", lw=1.0,
                label="linearised model (python-control Bode)")
    ref = frf.linear_isolator()
    ax.plot(fd, 20 * np.log10(np.abs(iso)), color="C2", lw=1.3, ls="--",
            label=f"linear isolator: {ref.label}, matched at the base amplitude")
    if curve is not None:
        W = curve.Omega / (2 * math.pi)
        note = frf.averaging_note()
        for col in range(2):
            for stable, ls in ((True, "-"), (False, "--")):
                m = curve.stable[:, col] if stable else ~curve.stable[:, col] & np.isfinite(W[:, col])
                lbl = (f"averaging, {'stable' if stable else 'unstable'}"
                       + (f" ({note})" if note else "")) if col == 0 else None
                ax.plot(np.where(m, W[:, col], np.nan), 20 * np.log10(curve.transmissibility[:, col]),
                        ls, color="0.55", lw=1.6, label=lbl, zorder=1)
    for s, name, mk, col in ((frf.up, "up sweep", "^", "C0"), (frf.down, "down sweep", "v", "C3")):
        if s.info.get("not_run"):
            continue
        T = 20 * np.log10(np.maximum(s.transmissibility, 1e-300))
        ax.plot(f, T, "-", color=col, lw=0.8, alpha=0.6)
        ax.plot(f[s.settled], T[s.settled], mk, color=col, ms=6, label=f"co-simulation, {name}")
        if (~s.settled).any():
            ax.plot(f[~s.settled], T[~s.settled], mk, mfc="none", color=col, ms=8,
                    label=f"{name}: not settled (no part in the jumps)")
    for v, name, col, y in ((frf.up_sweep_jump_hz, "up-sweep jump", "C0", 0.10),
                            (frf.down_sweep_jump_hz, "down-sweep jump", "C3", 0.02)):
        if v is not None:
            ax.axvline(v, color=col, ls=":", lw=1.2)
            ax.annotate(f"{name} {v:.4g} Hz", (v, y), xycoords=("data", "axes fraction"), color=col,
                        fontsize=8, ha="center", va="bottom", bbox=dict(fc="white", ec="none", alpha=0.8))
    T_all = np.concatenate([frf.up.transmissibility, frf.down.transmissibility, np.abs(iso)])
    T_all = T_all[np.isfinite(T_all) & (T_all > 0)]
    if T_all.size:
        lo, hi = 20 * np.log10(T_all.min()), 20 * np.log10(T_all.max())
        ax.set_ylim(min(lo - 10, -20), max(hi + 10, 10))
    ax.set_xscale("log")
    ax.set_xlim(f[0] / 1.08, f[-1] * 1.08)
    ax.set_ylabel("transmissibility |phi_1|/|theta_1| [dB]")
    note = frf.linearised_note()
    ax.set_title(f"QzsIsolator ({frf.model} model), stepped sine, theta amplitude "
                 f"{math.degrees(frf.amplitude):.4g} deg"
                 + (f"\n{frf.label}" if frf.label else _sets_caption(frf.sets))
                 + (f"\n{note}" if note else ""), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def _frf_phase(ax: "Axes", frf, fd: np.ndarray, lin, iso, curve) -> None:
    f = frf.frequency_hz
    # every phase drawn continuous: the linear isolator's unwrapped along frequency, each sweep
    # unwrapped along its points (FrfResult.unwrapped_phase_deg), the others within 180 deg of the
    # linear isolator at the same frequency (the JSON keeps (-180, 180] beside the unwrapped phases)
    ref_deg = np.degrees(np.unwrap(np.angle(iso)))

    def near_ref(x, deg):
        ref = np.interp(np.log(np.clip(x, fd[0], fd[-1])), np.log(fd), ref_deg)
        return ref + (np.asarray(deg) - ref + 180.0) % 360.0 - 180.0

    ax.plot(fd, ref_deg, color="C2", lw=1.3, ls="--")
    phases = [ref_deg]
    if lin is not None:
        ok = np.isfinite(lin)
        ph = near_ref(fd[ok], np.degrees(np.unwrap(np.angle(lin[ok]))))
        ax.plot(fd[ok], ph, color="k", lw=1.0)
        phases.append(ph)
    if curve is not None:
        W = curve.Omega / (2 * math.pi)
        for col in range(2):
            for stable, ls in ((True, "-"), (False, "--")):
                m = curve.stable[:, col] if stable else ~curve.stable[:, col] & np.isfinite(W[:, col])
                x = np.where(m, W[:, col], np.nan)
                ax.plot(x, near_ref(np.nan_to_num(x, nan=fd[0]), np.degrees(curve.phase[:, col]))
                        + np.where(np.isfinite(x), 0.0, np.nan), ls, color="0.55", lw=1.6, zorder=1)
    for s, mk, col in ((frf.up, "^", "C0"), (frf.down, "v", "C3")):
        if s.info.get("not_run"):
            continue
        ph = frf.unwrapped_phase_deg(s)
        ax.plot(f, ph, mk + "-", color=col, ms=5, lw=0.8)
        phases.append(ph)
    for v, col in ((frf.up_sweep_jump_hz, "C0"), (frf.down_sweep_jump_hz, "C3")):
        if v is not None:
            ax.axvline(v, color=col, ls=":", lw=1.2)
    ph = np.concatenate(phases)
    ph = ph[np.isfinite(ph)]
    lo, hi = np.floor(ph.min() / 45.0) * 45.0, np.ceil(ph.max() / 45.0) * 45.0
    if lo == hi:
        lo, hi = lo - 45.0, hi + 45.0
    span = hi - lo
    ax.set_ylim(lo - 5, hi + 5)
    ax.set_yticks(np.arange(lo, hi + 1, 15.0 if span <= 90 else 30.0 if span <= 180 else
                            45.0 if span <= 360 else 90.0))
    ax.set_ylabel("phase of phi against theta [deg]")
    ax.set_xlabel("frequency [Hz]")
    ax.grid(True, which="both", alpha=0.3)


def frf_figure(frf, ax: "Axes | None" = None) -> "Figure":
    """A co-simulated frequency response (rockiso.analysis.frf.FrfResult): both sweeps, the linear
    isolator and the python-control Bode of the linearised model (where it is not zero) and, for the
    reduced model, the averaging branches (stable solid, unstable dashed); magnitude [dB] over phase
    [deg] (unwrapped), or only the magnitude into ``ax``."""
    f = frf.frequency_hz
    fd = np.geomspace(f[0] / 1.08, f[-1] * 1.08, 400)
    lin = frf.linearised_response(fd)
    iso = frf.linear_isolator_response(fd)
    curve = frf.averaging()
    if ax is not None:
        _frf_magnitude(ax, frf, fd, lin, iso, curve)
        return ax.figure
    fig = _figure(figsize=(10, 8), layout="constrained")
    a1, a2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    _frf_magnitude(a1, frf, fd, lin, iso, curve)
    _frf_phase(a2, frf, fd, lin, iso, curve)
    return fig


# ------------------------------------------------------------------- a run against linear models

def linear_time_figure(cmp) -> "Figure":
    """rockiso linear's time series: theta, the co-simulated phi and each linear model's phi (labelled
    with what it is), the whole run and its last fifth."""
    fig = _figure(figsize=(11, 7.5), layout="constrained")
    a1, a2 = fig.subplots(2, 1)
    t = cmp.t
    zoom = t >= t[0] + 0.8 * (t[-1] - t[0])
    for ax, m in ((a1, slice(None)), (a2, zoom)):
        ax.plot(t[m], np.degrees(cmp.theta[m]), color="0.6", lw=0.8, label=f"theta ({cmp.theta_name})")
        ax.plot(t[m], np.degrees(cmp.phi[m]), color="k", lw=1.4, label=f"phi, co-simulation ({cmp.phi_name})")
        for i, (name, y) in enumerate(cmp.outputs.items()):
            ref = cmp.references[name]
            ax.plot(t[m], np.degrees(y[m]), lw=0.9, ls=("--", "-.", ":", (0, (5, 1, 1, 1)))[i % 4], color=f"C{i}",
                    label=f"phi, {name}: {ref.label or name}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("angle [deg]")
        ax.grid(True, alpha=0.3)
    a1.set_title(f"{cmp.scenario}: co-simulated phi against the linear references (forced_response "
                 f"of the recorded theta)", fontsize=10)
    a2.set_title("last fifth of the run", fontsize=9)
    a1.legend(fontsize=8, loc="upper right", ncol=2, framealpha=0.9)
    return fig


def _near(ref_deg: np.ndarray, deg) -> np.ndarray:
    """Phases [deg] moved by whole turns to within 180 deg of ``ref_deg`` (drawn continuous)."""
    deg = np.asarray(deg, dtype=float)
    return ref_deg + (deg - ref_deg + 180.0) % 360.0 - 180.0


def linear_transfer_figure(cmp) -> "Figure":
    """rockiso linear's transfer: magnitude and phase of the co-simulation's estimate (Welch bins that
    count, the others grey; or a tone's one point) against each reference's Bode, and the coherence
    with its threshold below."""
    tol = cmp.verdict_tolerance
    e = cmp.estimate
    f, H, coh, valid = e.f, e.H, e.coherence, e.valid
    fig = _figure(figsize=(10, 9.5), layout="constrained")
    a1, a2, a3 = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.2]})
    pos = f > 0
    excited = cmp.excited_band()
    if excited:
        lo, hi = excited[0][0] / 3, excited[-1][1] * 3
    else:
        lo, hi = f[pos][0], f[pos][-1]
    fd = np.geomspace(max(lo, f[pos][0]), min(hi, f[-1]), 400)
    bode = {name: ref.response(fd) for name, ref in cmp.references.items()}
    ref_name = next(iter(bode))
    ref_deg = np.degrees(np.unwrap(np.angle(bode[ref_name])))
    near = lambda x, deg: _near(np.interp(np.log(x), np.log(fd), ref_deg), deg)  # noqa: E731
    styles = ("--", "-.", ":", (0, (5, 1, 1, 1)))
    for i, (name, G) in enumerate(bode.items()):
        g = np.abs(G)
        label = f"Bode: {name} ({cmp.references[name].label or name})"
        a1.loglog(fd, np.where(g > 0, g, np.nan), lw=1.2, color=f"C{i}", ls=styles[i % 4], label=label)
        a2.semilogx(fd, _near(ref_deg, np.degrees(np.unwrap(np.angle(G)))), lw=1.2, color=f"C{i}",
                    ls=styles[i % 4])
    vals = [np.abs(G) for G in bode.values()]
    if cmp.tone is not None:
        tn = cmp.tone
        ft = np.array([tn.frequency_hz])
        a1.loglog(ft, [abs(tn.cosim)], "o", color="k", ms=7, label=f"co-simulation at the tone {tn.frequency_hz:.4g} Hz")
        a1.errorbar(ft, [abs(tn.cosim)], yerr=[[tol * abs(tn.cosim)], [tol * abs(tn.cosim)]], color="k",
                    capsize=4, lw=0.8, label=f"+-{100 * tol:.0f} %")
        a2.semilogx(ft, near(ft, [math.degrees(np.angle(tn.cosim))]), "o", color="k", ms=7)
        for i, (name, Hm) in enumerate(tn.models.items()):
            a1.loglog(ft, [abs(Hm)], "x", color=f"C{i}", ms=8,
                      label="each reference's forced response at the tone" if i == 0 else None)
        vals.append(np.array([abs(tn.cosim)]))
    else:
        Hm = np.abs(H)
        a1.loglog(f[pos & ~valid], Hm[pos & ~valid], ".", color="0.75", ms=3,
                  label="|Phi|/|Theta|: bins that do not count")
        a1.loglog(f[valid], Hm[valid], "o", color="k", ms=4, label="|Phi|/|Theta| (Welch H1), co-simulation")
        if valid.any():
            a1.fill_between(f[valid], Hm[valid] * (1 - tol), Hm[valid] * (1 + tol), color="0.85", step="mid",
                            label=f"+-{100 * tol:.0f} %")
            a2.semilogx(f[valid], near(f[valid], np.degrees(np.angle(H[valid]))), "o", color="k", ms=4)
            vals.append(Hm[valid])
    vals = np.concatenate(vals)
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if vals.size:
        a1.set_ylim(max(vals.min() / 2, 1e-4 * vals.max()), vals.max() * 2)
    a1.set_xlim(fd[0], fd[-1])
    a1.set_ylabel("|phi/theta|")
    a1.set_title(f"{cmp.scenario}: transfer of the co-simulation against the linear references' Bode"
                 + (" (a tone: compared at its one frequency)" if cmp.tone is not None else ""), fontsize=10)
    a1.grid(True, which="both", alpha=0.3)
    a1.legend(fontsize=7.5)
    a2.set_ylabel("phase of phi against theta [deg]")
    a2.grid(True, which="both", alpha=0.3)
    s = e.settings
    a3.semilogx(f[pos], coh[pos], color="k", lw=0.8, label=f"coherence ({e.averages} Welch averages)"
                + (": not used for a tone" if cmp.tone is not None else ""))
    a3.axhline(s.coherence_threshold, color="C3", ls=":", lw=1.0,
               label=f"threshold {s.coherence_threshold:g}")
    a3.axvline(s.lowest_bin * e.resolution_hz, color="0.5", ls="--", lw=0.8,
               label=f"lowest bin used ({s.lowest_bin * e.resolution_hz:.3g} Hz)")
    a3.set_ylim(0, 1.05)
    a3.set_ylabel("coherence")
    a3.set_xlabel("frequency [Hz]")
    a3.grid(True, which="both", alpha=0.3)
    a3.legend(fontsize=7.5, loc="lower left")
    return fig


# ------------------------------------------------------------------------------------ calibration

def calibration_figure(fits: dict) -> "Figure":
    """rockiso calibrate: per fit, the paper's amplitudes, the model at the start values and the
    fitted model at the four experiments (a fit with a parameter at a bound in red)."""
    fig = _figure(figsize=(6 * len(fits), 4.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(fits)))
    for ax, (name, fit) in zip(axes, fits.items()):
        cases = list(fit.targets)
        x = np.arange(len(cases))
        w = 0.27
        ax.bar(x - w, list(fit.targets.values()), w, label=f"paper, {name}", color="k")
        ax.bar(x, fit.model_start, w, label="model at the start values", color="0.78")
        ax.bar(x + w, fit.model, w, label="model, fitted", color="C0" if fit.physical else "C3")
        ax.set_xticks(x, [f"T = {c[0]:g} s\n{c[1]:g} deg" for c in cases], fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("platform amplitude |phi| [deg]")
        fitted = ", ".join(show_fitted(n, fit.values[n]) for n in fit.names)
        flag = "" if fit.physical else "\nNOT PHYSICAL: " + ", ".join(fit.at_bound) + " at a bound"
        ax.set_title(f"fit to the {name}: {fitted}\nrms log error {fit.rms_log_error:.3f}{flag}", fontsize=9)
        ax.grid(True, axis="y", which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return fig


# ------------------------------------------------------------------------ assess and design
def assess_figure(a):
    """assess.png: the reduction over time for each seed (left), phi's and theta's spectra (right,
    the median over the seeds, with the sea's band's lower edge)."""
    fig = _figure(figsize=(12, 4.8))
    ax1, ax2 = fig.subplots(1, 2)
    ok = [(s, r) for s, r in zip(a.seeds, a.rows) if not r.get("error")]
    t = a.duration * np.arange(1, a.curve_points + 1) / a.curve_points / 60.0
    for seed, r in ok:
        ax1.plot(t, [100 * r[f"curve_{k:02d}"] for k in range(1, a.curve_points + 1)], lw=1, label=f"seed {seed}")
    ax1.axhline(0, color="k", lw=0.5)
    ax1.set_xlabel("run length [min]")
    ax1.set_ylabel("rms reduction over the run's second half [%]")
    ax1.set_title(f"{a.scenario}: {a.phi} reduction against run length")
    if len(ok) <= 12:
        ax1.legend(fontsize=7)
    fc = np.sqrt(a.spectrum_bands[:-1] * a.spectrum_bands[1:])
    nb = len(a.spectrum_bands) - 1
    for key, label in (("theta", "theta (deck)"), ("phi", a.phi)):
        m = np.array([[r.get(f"psd_{key}_{j:02d}", np.nan) for j in range(nb)] for _, r in ok]) if ok else \
            np.full((1, nb), np.nan)
        med = np.full(nb, np.nan)
        cols = np.isfinite(m).any(axis=0)
        med[cols] = np.nanmedian(m[:, cols], axis=0)
        ax2.loglog(fc, med * (180 / np.pi) ** 2, marker="o", ms=3, label=label)
    edges = [r["band_edge_hz"] for _, r in ok if np.isfinite(r.get("band_edge_hz", np.nan))]
    if edges:
        ax2.axvline(float(np.median(edges)), color="gray", ls="--", lw=1, label="sea band's lower edge")
    ax2.set_xlabel("frequency [Hz]")
    ax2.set_ylabel("PSD [deg^2/Hz] (median over seeds)")
    ax2.set_title("spectra of the second half")
    ax2.legend(fontsize=8)
    return fig


def design_figure(d):
    """design.png: the map of the region on the grid (one cell per design point, the grid's values as
    tick labels): colour and text the full-duration worst-seed reduction, outside cells crossed, the
    recommended design outlined. One varied parameter: a row; more: the first two (the others at
    the recommended design's values)."""
    fig = _figure(figsize=(9, 6))
    ax = fig.subplots()
    fmt = lambda a, v: (f"{v * 1e6:+g}" if a.par == "dh" else f"{v * 1e3:.4g}" if a.par == "h" else f"{v:g}")  # noqa: E731
    label = lambda a: f"{a.name} [{'um' if a.par == 'dh' else 'mm' if a.par == 'h' else a.unit}]"  # noqa: E731
    a0 = d.axes[0]
    a1 = d.axes[1] if len(d.axes) >= 2 else None
    fixed = {a.name: d.recommended[a.name] for a in d.axes[2:]} if d.recommended is not None else \
        {a.name: a.values[0] for a in d.axes[2:]}
    n0, n1 = len(a0.values), (len(a1.values) if a1 is not None else 1)
    red = np.full((n1, n0), np.nan)
    ins = np.zeros((n1, n0), dtype=bool)
    for p in d.points:
        if any(p[k] != v for k, v in fixed.items()):
            continue
        i = a0.values.index(p[a0.name])
        j = a1.values.index(p[a1.name]) if a1 is not None else 0
        red[j, i] = 100 * p.get("reduction_min", np.nan)
        ins[j, i] = p["inside"]
    im = ax.imshow(np.clip(red, -100, 100), origin="lower", cmap="viridis", vmin=0, vmax=100, aspect="auto")
    fig.colorbar(im, ax=ax, label="worst-seed rms reduction, full duration [%] (clipped at 0)")
    for j in range(n1):
        for i in range(n0):
            txt = "failed" if not np.isfinite(red[j, i]) else f"{red[j, i]:.0f} %"
            ax.text(i, j, txt, ha="center", va="center", fontsize=8, color="w" if not ins[j, i] else "k")
            if not ins[j, i]:
                ax.plot([i - 0.45, i + 0.45], [j - 0.45, j + 0.45], color="r", lw=1)
                ax.plot([i - 0.45, i + 0.45], [j + 0.45, j - 0.45], color="r", lw=1)
    if d.recommended is not None:
        i = a0.values.index(d.recommended[a0.name])
        j = a1.values.index(d.recommended[a1.name]) if a1 is not None else 0
        ax.add_patch(_rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, edgecolor="red", lw=3))
    ax.set_xticks(range(n0), [fmt(a0, v) for v in a0.values])
    ax.set_xlabel(label(a0))
    if a1 is not None:
        ax.set_yticks(range(n1), [fmt(a1, v) for v in a1.values])
        ax.set_ylabel(label(a1))
    else:
        ax.set_yticks([])
    extra = "; " + ", ".join(f"{k} = {v:g}" for k, v in fixed.items()) if fixed else ""
    ax.set_title(f"{d.scenario}: {len(d.seeds)} seeds x {d.duration:g} s; inside (no cross): both reductions >= "
                 f"{100 * d.threshold:g} % and |psi| <= {d.travel_limit_deg:g} deg for every seed; "
                 f"recommended: red frame{extra}", fontsize=8)
    return fig


def _rectangle(*args, **kw):
    from matplotlib.patches import Rectangle  # only when a figure is drawn (see the Figure import above)

    return Rectangle(*args, **kw)


# ------------------------------------------------------------------------------ operability

#: how operability.png marks a cell: (text, colour) per verdict
OPERABILITY_MARKS = {"both": ("I+R", "#1a9641"), "isolated": ("I", "#2b83ba"), "rigid": ("R", "#fdae61"),
                     "neither": ("x", "#d7191c"), "failed": ("?", "#7b3294"), "beyond_rao": ("L", "#7b3294"),
                     "beyond_mechanism": ("M", "#7b3294")}


def operability_mark(cell) -> str:
    """The key of :data:`OPERABILITY_MARKS` for one cell of an operability study."""
    if cell.status in ("failed", "beyond_rao"):
        return cell.status
    if cell.isolated and cell.rigid:
        return "both"
    if cell.isolated:
        return "isolated"
    if cell.rigid:
        return "rigid"
    return "beyond_mechanism" if cell.status == "beyond_mechanism" else "neither"


def operability_figure(op):
    """operability.png: the scatter diagram as a heatmap of occurrence (log scale), one panel per heading,
    each cell that occurs marked: operable with the isolator and rigidly mounted (I+R), with the isolator
    only (I), rigidly mounted only (R), neither (x), not simulated (?), beyond the RAO's linear range
    (L), the mechanism folded (M)."""
    sd = op.scatter
    n = len(op.headings)
    fig = _figure(figsize=(min(6 + 5 * n, 24), 6.5))
    axes = fig.subplots(1, n, squeeze=False)[0]
    occ = np.where(sd.occurrences > 0, sd.occurrences, np.nan)
    shares = op.shares()
    for ax, h in zip(axes, op.headings):
        logs = np.log10(occ)
        im = ax.imshow(logs, origin="lower", cmap="Greys", aspect="auto", alpha=0.55,
                       vmin=np.nanmin(logs) - 0.5, vmax=np.nanmax(logs))
        for c in (c for c in op.cells if c.heading == h):
            text, colour = OPERABILITY_MARKS[operability_mark(c)]
            ax.text(c.cell.col, c.cell.row + 0.12, text, ha="center", va="center", fontsize=9, color=colour,
                    fontweight="bold")
            ax.text(c.cell.col, c.cell.row - 0.25, f"{100 * c.cell.probability:.2g}%", ha="center", va="center",
                    fontsize=5.5, color="0.25")
        ax.set_xticks(range(len(sd.periods)), [f"{p:g}" for p in sd.periods], fontsize=7)
        ax.set_yticks(range(len(sd.hs)), [f"{v:g}" for v in sd.hs], fontsize=7)
        ax.set_xlabel(f"{sd.kind} [s]")
        ax.set_ylabel("Hs [m]")
        s = shares[str(h)]
        where = "" if h is None else f"heading {h:g} deg: "
        ax.set_title(f"{where}operable {100 * s['isolated']:.1f} % isolated, {100 * s['rigid']:.1f} % rigid",
                     fontsize=9)
        ax.grid(False)
    fig.colorbar(im, ax=list(axes), label="log10 occurrences", shrink=0.8)
    legend = "; ".join(f"{t}: {k.replace('_', ' ')}" for k, (t, _) in OPERABILITY_MARKS.items())
    fig.suptitle(f"{op.scenario} over {sd.name} ({len(op.seeds)} seeds a cell). {legend}", fontsize=8)
    return fig
