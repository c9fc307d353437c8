"""The short-term statistics of deck and payload in an assessment (and per scatter-diagram cell in an
operability study): for the deck angle theta, the platform angle phi, the relative angle psi and
the platform's angular acceleration phi_ddot, the rms, the significant amplitude, the
zero-up-crossing period and the most probable maximum over the sea state's duration
(:mod:`rockiso.models.short_term`); and the same payload rigidly mounted (phi = theta, so its
acceleration is the deck's theta_ddot), in those terms.

They are taken over the run's second half (the window of the assessment's reductions: the start
ramp and the isolator's start transient are over), streamed as the rows go by
(:class:`ShortTermFigures`), and kept per run as plain counts and sums (finite always, so that a
resumed sweep.csv row is complete); :func:`stats_of_row` turns a row back into
:class:`~rockiso.models.short_term.ShortTermStats` and :func:`summary` pools the seeds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..models.ensemble_stats import percentiles
from ..models.short_term import ShortTerm, ShortTermStats, pooled

__all__ = ["SIGNALS", "ShortTermFigures", "short_term_columns", "stats_of_row", "summary",
           "markdown_lines", "csv_columns", "signal_columns",
           "stop_column", "csv_values", "PREFIX", "METHOD"]

#: what is measured: the deck, the payload on the isolator, the relative angle, the payload's
#: acceleration on the isolator and rigidly mounted (the deck's)
SIGNALS = ("theta", "phi", "psi", "phi_ddot", "theta_ddot")
ANGLES = ("theta", "phi", "psi")
#: the per-run figures kept in a row, per signal (column st_<signal>_<figure>)
RAW = ("mean", "rms", "up", "max", "sigc", "cycles")
PREFIX = "st_"
METHOD = ("over the second half of each run: rms about zero; sigma about the mean; significant "
          "amplitude 2 sigma (half of Hs = 4 sqrt(m0); significant_counted: the mean of the highest "
          "third of the zero-up-crossing cycles' half-heights); T_z the window over its zero-up-crossings "
          "(Rice's 2 pi sqrt(m0/m2)); mpm sigma sqrt(2 ln N), N = duration / T_z (the most probable largest "
          "amplitude of a Gaussian process over the sea state's duration; of |x| it is about 4 % higher); "
          "pooled: the seeds' mean squares averaged and T_z from their total crossings; rigid: the payload "
          "rigidly mounted on the deck, phi = theta and phi_ddot = theta_ddot")


def short_term_columns() -> list[str]:
    """The row columns :meth:`ShortTermFigures.figures` writes, in order."""
    return [f"{PREFIX}window"] + [f"{PREFIX}{s}_{f}" for s in SIGNALS for f in RAW] + [f"{PREFIX}stop_time"]


class _SecondDifference:
    """d2x/dt2 of a sampled signal by central differences, carried across chunks (one sample late):
    the acceleration of a column the run lacks."""

    def __init__(self) -> None:
        self.t = np.array([])
        self.x = np.array([])

    def __call__(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.concatenate((self.t, t))
        x = np.concatenate((self.x, x))
        self.t, self.x = t[-2:], x[-2:]
        if len(t) < 3:
            return np.array([]), np.array([])
        h0, h1 = np.diff(t)[:-1], np.diff(t)[1:]
        d0, d1 = np.diff(x)[:-1] / h0, np.diff(x)[1:] / h1
        return t[1:-1], (d1 - d0) / (0.5 * (h0 + h1))


class ShortTermFigures:
    """The short-term figures of one run streamed by (``begin(columns)``, ``write(rows)``, then
    ``figures()``: the row's ``st_*`` columns). ``columns`` maps each of :data:`SIGNALS` to its
    results column, or None: then it is the second time derivative of ``derive_from[signal]``."""

    def __init__(self, t0: float, t_end: float, columns: dict, derive_from: dict | None = None,
                 stop_time: str | None = None):
        self.t0, self.t_end = float(t0), float(t_end)
        self.start = self.t0 + 0.5 * (self.t_end - self.t0)
        self.columns = dict(columns)
        self.derive_from = dict(derive_from or {})
        self.acc = {s: ShortTerm() for s in SIGNALS}
        self.diff = {s: _SecondDifference() for s in SIGNALS if self.columns.get(s) is None}
        self.index: dict = {}
        self.stop_column = stop_time  # the isolator's time at its end stops (s, cumulative), if it has one
        self.stop_index: int | None = None
        self.stop_time = 0.0

    def begin(self, columns: list[str]) -> None:
        for s in SIGNALS:
            name = self.columns.get(s) or self.derive_from[s]
            self.index[s] = columns.index(name)
        if self.stop_column is not None:
            self.stop_index = columns.index(self.stop_column)

    def write(self, rows: np.ndarray) -> None:
        t = rows[:, 0]
        if self.stop_index is not None and len(rows):
            self.stop_time = max(self.stop_time, float(np.max(rows[:, self.stop_index])))
        steady = t >= self.start - 1e-9
        for s in SIGNALS:
            x = rows[:, self.index[s]]
            if s in self.diff:
                td, xd = self.diff[s](t, x)
                keep = td >= self.start - 1e-9
                self.acc[s].update(td[keep], xd[keep])
            elif steady.any():
                self.acc[s].update(t[steady], x[steady])

    def end(self) -> None:
        pass

    def figures(self) -> dict[str, float]:
        row = {f"{PREFIX}window": 0.0}
        for s in SIGNALS:
            a = self.acc[s]
            r = a.result()
            row[f"{PREFIX}window"] = max(row[f"{PREFIX}window"], r.window)
            cycles = a.cycles
            row.update({f"{PREFIX}{s}_mean": _finite(r.mean), f"{PREFIX}{s}_rms": _finite(r.rms),
                        f"{PREFIX}{s}_up": float(r.upcrossings), f"{PREFIX}{s}_max": _finite(r.max_abs),
                        f"{PREFIX}{s}_sigc": _finite(r.significant_counted), f"{PREFIX}{s}_cycles": float(cycles)})
        row[f"{PREFIX}stop_time"] = _finite(self.stop_time)
        return row


def signal_columns(bound, lay) -> tuple[dict, dict]:
    """Which results column each of :data:`SIGNALS` is in ``bound`` (``lay``: the assessment's
    layout), and for an acceleration the run lacks, the angle it is derived from: phi_ddot is the
    isolator's output; the rigid payload's is what feeds the isolator's theta_ddot, else the deck's
    own theta_ddot output, else theta's second difference."""
    outputs = {f"{c.name}.{v.name}" for c in bound.components for v in c.outputs()}
    feeds = {f"{c.end_element}.{c.end_connector}": f"{c.start_element}.{c.start_connector}"
             for c in bound.scenario.connections}
    wave = lay.theta.split(".", 1)[0]
    phi_ddot = f"{lay.isolator}.phi_ddot"
    theta_ddot = feeds.get(f"{lay.isolator}.theta_ddot") or f"{wave}.theta_ddot"
    columns = {"theta": lay.theta, "phi": lay.phi, "psi": lay.psi,
               "phi_ddot": phi_ddot if phi_ddot in outputs else None,
               "theta_ddot": theta_ddot if theta_ddot in outputs else None}
    return columns, {"phi_ddot": lay.phi, "theta_ddot": lay.theta}


def stop_column(bound, lay) -> str | None:
    """The isolator's ``stop_time`` output (s spent at its end stops), if it has one."""
    name = f"{lay.isolator}.stop_time"
    return name if name in {f"{c.name}.{v.name}" for c in bound.components for v in c.outputs()} else None


def _finite(v: float) -> float:
    # a row's figures must be finite (a resumed sweep.csv runs a row with an empty or NaN cell again):
    # what has no value yet is 0, and the counts say so (no cycle, no crossing)
    return float(v) if math.isfinite(v) else 0.0


def stats_of_row(row: dict, duration: float) -> dict[str, ShortTermStats]:
    """The :class:`ShortTermStats` per signal of one run's row, the most probable maximum over
    ``duration`` s."""
    from ..models.short_term import most_probable_maximum, significant_amplitude

    window = float(row[f"{PREFIX}window"])
    out = {}
    for s in SIGNALS:
        g = lambda f: float(row[f"{PREFIX}{s}_{f}"])  # noqa: E731
        mean, rms, up = g("mean"), g("rms"), int(g("up"))
        sigma = math.sqrt(max(rms * rms - mean * mean, 0.0))
        tz = window / up if up else float("nan")
        sigc = g("sigc") if g("cycles") >= 3 else float("nan")
        out[s] = ShortTermStats(mean, rms, sigma, significant_amplitude(sigma), sigc, tz, up, window,
                                float(duration),
                                most_probable_maximum(sigma, duration / tz) if up else float("nan"), g("max"))
    return out


@dataclass(frozen=True)
class _Unit:
    scale: float
    unit: str


def _unit(signal: str) -> _Unit:
    return _Unit(180.0 / math.pi, "deg") if signal in ANGLES else _Unit(1.0, "rad/s2")


FIGURES = ("rms", "significant", "significant_counted", "mpm", "tz", "max_abs")


def _figures(st: ShortTermStats, u: _Unit) -> dict:
    return {"rms": st.rms * u.scale, "sigma": st.sigma * u.scale, "mean": st.mean * u.scale,
            "significant": st.significant * u.scale, "significant_counted": st.significant_counted * u.scale,
            "mpm": st.mpm * u.scale, "tz_s": st.tz, "max_abs": st.max_abs * u.scale,
            "upcrossings": st.upcrossings, "window_s": st.window}


def summary(rows: list[dict], duration: float) -> dict:
    """The JSON of the seeds' short-term figures: per signal the pooled figures (one estimate from
    all seeds) and each figure's median, P10 and P90 over the seeds; the payload rigidly mounted;
    the isolated payload's figures over the rigid one's."""
    per = [stats_of_row(r, duration) for r in rows]
    out: dict = {"duration_s": float(duration), "seeds": len(per), "signals": {}}
    for s in SIGNALS:
        u = _unit(s)
        p = _figures(pooled([q[s] for q in per], duration), u)
        spread = {f: percentiles([_figures(q[s], u)[f if f != "tz" else "tz_s"] for q in per])
                  for f in ("rms", "significant", "mpm", "tz")}
        out["signals"][s] = {"unit": u.unit, "pooled": p, "seeds": spread}
    sig = out["signals"]
    out["rigid"] = {"phi": sig["theta"]["pooled"], "phi_ddot": sig["theta_ddot"]["pooled"]}
    ratio = lambda a, b: a / b if b and math.isfinite(a) and math.isfinite(b) else float("nan")  # noqa: E731
    out["isolated_over_rigid"] = {
        f"phi_{f}": ratio(sig["phi"]["pooled"][f], sig["theta"]["pooled"][f]) for f in ("rms", "significant", "mpm")}
    out["isolated_over_rigid"].update({
        f"phi_ddot_{f}": ratio(sig["phi_ddot"]["pooled"][f], sig["theta_ddot"]["pooled"][f])
        for f in ("rms", "significant", "mpm")})
    # the two figures a payload's limits are written in, flat
    out["phi_mpm_deg"] = sig["phi"]["pooled"]["mpm"]
    out["phi_ddot_mpm"] = sig["phi_ddot"]["pooled"]["mpm"]
    out["rigid_phi_mpm_deg"] = sig["theta"]["pooled"]["mpm"]
    out["rigid_phi_ddot_mpm"] = sig["theta_ddot"]["pooled"]["mpm"]
    out["method"] = METHOD
    return out


LABELS = {"theta": "deck theta", "phi": "payload phi (isolated)", "psi": "relative psi",
          "phi_ddot": "payload phi_ddot (isolated)", "theta_ddot": "payload phi_ddot (rigid = theta_ddot)"}


def markdown_lines(s: dict) -> list[str]:
    """The short-term table of :func:`summary`'s result, as Markdown lines."""
    lines = [f"Short-term statistics over the second half of each run, pooled over {s['seeds']} seeds "
             f"(most probable maximum over {s['duration_s']:g} s):", "",
             "| signal | rms | significant amplitude | most probable maximum | T_z | largest seen |",
             "|---|---|---|---|---|---|"]
    for name, v in s["signals"].items():
        p, u = v["pooled"], v["unit"]
        fmt = (lambda x: f"{x:.2f} {u}") if u == "deg" else (lambda x: f"{x:.4g} {u}")
        lines.append(f"| {LABELS[name]} | {fmt(p['rms'])} | {fmt(p['significant'])} | {fmt(p['mpm'])} | "
                     f"{p['tz_s']:.2f} s | {fmt(p['max_abs'])} |")
    r = s["isolated_over_rigid"]
    lines += ["", f"Payload on the isolator against rigidly mounted: phi's most probable maximum x"
                  f"{r['phi_mpm']:.3f}, phi_ddot's x{r['phi_ddot_mpm']:.3f}."]
    return lines


def csv_columns() -> list[str]:
    """The per-seed columns assess.csv adds (angles in deg, accelerations in rad/s2, periods in s)."""
    cols = []
    for s in SIGNALS:
        unit = "deg" if s in ANGLES else "rad_s2"
        cols += [f"{s}_rms_{unit}", f"{s}_significant_{unit}", f"{s}_mpm_{unit}", f"{s}_tz_s"]
    return cols


def csv_values(row: dict, duration: float) -> list[str]:
    """:func:`csv_columns`' values of one seed's row ("" where the row has none: a failed seed)."""
    if f"{PREFIX}window" not in row:
        return [""] * len(csv_columns())
    st = stats_of_row(row, duration)
    vals = []
    for s in SIGNALS:
        k = _unit(s).scale
        vals += [repr(st[s].rms * k), repr(st[s].significant * k), repr(st[s].mpm * k), repr(st[s].tz)]
    return vals
