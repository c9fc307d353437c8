"""Coupling-error estimates: how far each input, as the receiving FMU extrapolated it over a
communication step, was from the value that arrived at the next communication point.

A co-simulation slave sees its inputs only at the communication points t_n; inside a step
t_n -> t_{n+1} it extrapolates them. At t_{n+1} the source's new output arrives; the difference
between it and the receiver's extrapolation to t_{n+1} is the coupling error of that step (the
error a receiver's outputs carry at t_{n+1} comes from it). Both engines record every output at
every communication point, so the estimate is computed from the rows they hand over (vectorised,
chunk by chunk, the last rows carried over), the same way for both: identical figures for identical
rows. The rows must be at the communication points (Jacobi: the inputs of step n are the outputs at
t_n); for Gauss-Seidel the inputs of step n are the outputs at t_{n+1} and no estimate is made.

How an input is extrapolated is the receiving FMU's business, which it declares
(rockiso.fmu_src.traits, by modelIdentifier): the project's isolator fits a quintic (Hermite through
theta, theta', theta'' at t_{n-1} and t_n with ``use_rate_inputs``, else Newton through the last 6
theta samples), its sensor takes the quadratic Taylor polynomial of (phi, phi', phi'') at t_n; any
FMU that declares nothing is taken to hold its inputs constant over the step (FMI 2.0's default
without input derivatives).

The error is reported per connection (max |e|, its time, rms) beside the source signal's rms; a
connection carrying a value (not one of its rates: their extrapolation is a lower order by
construction, and a receiver's result follows the value's) whose max |e| exceeds
:data:`DEFAULT_THRESHOLD` of that rms is flagged with the step that would bring it to 80 % of the
threshold, from the extrapolation's order (e ~ H^order: 1 held, 3 Taylor, 6 quintic).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fmu_src.traits import traits
from .common import RowSink

__all__ = ["CouplingSpec", "CouplingMonitor", "coupling_specs", "DEFAULT_THRESHOLD",
           "HISTORY", "predict", "suggested_step", "nice_step_below", "MonitoredSink"]

#: A connection is flagged when its largest coupling error exceeds this fraction of the rms of the
#: signal it carries (over the run).
DEFAULT_THRESHOLD = 1e-3

#: Rows of history an extrapolation needs before the step it predicts: kind -> rows.
HISTORY = {"hold": 1, "taylor2": 1, "hermite5": 2, "newton5": 6}
#: Order of the extrapolation error in H of the value (e ~ H^order); a rate loses one order per
#: derivative.
ERROR_ORDER = {"hold": 1, "taylor2": 3, "hermite5": 6, "newton5": 6}


def _parameter(bc, name: str):
    p = bc.component.parameters.get(name)
    if p is not None:
        return p.value
    v = bc.variables.get(name)
    return None if v is None else v.start


@dataclass(frozen=True)
class CouplingSpec:
    """One connection's estimate: ``columns`` are the result columns of the source values the
    receiver's extrapolation uses (value, then its rates when it uses them), ``derivative`` which of
    them this connection carries (0: the value), ``kind`` the extrapolation (:data:`HISTORY`)."""

    connection: str          # "wave.theta -> isolator.theta"
    source: str              # "wave.theta": the column compared
    kind: str
    columns: tuple[int, ...]
    derivative: int = 0

    @property
    def order(self) -> int:
        return max(1, ERROR_ORDER[self.kind] - self.derivative)


def coupling_specs(bound, columns: list[str]) -> list[CouplingSpec]:
    """The estimate of every Real connection of ``bound`` whose source is a result column."""
    col = {name: i for i, name in enumerate(columns)}
    specs = []
    by_end = {(c.end_element, c.end_connector): c for c in bound.scenario.connections}
    for bc in bound.components:
        declared = traits(bc.md.coSimulation.modelIdentifier if bc.md.coSimulation else "")
        kind, group = declared.extrapolation(lambda name: _parameter(bc, name))
        group_conns = [by_end.get((bc.name, g)) for g in group]
        group_cols = tuple(col.get(f"{c.start_element}.{c.start_connector}", -1) if c else -1
                           for c in group_conns)
        for conn in bound.scenario.connections:
            if conn.end_element != bc.name:
                continue
            source = f"{conn.start_element}.{conn.start_connector}"
            if source not in col:
                continue
            # (a LinearTransformation scales the error by its factor: every extrapolation here is
            # linear in the samples and exact for constants; the source's own values are compared)
            name = f"{source} -> {bc.name}.{conn.end_connector}"
            if conn.end_connector in group and -1 not in group_cols:
                specs.append(CouplingSpec(name, source, kind, group_cols, group.index(conn.end_connector)))
            elif conn.end_connector in group and kind == "newton5" and group_cols[0] >= 0:
                specs.append(CouplingSpec(name, source, kind, group_cols[:1], 0))
            elif conn.end_connector in group[1:] and kind == "newton5":
                continue  # connected but unused by the receiver (it estimates the rates itself)
            else:
                specs.append(CouplingSpec(name, source, "hold", (col[source],), 0))
    return specs


def _poly(c, s, derivative: int):
    c0, c1, c2, c3, c4, c5 = c
    if derivative == 0:
        return c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    if derivative == 1:
        return c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    return 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))


def predict(kind: str, t: np.ndarray, y: np.ndarray, derivative: int = 0) -> np.ndarray:
    """The receiver's extrapolation to t[i + h] (h = HISTORY[kind]) from rows i .. i + h - 1, for
    every i: ``t`` (n,) times, ``y`` (n, len(columns)) the source values (value, rates). Returns
    n - h predictions (the derivative-th one of the value, rates)."""
    h = HISTORY[kind]
    n = len(t)
    if n <= h:
        return np.empty(0)
    tn = t[h - 1:n - 1]          # the last communication point the receiver has seen
    s = t[h:] - tn               # how far it extrapolates
    last = y[h - 1:n - 1]
    if kind == "hold":
        return last[:, 0].copy() if derivative == 0 else np.zeros(n - h)
    if kind == "taylor2":
        v, d, a = last[:, 0], last[:, 1], last[:, 2]
        return (v + s * (d + 0.5 * a * s), d + a * s, a.copy())[derivative]
    if kind == "hermite5":
        # rockiso.models.qzs_stepper.hermite_quintic, elementwise (u < 0: the previous sample)
        prev = y[:n - 2]
        u = t[:n - 2] - tn
        y0, v0, a0 = last[:, 0], last[:, 1], last[:, 2]
        R0 = prev[:, 0] - (y0 + u * (v0 + 0.5 * a0 * u))
        R1 = (prev[:, 1] - (v0 + a0 * u)) * u
        R2 = (prev[:, 2] - a0) * u * u
        u3 = u * u * u
        c = (y0, v0, 0.5 * a0, (10.0 * R0 - 4.0 * R1 + 0.5 * R2) / u3,
             (-15.0 * R0 + 7.0 * R1 - R2) / (u3 * u), (6.0 * R0 - 3.0 * R1 + 0.5 * R2) / (u3 * u * u))
        return _poly(c, s, derivative)
    if kind == "newton5":
        # the quintic through the last 6 samples (Lagrange's form), evaluated at t[i + 6]
        nodes = np.lib.stride_tricks.sliding_window_view(t[:n - 1], h)        # (n - h, h)
        vals = np.lib.stride_tricks.sliding_window_view(y[:n - 1, 0], h)
        target = t[h:, None]
        out = np.zeros(n - h)
        for j in range(h):
            w = np.ones(n - h)
            for k in range(h):
                if k != j:
                    w *= (target[:, 0] - nodes[:, k]) / (nodes[:, j] - nodes[:, k])
            out += w * vals[:, j]
        return out
    raise ValueError(f"unknown extrapolation {kind!r}")


class _Connection:
    """Running max |e| (and its time), sum of e^2 and of the source's y^2 for one connection."""

    def __init__(self, spec: CouplingSpec):
        self.spec = spec
        self.max, self.t_max = 0.0, float("nan")
        self.sum_e2 = 0.0
        self.n = 0
        self.sum_y2, self.n_y = 0.0, 0

    def add(self, t: np.ndarray, e: np.ndarray) -> None:
        if not len(e):
            return
        a = np.abs(e)
        i = int(np.argmax(a))
        if a[i] > self.max:
            self.max, self.t_max = float(a[i]), float(t[i])
        self.sum_e2 += float(np.dot(e, e))
        self.n += len(e)

    def add_signal(self, y: np.ndarray) -> None:
        self.sum_y2 += float(np.dot(y, y))
        self.n_y += len(y)


