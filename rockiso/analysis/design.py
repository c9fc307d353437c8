"""``rockiso design``: the isolator parameters for which a sea state's assessment holds.

Over a grid of isolator parameters (``--vary isolator.PAR=V1,V2,...|START:STOP:COUNT``, any isolator
parameter; ``isolator.dh`` is the load height as an offset from the critical height h_c, in m), every
design point is run with ``seeds`` sea realisations of ``duration`` (the figures of
:mod:`rockiso.analysis.assess`, one sweep over design points x seeds: local worker processes or Dask,
resumable). A design point is **inside the region** when, for every seed, the rms reduction over the
first 600 s and over the full duration are both at least ``threshold`` and max |psi| stays within
``travel_limit``. The recommended design is the point of the region farthest from its edge (in grid
steps, the largest distance to the nearest point outside; ties: the higher median reduction), and
its margin is said per parameter: how far it may move down or up before the first grid point outside
(the edge lies between the last point inside and that one).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..binding import BoundScenario
from ..errors import RockisoError
from ..models.xsd_numbers import parse_double
from ..provenance import provenance
from ..run import check_isolator_cost, prepare
from ..sweep.cases import MAX_CASES, SweepAxis, parse_axis
from ..sweep.options import BatchOptions, SweepEvent
from ..sweep.runner import MANY_CASES, run_sweep
from ..scenario import parse_set
from ..models.ensemble_stats import gumbel_mpm
from .assess import (DEFAULT_TRAVEL_LIMIT_DEG, EV_BLOCKS, SHORT_DURATION, Ensemble, check_runs, check_some_ran,
                     parameter_value, prepare_assessment, run_figures)

__all__ = ["Design", "design", "design_case", "recommend", "Recommendation", "DEFAULT_THRESHOLD",
           "DEFAULT_TRAVEL_LIMIT_DEG", "DEFAULT_DESIGN_SEEDS", "DEFAULT_TRAVEL_PROBABILITY", "critical_height",
           "judge_point",
           "scenario_data"]

#: The reduction both the 10-minute and the full-duration figures must reach (worst seed).
DEFAULT_THRESHOLD = 0.5
# DEFAULT_TRAVEL_LIMIT_DEG, the largest |psi| allowed, is the assessment's (isolation itself needs |psi|
# of about 1.36 |theta|: up to 39 deg at sea state 5; the bare design reached 64 deg).
#: The largest probability that one sea state takes |psi| beyond the travel for a design point to be
#: inside: the 3 h maximum's 90 % fractile within the travel (the most probable maximum itself is
#: exceeded in 63 % of sea states; docs/operability.md).
DEFAULT_TRAVEL_PROBABILITY = 0.10
#: Seeds per design point: a grid multiplies the cost; the recommendation is then checked by assess.
DEFAULT_DESIGN_SEEDS = 3
DH = "dh"
def design_case(scenario: BoundScenario, sets: list[str]) -> dict[str, float]:
    """One case of a design (in a worker; the sweep's case function): one seed of one design point,
    the assessment's figures of the run of ``scenario`` (bound once per worker process) with every one
    of the case's ``sets`` applied."""
    row = run_figures(scenario.with_sets(sets)).figures()
    row["pair"] = 0.0
    return row


def critical_height(values: dict) -> float:
    """h_c [m] of the isolator whose (FMU) parameter values are ``values`` (h derived from the masses and
    the geometry: rockiso.models.qzs_params)."""
    from dataclasses import fields

    from ..models.qzs_params import DERIVED, IsolatorParameters

    names = {f.name for f in fields(IsolatorParameters) if f.init}
    kw = {k: v for k, v in values.items() if k in names and k not in DERIVED}
    return float(IsolatorParameters(**kw).h)


@dataclass
class _Axis:
    name: str                 # as given: isolator.dh, isolator.c_t
    par: str                  # dh or the FMU parameter
    values: list[float]       # as given (dh: the offset)
    fmu_values: list[str]     # what the FMU gets (dh is the FMU's own: h = h_c + dh of its payload)
    unit: str


def _isolator_values(bound, iso: str) -> dict:
    bc = bound.component(iso)
    out = {}
    for name, v in bc.variables.items():
        if v.causality == "parameter" and v.type == "Real":
            val = parameter_value(bound, iso, name)
            if val is not None:
                out[name] = float(val)
    return out


def _check_sets(axes: list[_Axis], iso: str, sets) -> None:
    """A --set of a parameter the grid gives would be overridden by every design point: refused."""
    given = {}
    for text in sets:
        comp, par, _ = parse_set(text)
        if comp == iso:
            given[par] = text
    for a in axes:
        sets_it = {a.par} | ({"h", DH} if a.par in (DH, "h") else set())
        for par in sorted(sets_it & set(given)):
            raise RockisoError(f"--set {given[par]} and --vary {a.name}: the grid gives {iso}.{a.par} "
                               f"at every design point, so the --set would be ignored; drop one of them")


def _axes(bound, lay, vary: list[str]) -> tuple[list[_Axis], float]:

    iso = lay.isolator
    bc = bound.component(iso)
    if not vary:
        raise RockisoError(f"design needs at least one --vary {iso}.PARAMETER=V1,V2,... (e.g. --vary {iso}.dh=0:1e-4:5)")
    axes = []
    for text in vary:
        try:
            ax = parse_axis(text)
        except RockisoError as exc:
            raise RockisoError(str(exc).replace("--param", "--vary")) from None
        comp, _, par = ax.name.partition(".")
        if comp != iso:
            raise RockisoError(f"--vary {text!r}: only the isolator's parameters can be varied (component "
                               f"'{iso}'), e.g. --vary {iso}.dh=0:1e-4:5 or --vary {iso}.c_t=0.003,0.01")
        if par == DH:
            unit = "m"
        else:
            v = bc.variables.get(par)
            if v is None or v.causality != "parameter" or v.type != "Real":
                reals = sorted(n for n, x in bc.variables.items() if x.causality == "parameter" and x.type == "Real")
                raise RockisoError(f"--vary {text!r}: '{par}' is not a Real parameter of the isolator; valid: "
                                   f"{DH} (h - h_c, m) or one of {', '.join(reals)}")
            unit = getattr(v, "unit", None) or (v.declaredType.unit if v.declaredType else "") or ""
        try:
            values = [parse_double(x) for x in ax.values]
        except ValueError as exc:
            raise RockisoError(f"--vary {text!r}: a value is {exc}") from None
        axes.append(_Axis(ax.name, par, values, list(ax.values), unit))
    pars = [a.par for a in axes]
    if len(set(pars)) != len(pars):
        raise RockisoError(f"--vary: a parameter is varied twice ({', '.join(a.name for a in axes)})")
    h_c = critical_height(_isolator_values(bound, iso))
    if DH in pars and "h" in pars:
        raise RockisoError(f"--vary: {iso}.dh and {iso}.h both set the load height; vary one of them")
    fixed = bc.component.parameters.get("h")
    if DH in pars and fixed is not None:
        raise RockisoError(f"--vary {iso}.dh: {fixed.origin or 'the scenario'} fixes {iso}.h = {fixed.value!r} m, "
                           f"which dh would contradict: vary {iso}.h, or state the load height as {iso}.dh")
    for a in axes:  # every value within its FMU variable's range, said as the --vary the user gave
        v = bc.variables.get(a.par)
        lo = None if v is None or v.min is None else float(v.min)
        hi = None if v is None or v.max is None else float(v.max)
        for given, fmu in zip(a.values, a.fmu_values):
            x = float(fmu)
            if (lo is not None and x < lo) or (hi is not None and x > hi):
                valid = f"{'' if lo is None else f'{lo:g} <= '}{a.par}{'' if hi is None else f' <= {hi:g}'} {a.unit}"
                raise RockisoError(f"--vary {a.name}: {given!r} is out of range: valid is {valid.rstrip()}")
    return axes, h_c


@dataclass
class Design:
    """The result of :func:`design`: one row per design point (``points``), the recommendation."""

    scenario: str
    axes: list
    h_c: float
    duration: float
    step: float
    seeds: list[int]
    threshold: float
    travel_limit_deg: float
    points: list[dict]
    recommended: dict | None
    margins: dict
    sets: list[str]
    isolator: str
    info: dict = field(default_factory=dict)
    paths: dict[str, Path] = field(default_factory=dict)
    extend: dict = field(default_factory=dict)  # axis name -> "down"/"up": the best point is on the grid's edge
    travel_probability: float = DEFAULT_TRAVEL_PROBABILITY
    no_edge: bool = False  # no design point outside the region: the region's edge is beyond the grid

    def summary(self) -> dict:
        return {"scenario": self.scenario, "duration": self.duration, "step": self.step, "seeds": self.seeds,
                "threshold": self.threshold, "travel_limit_deg": self.travel_limit_deg,
                "h_c": self.h_c, "vary": {a.name: a.values for a in self.axes}, "sets": self.sets,
                "rule": (f"inside: for every seed, the rms reduction over the first {SHORT_DURATION:g} s and over "
                         f"{self.duration:g} s >= {self.threshold:g}, and the fitted probability that one sea state "
                         f"takes |psi| beyond {self.travel_limit_deg:g} deg <= {self.travel_probability:g}"),
                "travel_probability": self.travel_probability,
                "n_points": len(self.points), "n_inside": sum(bool(p["inside"]) for p in self.points),
                "recommended": self.recommended, "margins": self.margins, "extend": self.extend,
                "no_edge": self.no_edge, "points": self.points, **self.info}

    def csv_bytes(self) -> bytes:
        import csv
        import io

        cols = [a.name for a in self.axes] + ["inside", "reduction_short_min", "reduction_min", "reduction_median",
                                              "max_psi_deg_max", "travel_probability", "drift_fraction_median",
                                              "n_seeds", "error"]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for p in self.points:
            w.writerow([repr(p[c]) if isinstance(p.get(c), float) else p.get(c, "") for c in cols])
        return buf.getvalue().encode()

    def _fmt(self, axis, value: float) -> str:
        if axis.par in (DH, "h"):
            return f"{value * 1e6:+.1f} um" if axis.par == DH else f"{value * 1e3:.4f} mm"
        return f"{value:g} {axis.unit}".rstrip()

    def markdown(self) -> str:
        s = self.summary()
        lines = [f"# Design for {self.scenario}", "",
                 f"{len(self.points)} design points x {len(self.seeds)} seeds ({', '.join(map(str, self.seeds))}), "
                 f"{self.duration:g} s each at a {self.step:g} s step; h_c = {self.h_c * 1e3:.4f} mm."
                 + (f" Fixed: {', '.join(self.sets)}." if self.sets else ""), "", f"Rule: {s['rule']}.", "",
                 "| " + " | ".join(a.name for a in self.axes) + " | inside | red. 600 s (worst) | red. full (worst) "
                 "| red. full (median) | max psi (worst) | P(travel) a sea state | drift (median) |",
                 "|" + "---|" * (len(self.axes) + 7)]
        pct = lambda x: "-" if not isinstance(x, float) or not math.isfinite(x) else f"{100 * x:.1f} %"  # noqa: E731
        for p in self.points:
            vals = [self._fmt(a, p[a.name]) for a in self.axes]
            mp = p.get("max_psi_deg_max")
            lines.append("| " + " | ".join(vals) + f" | {'yes' if p['inside'] else 'no'} | {pct(p.get('reduction_short_min'))} "
                         f"| {pct(p.get('reduction_min'))} | {pct(p.get('reduction_median'))} | "
                         f"{'-' if mp is None or not math.isfinite(mp) else f'{mp:.1f} deg'} | "
                         f"{pct(p.get('travel_probability'))} | {pct(p.get('drift_fraction_median'))} |")
        lines.append("")
        if self.recommended is None:
            lines.append("**No design point is inside the region**: widen the grid or relax --threshold, "
                         "--travel-limit or --travel-probability.")
        else:
            r = self.recommended
            lines.append("**Recommended:** " + ", ".join(f"{a.name} = {self._fmt(a, r[a.name])}" for a in self.axes)
                         + f" (worst-seed reductions {pct(r['reduction_short_min'])} / {pct(r['reduction_min'])}, "
                         f"max psi {r['max_psi_deg_max']:.1f} deg, travel exceeded in {pct(r['travel_probability'])} "
                         f"of sea states); files recommended.ssv and scenario/.")
            if self.extend:
                lines += ["", "**The recommended point lies on the grid's edge** (" + ", ".join(
                    f"{name} at its {'lowest' if side == 'down' else 'highest'} value" for name, side in self.extend.items())
                    + "): the region may go on beyond the grid, and a point farther inside it may exist. "
                    + "; ".join(f"extend the grid {'below' if side == 'down' else 'above'} "
                                f"{self._fmt(next(a for a in self.axes if a.name == name), r[name])} in {name}"
                                for name, side in self.extend.items()) + "."]
            if self.no_edge:
                lines += ["", "Every design point is inside the region: its edge lies beyond the grid, so every "
                              "margin below is a lower bound (widen the grid to find the edge)."]
            lines += ["", "Margin to the region's edge (other parameters held):"]
            for a in self.axes:
                m = self.margins[a.name]
                for side in ("down", "up"):
                    e = m[side]
                    if e["outside"] is None and len(a.values) == 1:
                        lines.append(f"- {a.name} {side}: one value only (not varied)")
                    elif e["outside"] is None:
                        far = "below" if side == "down" else "above"
                        lines.append(f"- {a.name} {side}: no edge found up to the grid's end at "
                                     f"{self._fmt(a, e['inside'])} (inside): the edge is {far} it; extend the grid "
                                     f"{far} {self._fmt(a, e['inside'])} to find it")
                    else:
                        lines.append(f"- {a.name} {side}: the edge lies between {self._fmt(a, e['inside'])} (inside) "
                                     f"and {self._fmt(a, e['outside'])} (outside): a margin of "
                                     f"{self._fmt_delta(a, e['at_least'])} to {self._fmt_delta(a, e['at_most'])}")
        return "\n".join(lines) + "\n"

    def _fmt_delta(self, axis, d: float) -> str:
        if axis.par in (DH, "h"):
            return f"{d * 1e6:.1f} um"
        return f"{d:g} {axis.unit}".rstrip()

    def plot(self):
        from ..plots import design_figure

        return design_figure(self)

    def recommended_ssv(self, base_scenario) -> bytes:
        """The isolator's parameter file of the recommended design (``base_scenario``: the scenario
        with the design's --set applied)."""
        from ..scenario.writer import portable, scenario_files

        designed = portable(self._designed(base_scenario))
        return scenario_files(designed)[designed.component(self.isolator).ssv_path]

    def _designed(self, base_scenario):
        from ..scenario import Connector, Parameter

        scn = base_scenario.copy()
        comp = scn.component(self.isolator)
        for a in self.axes:
            par = a.par
            value = self.recommended[a.name]
            comp.parameters[par] = Parameter(par, "Real", float(value),
                                             description=(f"h = h_c + dh (h_c {self.h_c * 1e3:+.4f} mm for this payload; "
                                                          f"rockiso design)" if a.par == DH else "rockiso design"))
            if comp.connector(par) is None:
                comp.connectors.append(Connector(par, "parameter", "Real"))
            if comp.parameter_file is None:
                comp.parameter_file = comp.ssv_path
        scn.name = f"{base_scenario.name}-designed"
        return scn

    def write(self, out, base_scenario) -> dict[str, Path]:
        """design.json/.csv/.md/.png, and with a recommendation recommended.ssv and scenario/: the
        scenario as designed (``base_scenario``: the scenario with the design's --set applied), with
        every data file its components name (a ship's RAO table), so that it runs as written."""
        from ..files import atomic_write_files, json_bytes
        from ..plots import png
        from ..scenario.writer import scenario_files

        payload = {"design.json": json_bytes(self.summary()), "design.csv": self.csv_bytes(),
                   "design.md": self.markdown().encode(), "design.png": png(self.plot())}
        if self.recommended is not None:
            designed = self._designed(base_scenario)
            payload["recommended.ssv"] = self.recommended_ssv(base_scenario)
            files = dict(scenario_files(designed))
            files.update({f"resources/{name}": data for name, data in scenario_data(designed).items()})
            for rel, data in files.items():
                payload[f"scenario/{rel}"] = data
                (Path(out) / "scenario" / rel).parent.mkdir(parents=True, exist_ok=True)
        return atomic_write_files(out, payload)


@dataclass(frozen=True)
class Recommendation:
    """The design point :func:`recommend` picks: its grid index, its distance to the region's edge in
    grid steps, the axes along which it lies on the grid's edge (axis -> "down"/"up": extend the grid
    that way, the region's extent beyond is not known), and whether the grid holds no point outside
    the region at all (then every margin is a lower bound)."""

    index: tuple
    steps_to_edge: int
    extend: dict
    no_edge: bool


def _line_steps(inside: np.ndarray, idx: tuple, k: int) -> int:
    """Grid steps from ``idx`` along axis ``k`` to the nearest point outside the region or beyond the grid."""
    n = inside.shape[k]
    best = n + 1
    for step in (-1, 1):
        j, d = idx[k], 0
        while True:
            j += step
            d += 1
            if not 0 <= j < n:
                break
            probe = list(idx)
            probe[k] = j
            if not inside[tuple(probe)]:
                break
        best = min(best, d)
    return best


def recommend(inside: np.ndarray, score: np.ndarray) -> Recommendation | None:
    """The design point farthest from the region's edge, where the grid's end counts as an edge (what
    lies beyond it is not known, so a point there is no better known than one beside a point
    outside): the largest Chebyshev distance in grid steps to the nearest point outside the region
    or just beyond the grid, over the axes of more than one value; ties: the higher ``score`` (the
    median reduction), then the larger mean distance along each axis alone. None when no point is
    inside."""
    inside = np.asarray(inside, dtype=bool)
    if not inside.any():
        return None
    shape = inside.shape
    active = [k for k, n in enumerate(shape) if n > 1]
    outside = np.argwhere(~inside)
    best, best_key = None, None
    for idx in itertools.product(*(range(n) for n in shape)):
        if not inside[idx]:
            continue
        here = np.array(idx)
        d_out = (int(np.min(np.max(np.abs(outside[:, active] - here[active]), axis=1)))
                 if len(outside) and active else 10 ** 9)
        d_end = min((min(idx[k] + 1, shape[k] - idx[k]) for k in active), default=10 ** 9)
        along = float(np.mean([_line_steps(inside, idx, k) for k in active])) if active else 0.0
        sc = float(score[idx]) if math.isfinite(float(score[idx])) else -math.inf
        key = (min(d_out, d_end), sc, along)
        if best_key is None or key > best_key:
            best, best_key = idx, key
    extend = {}
    for k in active:
        if best[k] == 0:
            extend[k] = "down"
        elif best[k] == shape[k] - 1:
            extend[k] = "up"
    return Recommendation(tuple(int(i) for i in best), int(min(best_key[0], 10 ** 9)), extend, not len(outside))


def scenario_data(scn) -> dict[str, bytes]:
    """name -> bytes of the data files (in the scenario's resources/) that String parameters of
    ``scn``'s components name by a plain file name, from a folder or an unpacked .ssp alike: what a
    copy of the scenario must carry to run (a ship's roll RAO table)."""
    from ..scenario.writer import data_files

    out: dict[str, bytes] = {}
    for comp in scn.components:
        if scn.is_archive:  # its files are in the folder it was unpacked into
            for p in comp.parameters.values():
                name = str(p.value) if p.type == "String" else ""
                path = Path(scn.root) / "resources" / name
                if name and "/" not in name and "\\" not in name and name not in (".", "..") and path.is_file():
                    out[name] = path.read_bytes()
        else:
            out.update({name: path.read_bytes() for name, path in data_files(scn, comp).items()})
    return out


def judge_point(rows: list[dict], phi: str, threshold: float, travel_limit_deg: float,
                travel_probability: float) -> dict:
    """The figures of one design point from its seeds' ``rows`` and whether it is inside the region:
    both reductions of ``phi`` at least ``threshold`` for every seed, and the fitted probability that
    one sea state takes |psi| beyond ``travel_limit_deg`` (a Gumbel fit to the seeds' pooled block
    maxima, as the assessment's travel) at most ``travel_probability`` (the worst seed's max |psi| is
    shown, not judged: ten seeds bound a 3-hour maximum only roughly)."""
    deg = 180.0 / math.pi
    red = np.array([r[f"{phi}:reduction"] for r in rows])
    short = np.array([r[f"{phi}:reduction_short"] for r in rows])
    psi = np.array([r["max_psi"] for r in rows]) * deg
    drift = np.array([r["drift_fraction"] for r in rows])
    maxima = [r[f"psi_block_max_{i:02d}"] * deg for r in rows for i in range(EV_BLOCKS)]
    p_travel = gumbel_mpm(maxima, EV_BLOCKS).exceedance(travel_limit_deg)
    out = {"reduction_short_min": float(np.min(short)), "reduction_min": float(np.min(red)),
           "reduction_median": float(np.median(red)), "max_psi_deg_max": float(np.max(psi)),
           "travel_probability": float(p_travel),
           "drift_fraction_median": float(np.nanmedian(drift)) if np.isfinite(drift).any() else float("nan")}
    out["inside"] = bool(np.all(np.isfinite(red)) and out["reduction_short_min"] >= threshold
                         and out["reduction_min"] >= threshold and math.isfinite(p_travel)
                         and p_travel <= travel_probability)
    return out


def _margins(axes, grid_inside: np.ndarray, best: tuple) -> dict:
    """Per axis and side, how far the recommended point may move before the first point outside
    (``outside`` None: the region reaches the grid's end on that side, ``end`` the last value)."""
    out = {}
    for k, a in enumerate(axes):
        x = a.values[best[k]]
        m = {}
        for side, step in (("down", -1), ("up", 1)):
            j = best[k]
            while 0 <= j + step < len(a.values):
                idx = list(best)
                idx[k] = j + step
                if not grid_inside[tuple(idx)]:
                    break
                j += step
            nxt = j + step
            if 0 <= nxt < len(a.values):
                m[side] = {"inside": a.values[j], "outside": a.values[nxt], "at_least": abs(a.values[j] - x),
                           "at_most": abs(a.values[nxt] - x), "grid_end": False}
            else:
                m[side] = {"inside": a.values[j], "outside": None, "at_least": abs(a.values[j] - x), "at_most": None,
                           "grid_end": True}
        out[a.name] = m
    return out


#: what a design keeps in its --out folder besides the sweep's files (scenario/: the recommended one)
DESIGN_FILES = ("design.json", "design.csv", "design.md", "design.png", "recommended.ssv", "scenario")


def design(scenario, vary: list[str], *, ensemble: Ensemble | None = None, sets=(),
           threshold: float = DEFAULT_THRESHOLD, travel_limit_deg: float = DEFAULT_TRAVEL_LIMIT_DEG,
           travel_probability: float = DEFAULT_TRAVEL_PROBABILITY, options: BatchOptions | None = None) -> Design:
    """Search the grid ``vary`` for the region where the assessment holds (module docstring), each
    design point run over the ``ensemble`` (default: :data:`DEFAULT_DESIGN_SEEDS` seeds of 3 h);
    ``scenario`` and ``options`` as for :func:`rockiso.analysis.assess.assess`."""
    options = options or BatchOptions()
    if not (isinstance(threshold, (int, float)) and math.isfinite(threshold) and -1 < threshold < 1):
        raise RockisoError(f"--threshold {threshold!r}: valid is a reduction between -1 and 1 (a fraction, e.g. 0.5)")
    if not (isinstance(travel_limit_deg, (int, float)) and math.isfinite(travel_limit_deg)
            and 0 < travel_limit_deg <= 180):
        raise RockisoError(f"--travel-limit {travel_limit_deg!r}: valid is 0 < limit <= 180 deg (the largest |psi|)")
    if isinstance(travel_probability, bool) or not (isinstance(travel_probability, (int, float))
                                                    and 0 < travel_probability < 1):
        raise RockisoError(f"--travel-probability {travel_probability!r}: valid is a probability per sea state, "
                           f"0 < P < 1 (default {DEFAULT_TRAVEL_PROBABILITY:g})")
    bound, lay, seed_values, ens = prepare_assessment(scenario, ensemble or Ensemble(seeds=DEFAULT_DESIGN_SEEDS),
                                                      sets)
    duration = ens.duration
    axes, h_c = _axes(bound, lay, list(vary))
    _check_sets(axes, lay.isolator, sets)
    runs = math.prod(len(a.values) for a in axes) * len(seed_values)
    if runs > MAX_CASES:  # said in design's terms (the sweep would name --param)
        grid = " x ".join(f"{a.name} ({len(a.values)})" for a in axes)
        raise RockisoError(f"--vary {grid} x --seeds {len(seed_values)} = {runs} runs; a design runs at most "
                           f"{MAX_CASES}: fewer values or seeds")
    sweep_axes = [SweepAxis(f"{lay.isolator}.{a.par}", tuple(a.fmu_values))
                  for a in axes] + [SweepAxis(f"{lay.wave}.seed", tuple(str(s) for s in seed_values))]
    out = options.out_path
    if out is not None:
        for name in DESIGN_FILES[:-1]:
            if (out / name).is_dir():
                raise RockisoError(f"--out {out}: {out / name} is a folder")
    points_n = math.prod(len(a.values) for a in axes)
    if points_n >= MANY_CASES:  # a line at once: this takes up to a few ms a point
        options.emit(SweepEvent("checking", -1, f"checking the {points_n} design points before any of them runs"))
    for point in itertools.product(*(zip(a.values, a.fmu_values) for a in axes)):  # a stiff damper, said as --vary
        point_sets = [f"{lay.isolator}.{a.par}={fmu}" for a, (_, fmu) in zip(axes, point)]
        try:
            check_isolator_cost(bound.with_sets(point_sets), duration, "of each seed's run",
                                "shorten --duration to at most")
        except RockisoError as exc:
            given = ", ".join(f"{a.name}={v!r}" for a, (v, _) in zip(axes, point))
            raise RockisoError(f"--vary {given}: {exc}") from None
    check_runs(bound)
    res = run_sweep(bound, sweep_axes, mode="grid", case_function=design_case, own_files=DESIGN_FILES,
                    options=options)
    rows = sorted(res.rows, key=lambda r: r["case"])
    check_some_ran(rows, "runs of the design")
    shape = tuple(len(a.values) for a in axes)
    n_seeds = len(seed_values)
    points = []
    inside = np.zeros(shape, dtype=bool)
    for p_i, idx in enumerate(itertools.product(*(range(n) for n in shape))):
        mine = rows[p_i * n_seeds:(p_i + 1) * n_seeds]  # grid order: the seed axis is the fastest
        ok = [r for r in mine if not r.get("error")]
        pt = {a.name: a.values[i] for a, i in zip(axes, idx)}
        errors = "; ".join(r["error"] for r in mine if r.get("error"))
        if ok:
            figures = judge_point(ok, lay.phi, threshold, travel_limit_deg, travel_probability)
            pt.update({k: v for k, v in figures.items() if k != "inside"})
            good = len(ok) == n_seeds and figures["inside"]
        else:
            good = False
        pt.update(inside=bool(good), n_seeds=len(ok), error=errors)
        inside[idx] = bool(good)
        points.append(pt)
    recommended, margins, extend, no_edge = None, {}, {}, False
    score = np.array([p.get("reduction_median", float("nan")) for p in points], dtype=float).reshape(shape)
    rec = recommend(inside, score)
    if rec is not None:
        recommended = dict(points[int(np.ravel_multi_index(rec.index, shape))])
        recommended["grid_steps_to_edge"] = rec.steps_to_edge
        recommended["on_grid_edge"] = bool(rec.extend)
        extend = {axes[k].name: side for k, side in rec.extend.items()}
        no_edge = rec.no_edge
        margins = _margins(axes, inside, rec.index)
    d = Design(bound.scenario.name, axes, h_c, duration, bound.scenario.step_size, seed_values, float(threshold),
               float(travel_limit_deg), points, recommended, margins, list(sets), lay.isolator,
               {"executor": options.executor, "workers": res.info.get("workers"), "resumed": res.info.get("resumed", 0),
                "provenance": provenance(bound, seeds=seed_values)},
               extend=extend, no_edge=no_edge, travel_probability=float(travel_probability))
    if out is not None:
        try:
            # the scenario as given with the design's --set, on its own experiment (not the assessment's)
            base = (scenario if isinstance(scenario, BoundScenario) else prepare(scenario)).with_sets(sets).scenario
            d.paths = {**res.paths, **d.write(out, base)}
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write the design: {exc.strerror or exc}") from None
    return d