class CouplingMonitor:
    """The coupling-error estimates of a run, accumulated from its rows (time first, every row a
    communication point) chunk by chunk; :meth:`report` gives the figures."""

    def __init__(self, specs: list[CouplingSpec], threshold: float = DEFAULT_THRESHOLD):
        self.specs = list(specs)
        self.threshold = float(threshold)
        self._conns = [_Connection(s) for s in self.specs]
        self._keep = max([HISTORY[s.kind] for s in self.specs], default=0)
        self._tail: np.ndarray | None = None   # the last rows of the previous chunk
        self._steps: list[float] = []           # smallest and largest step seen

    def add(self, rows: np.ndarray) -> None:
        if not self.specs or not len(rows):
            return
        for c in self._conns:
            c.add_signal(rows[:, c.spec.columns[c.spec.derivative]])
        data = rows if self._tail is None else np.concatenate([self._tail, rows])
        if len(data) > 1:
            d = np.diff(data[:, 0])
            lo, hi = float(d.min()), float(d.max())
            self._steps = [lo, hi] if not self._steps else [min(lo, self._steps[0]), max(hi, self._steps[1])]
        old = len(data) - len(rows)  # rows carried over from the previous chunk, already predicted
        for c in self._conns:
            s = c.spec
            h = HISTORY[s.kind]
            first = max(0, old - h)  # predict the new rows only, from the h rows before each
            part = data[first:]
            p = predict(s.kind, part[:, 0], part[:, list(s.columns)], s.derivative)
            if len(p):
                c.add(part[h:, 0], p - part[h:, s.columns[s.derivative]])
        self._tail = data[-self._keep:].copy()

    def worst(self, rows: np.ndarray, specs: list[CouplingSpec], tolerance: float) -> tuple[float, int]:
        """(max |e| / tolerance, the order of that connection's extrapolation) over ``specs`` if
        ``rows`` came next (the monitor is not changed): what an error-controlled step asks."""
        data = rows if self._tail is None else np.concatenate([self._tail, rows])
        old = len(data) - len(rows)
        best = (0.0, 1)
        for s in specs:
            h = HISTORY[s.kind]
            part = data[max(0, old - h):]
            p = predict(s.kind, part[:, 0], part[:, list(s.columns)], s.derivative)
            if len(p):
                r = float(np.max(np.abs(p - part[h:, s.columns[s.derivative]]))) / tolerance
                if r > best[0]:
                    best = (r, s.order)
        return best

    def report(self) -> dict:
        """Per connection: max, t_max, rms of the error, the signal's rms, relative = max / signal
        rms, the extrapolation and its order; ``flagged`` and ``suggested_step`` when relative >
        threshold. The largest step seen is the H the suggestion scales."""
        h = float(f"{self._steps[1]:.12g}") if self._steps else float("nan")
        conns = {}
        for c in self._conns:
            s = c.spec
            sig = math.sqrt(c.sum_y2 / c.n_y) if c.n_y else float("nan")
            rel = c.max / sig if sig > 0 else (0.0 if c.max == 0 else float("inf"))
            entry = {"extrapolation": s.kind, "derivative": s.derivative, "order": s.order,
                     "max": c.max, "t_max": c.t_max if c.n else None,
                     "rms": math.sqrt(c.sum_e2 / c.n) if c.n else None, "signal_rms": sig,
                     "relative": rel if c.n else None,
                     "flagged": bool(c.n and s.derivative == 0 and rel > self.threshold)}
            if entry["flagged"]:
                entry["suggested_step"] = suggested_step(h, rel, self.threshold, s.order)
            conns[s.connection] = entry
        flagged = [e["suggested_step"] for e in conns.values() if e["flagged"]]
        return {"threshold": self.threshold, "step": h, "connections": conns,
                "suggested_step": min(flagged) if flagged else None}


def nice_step_below(h: float) -> float:
    """The largest of 1, 2, 2.5, 5 x 10^k (whole milliseconds or finer) not above ``h``."""
    if not h > 0 or not math.isfinite(h):
        return h
    k = math.floor(math.log10(h))
    for m in (5.0, 2.5, 2.0, 1.0):
        v = m * 10.0 ** k
        if v <= h * (1 + 1e-12):
            return float(f"{v:.12g}")
    return float(f"{10.0 ** (k - 1) * 5:.12g}")  # pragma: no cover - m = 1 always fits


def suggested_step(h: float, relative: float, threshold: float, order: int) -> float:
    """The step that brings a relative error ``relative`` seen at step ``h`` to 80 % of the
    threshold, for an error ~ H^order, rounded down to a round value."""
    if not relative > 0:
        return h
    return nice_step_below(h * (0.8 * threshold / relative) ** (1.0 / order))


class MonitoredSink(RowSink):
    """A :class:`~rockiso.engines.common.RowSink` in front of another: every row (a communication
    point) goes to a :class:`CouplingMonitor` (when ``specs(columns)`` gives it connections), and
    every ``every``-th row (rows 0, every, 2 every, ...) to ``inner`` (if not None): the output
    decimation of ``output_interval``. ``report()`` after the run."""

    def __init__(self, inner, specs=None, every: int = 1, threshold: float = DEFAULT_THRESHOLD):
        self.inner, self._specs, self.every = inner, specs, int(every)
        self.threshold = threshold
        self.monitor: CouplingMonitor | None = None
        self._row = 0

    def begin(self, columns: list[str], n_rows: int) -> None:
        if self._specs is not None:
            self.monitor = CouplingMonitor(self._specs(columns), self.threshold)
        self._row = 0
        if self.inner is not None:
            self.inner.begin(columns, (n_rows - 1) // self.every + 1)

    def write(self, rows: np.ndarray) -> None:
        if self.monitor is not None:
            self.monitor.add(rows)
        if self.inner is None:
            pass
        elif self.every == 1:
            self.inner.write(rows)
        else:
            first = (-self._row) % self.every
            if first < len(rows):
                self.inner.write(rows[first::self.every])
        self._row += len(rows)

    def end(self) -> None:
        if self.inner is not None:
            self.inner.end()

    def report(self) -> dict | None:
        return self.monitor.report() if self.monitor is not None else None
