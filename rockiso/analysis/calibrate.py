"""Calibration: fit named isolator parameters to the paper's four experiment amplitudes.

``calibrate`` fits parameters of the full mechanism (for example h, c, mu) by least squares on the
monolithic model (the harmonic experiment of ``rockiso.models.harmonic_experiment``, as ``rockiso
simulate`` runs it: a 3-period C2 ramp, ``periods`` periods, the amplitude is half the peak-to-peak of
phi over the last 5) to target amplitudes at the paper's
four experiments (T = 12 s and 3 s, 15 and 3 deg). ``calibrate_paper`` does it twice, separately:
to the paper's measured amplitudes and to its theoretical ones (``rockiso.analysis.paper.PAPER_EXPERIMENTS``).

The residual of a target is ln(model/target): relative, so that 0.26 deg and 7 deg weigh alike.
Parameters are searched inside bounds (``DEFAULT_BOUNDS``, or given); a fitted value at a bound means
the optimum lies outside the admitted range, so the fit is reported as *not physical*.

Each fit is written as an SSP parameter set (``<target>.ssv``, the scenario writer's format, name
"rockiso") and as a ready scenario folder ``calibrated-<target>/`` (the paper's T = 12 s, 15 deg
experiment with that parameter set bound to its isolator), so that ``rockiso run`` and every other
command can use it.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import qmc

from ..errors import RockisoError
from ..quantities import show_fitted
from ..models.qzs_params import IsolatorParameters
from ..models.validation import ParameterError
from ..files import atomic_write_files
from ..models.harmonic_experiment import MAX_RUN_PERIODS
from ..models.harmonic_experiment import harmonic_response
from ..models.qzs_dynamics import FullMechanism
from ..models.qzs_mechanism import critical_height
from ..models.validation import parameter_fields
from ..plots import calibration_figure
from ..plots import png
from ..run import load
from ..scenario import Connector, Parameter
from ..scenario import scenario_files
from ..workers import WorkerPool
from .paper import PAPER_EXPERIMENTS

__all__ = ["DEFAULT_BOUNDS", "CASES", "paper_targets", "amplitudes", "Fit", "SearchSpace", "SearchOptions",
           "multistart", "calibrate", "calibrate_paper", "Calibration"]

#: The paper's four experiments: (period [s], base amplitude [deg]).
CASES = ((12.0, 15.0), (12.0, 3.0), (3.0, 15.0), (3.0, 3.0))
#: Search ranges [SI] of the parameters one would fit; others need explicit bounds.
DEFAULT_BOUNDS = {
    "h": ("h_c", 0.1),       # m: from the critical height (below it the platform is unstable) down 100 mm
    "c": (0.0, 1000.0),      # N s/m
    "mu": (0.0, 0.01),       # bearing friction coefficients are of order 1e-3
    "c_t": (0.0, 10.0),      # N m s/rad
    "c_paper": (0.0, 100.0),  # N s/m
    "k": (0.0, 5000.0),      # N/m
    "m0": (1.0, 100.0),      # kg
}
#: a value within this fraction of its search range from a bound is "at the bound", measured where the
#: search runs (u in [0, 1] of :class:`SearchSpace`: 1e-3 of u is 5 um of h above h_c and 5e-7 of mu,
#: where a linear measure, 0.1 % of the bounds, took 0.1 mm of h and 1e-5 of mu for the bound)
AT_BOUND = 1e-3
#: The search runs on u = asinh((x - ref)/scale): evenly over decades of |x - ref| beyond ``scale``,
#: linear within it. For h the reference is the critical height h_c, where the natural frequency
#: sqrt(g m0 (h - h_c)/I_eff) changes fastest (T = 12 s and 3 s resonances lie 0.6 and 9.5 mm above
#: it); the damping and friction coefficients span decades from zero.
SEARCH_SCALE = {"h": ("h_c", 1e-3), "c": (0.0, 1.0), "mu": (0.0, 1e-4), "c_t": (0.0, 1e-3),
                "c_paper": (0.0, 0.1), "k": (0.0, 10.0), "m0": (0.0, 1.0)}


def paper_targets(which: str) -> dict[tuple[float, float], float]:
    """{(T, A): amplitude [deg]} of the paper: which = "experiment" or "theory"."""
    if which not in ("experiment", "theory"):
        raise RockisoError(f"--target {which!r}: valid is 'experiment', 'theory' or 'both'")
    i = 1 if which == "experiment" else 0
    return {case: PAPER_EXPERIMENTS[case][i] for case in CASES}


def _case_key(case) -> str:
    return f"T={case[0]:g}s A={case[1]:g}deg"


def _one(job) -> float:
    params, (T, A), periods = job
    return math.degrees(harmonic_response(FullMechanism(params), math.radians(A), T, periods=periods).amplitude)


def amplitudes(params: IsolatorParameters, cases=CASES, periods: int = 40, pool=None) -> list[float]:
    """Steady platform amplitudes [deg] of the full mechanism at the cases (T [s], A [deg])."""
    jobs = [(params, case, periods) for case in cases]
    return list(pool.map(_one, jobs)) if pool is not None else [_one(j) for j in jobs]


@dataclass
class Fit:
    """One calibration: what was fitted, to which numbers, how well."""

    name: str
    names: tuple[str, ...]
    targets: dict  # {(T, A): deg}
    start: dict
    values: dict
    bounds: dict
    fixed: dict
    model_start: list[float]  # deg, at the start values
    model: list[float]  # deg, at the fitted values
    success: bool
    message: str
    nfev: int
    periods: int
    wall_time: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def at_bound(self) -> list[str]:
        """The fitted parameters within :data:`AT_BOUND` of a bound on the search's [0, 1] scale."""
        u = SearchSpace.of(self.names, self.bounds, self.fixed).to_unit(self.values)
        return [n for n, x in zip(self.names, u) if x <= AT_BOUND or x >= 1.0 - AT_BOUND]

    @property
    def physical(self) -> bool:
        return not self.at_bound

    @property
    def residuals(self) -> list[float]:
        """ln(model/target) per case."""
        return [math.log(m / t) for m, t in zip(self.model, self.targets.values())]

    @property
    def rms_log_error(self) -> float:
        r = np.array(self.residuals)
        return float(np.sqrt(np.mean(r * r)))

    def params(self) -> IsolatorParameters:
        return IsolatorParameters(**{**self.fixed, **self.values})

    def ssv_values(self) -> dict:
        """The FMU parameter values of the fit (what the .ssv holds), fixed values included."""
        return {"use_rate_inputs": True, **self.fixed, **self.values}

    def summary(self) -> dict:
        bound_text = []
        for n in self.at_bound:
            lo, hi = self.bounds[n]
            side = "lower" if abs(self.values[n] - lo) <= abs(self.values[n] - hi) else "upper"
            bound_text.append(f"{n} = {self.values[n]:.6g} at its {side} bound ({lo:g}..{hi:g})")
        return {
            "target": self.name,
            "fitted": {n: {"value": self.values[n], "start": self.start[n], "bounds": list(self.bounds[n]),
                           "at_bound": n in self.at_bound} for n in self.names},
            "fixed": self.fixed,
            "cases": [{"case": _case_key(c), "period_s": c[0], "amplitude_in_deg": c[1], "target_deg": t,
                       "model_deg": m, "start_model_deg": m0, "residual_deg": m - t, "log_residual": math.log(m / t)}
                      for c, t, m, m0 in zip(self.targets, self.targets.values(), self.model, self.model_start)],
            "rms_log_error": self.rms_log_error,
            "physical": self.physical,
            "not_physical_because": bound_text,
            "success": self.success, "message": self.message, "nfev": self.nfev, "periods": self.periods,
            "wall_time_s": self.wall_time,
            "search": self.info,
        }

    def markdown(self) -> str:
        j = self.summary()
        fitted = ", ".join(show_fitted(n, v["value"]) for n, v in j["fitted"].items())
        lines = [f"fit to the paper's {self.name} amplitudes: {fitted} ({self.nfev} evaluations, "
                 f"rms log error {self.rms_log_error:.3f}, i.e. x{math.exp(self.rms_log_error):.3f})"]
        lines.append(f"  {'case':18s} {'target [deg]':>12s} {'fitted [deg]':>12s} {'residual':>10s} "
                     f"{'start [deg]':>12s}")
        for c in j["cases"]:
            lines.append(f"  {c['case']:18s} {c['target_deg']:12.3f} {c['model_deg']:12.3f} "
                         f"{100 * (math.exp(c['log_residual']) - 1):+9.1f} % {c['start_model_deg']:12.3f}")
        lines.append("  " + ("physical: no parameter at a bound" if self.physical else
                             "NOT PHYSICAL: " + "; ".join(j["not_physical_because"])))
        sp = self.info.get("spread")
        if sp:
            ranges = ", ".join(f"{show_fitted(n, lo)} .. {show_fitted(n, hi).split(' = ', 1)[1]}"
                               for n, (lo, hi) in sp["values"].items())
            lines.append(f"  search: {self.info['samples']} points (scrambled Sobol, seed {self.info['seed']}), then "
                         f"{sp['starts']} local fits: rms log errors "
                         + ", ".join(f"{e:.3f}" for e in sp["rms_log_error"]["all"])
                         + f" ({sp['distinct_optima']} distinct optim{'um' if sp['distinct_optima'] == 1 else 'a'}; "
                           f"{ranges})")
        return "\n".join(lines)


def _check(names, bounds, start, fixed) -> tuple[tuple[str, ...], dict, dict]:
    specs = {f.name: f for f in parameter_fields(IsolatorParameters)}
    names = tuple(names)
    if not names:
        raise RockisoError("--params: give at least one parameter to fit, e.g. --params h,c,mu")
    if len(set(names)) != len(names):
        raise RockisoError(f"--params {','.join(names)}: a parameter is named twice")
    b = {}
    for n in names:
        if n not in specs:
            raise RockisoError(f"--params: '{n}' is not an isolator parameter; valid are "
                               f"{', '.join(specs)}")
        if n in fixed:
            raise RockisoError(f"--params {n} and --set isolator.{n}: a parameter is fitted or fixed, not both")
        if bounds and n in bounds:
            lo, hi = bounds[n]
        elif n in DEFAULT_BOUNDS:
            lo, hi = DEFAULT_BOUNDS[n]
            if lo == "h_c":
                lo = critical_height(IsolatorParameters(**fixed))
                hi = lo + hi
        else:
            m = specs[n].metadata
            if m["lo"] is None or m["hi"] is None:
                raise RockisoError(f"--params {n}: no default search range for {n}; give one with "
                                   f"--bounds {n}=LO:HI")
            lo, hi = m["lo"], m["hi"]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise RockisoError(f"--bounds {n}={lo}:{hi}: valid is finite LO < HI")
        b[n] = (float(lo), float(hi))
    for n in (bounds or {}):
        if n not in names:
            raise RockisoError(f"--bounds {n}: {n} is not fitted (--params {','.join(names)})")
    defaults = IsolatorParameters(**fixed)
    s = {}
    for n in names:
        v = float(start[n]) if start and n in start else float(getattr(defaults, n))
        lo, hi = b[n]
        if not lo <= v <= hi:
            raise RockisoError(f"the start value {n} = {v:g} lies outside its bounds {lo:g}..{hi:g}: "
                               f"widen --bounds {n}=LO:HI")
        s[n] = v
    return names, b, s


@dataclass(frozen=True)
class SearchSpace:
    """The box the search runs in: the fitted parameters ``names`` inside their ``bounds``, each
    mapped onto u in [0, 1] through u ~ asinh((x - ref)/scale) (:data:`SEARCH_SCALE`: evenly over
    decades of |x - ref| beyond ``scale``, linear within it; linear over the bounds where no scale is
    known)."""

    names: tuple[str, ...]
    bounds: dict  # name -> (lo, hi)
    ref: np.ndarray
    scale: np.ndarray  # 0: linear

    @classmethod
    def of(cls, names, bounds: dict, fixed: dict) -> "SearchSpace":
        refs, scales = [], []
        for n in names:
            ref, scale = SEARCH_SCALE.get(n, (None, None))
            if ref == "h_c":
                ref = critical_height(IsolatorParameters(**fixed))
            if ref is None:  # no known scale: linear over the bounds
                ref, scale = 0.5 * (bounds[n][0] + bounds[n][1]), 0.0
            refs.append(float(ref))
            scales.append(float(scale))
        return cls(tuple(names), dict(bounds), np.array(refs), np.array(scales))

    @property
    def dimension(self) -> int:
        return len(self.names)

    def _lo_hi(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([self.bounds[n][0] for n in self.names]),
                np.array([self.bounds[n][1] for n in self.names]))

    def _warp(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        log_like = self.scale > 0
        return np.where(log_like, np.arcsinh((x - self.ref) / np.where(log_like, self.scale, 1.0)),
                        x - self.ref)

    def _unwarp(self, v) -> np.ndarray:
        log_like = self.scale > 0
        return np.where(log_like, self.ref + np.where(log_like, self.scale, 1.0) * np.sinh(v), self.ref + v)

    def to_unit(self, values: dict) -> np.ndarray:
        """u in [0, 1]^k of the parameter values ``values`` {name: SI}."""
        lo, hi = (self._warp(b) for b in self._lo_hi())
        return (self._warp([values[n] for n in self.names]) - lo) / (hi - lo)

    def to_values(self, u) -> dict:
        """The parameter values {name: SI} at ``u`` (inside the bounds)."""
        lo_x, hi_x = self._lo_hi()
        lo, hi = self._warp(lo_x), self._warp(hi_x)
        x = np.clip(self._unwarp(lo + (hi - lo) * np.asarray(u)), lo_x, hi_x)
        return dict(zip(self.names, x.tolist()))


class _Residuals:
    """ln(model/target) of the cases as a function of u (see :class:`SearchSpace`), counting its
    evaluations (``count``) and reporting each to ``progress(count, rms, stage)``, ``stage`` what the
    search is at ("sample 12 of 65", "local fit 2 of 4"; set by :func:`multistart`)."""

    def __init__(self, space: SearchSpace, targets: dict, fixed: dict, periods: int, pool, progress):
        self.space, self.fixed, self.periods, self.pool, self.progress = space, fixed, periods, pool, progress
        self.stage = ""
        self.cases = list(targets)
        self.y = np.array([float(targets[c]) for c in self.cases])
        self.count = 0

    def model_at(self, u) -> np.ndarray:
        """The model's amplitudes [deg] at ``u`` (NaN where the parameters are not physical)."""
        try:
            p = IsolatorParameters(**self.fixed, **self.space.to_values(u))
        except ParameterError:
            return np.full(len(self.cases), np.nan)
        return np.array(amplitudes(p, self.cases, self.periods, self.pool))

    def __call__(self, u) -> np.ndarray:
        r = np.log(self.model_at(u) / self.y)
        self.count += 1
        if not np.all(np.isfinite(r)):
            r = np.where(np.isfinite(r), r, 10.0)  # a failed or non-physical point: far off
        if self.progress is not None:
            self.progress(self.count, float(np.sqrt(np.mean(r * r))), self.stage)
        return r


@dataclass(frozen=True)
class SearchOptions:
    """How the calibration searches: a global stage, then local fits (see :func:`multistart`)."""

    #: points of the scrambled Sobol sample of the box (None: 2^m >= 16 per fitted parameter)
    samples: int | None = None
    #: local least-squares fits, from the best sampled points that lie apart (the start values first
    #: among the candidates)
    starts: int = 4
    #: the Sobol sample's scrambling seed: the same seed, the same search and the same fit
    seed: int = 12345
    #: periods simulated per experiment (the last 5 measured)
    periods: int = 40
    #: processes for the cases of an evaluation (1: here)
    workers: int = 1

    def __post_init__(self) -> None:
        if self.samples is not None and not (isinstance(self.samples, int) and 1 <= self.samples <= MAX_SAMPLES):
            raise RockisoError(f"--samples = {self.samples!r} is out of range: valid is a whole number 1 <= N <= "
                               f"{MAX_SAMPLES}")
        if not (isinstance(self.starts, int) and 1 <= self.starts <= MAX_STARTS):
            raise RockisoError(f"--starts = {self.starts!r} is out of range: valid is a whole number 1 <= N <= "
                               f"{MAX_STARTS}")
        if isinstance(self.seed, bool) or not (isinstance(self.seed, int) and 0 <= self.seed <= 2 ** 32 - 1):
            raise RockisoError(f"--seed = {self.seed!r} is out of range: valid is a whole number 0 <= N <= "
                               f"{2 ** 32 - 1}")
        if isinstance(self.periods, bool) or not (isinstance(self.periods, int) and 8 <= self.periods <= MAX_RUN_PERIODS):
            raise RockisoError(f"--periods = {self.periods!r} is out of range: valid is 8 <= periods <= "
                               f"{MAX_RUN_PERIODS} (3 ramp periods, then the last 5 measured; at most the "
                               f"monolithic run's limit)")
        if isinstance(self.workers, bool) or not (isinstance(self.workers, int) and 1 <= self.workers <= MAX_WORKERS):
            raise RockisoError(f"--workers = {self.workers!r} is out of range: valid is a whole number 1 <= N <= "
                               f"{MAX_WORKERS} (processes for the four experiments)")

    def sample_size(self, dimension: int) -> int:
        return self.samples or 2 ** max(4, math.ceil(math.log2(16 * dimension)))


#: the most Sobol points, local fits and worker processes a calibration takes
MAX_SAMPLES, MAX_STARTS, MAX_WORKERS = 4096, 64, 64
#: sampled points closer than this (the largest coordinate difference on [0, 1]^k) count as one start
START_SEPARATION = 0.1
#: local optima closer than this (on [0, 1]^k) count as one optimum
SAME_OPTIMUM = 1e-3


def _distinct(points: np.ndarray, order, count: int, separation: float) -> list[int]:
    """The first ``count`` indices of ``order`` whose points lie ``separation`` apart (max norm)."""
    chosen: list[int] = []
    for i in order:
        if all(np.max(np.abs(points[i] - points[j])) >= separation for j in chosen):
            chosen.append(int(i))
            if len(chosen) == count:
                break
    return chosen


def _set_stage(residual, text: str) -> None:
    if hasattr(residual, "stage"):
        residual.stage = text


def multistart(residual, space: SearchSpace, u0, options: SearchOptions | None = None) -> dict:
    """Least squares of ``residual(u)`` over [0, 1]^k in two stages. Global: ``u0`` and a scrambled
    Sobol sample of the box (``options.samples`` points, seeded) are evaluated. Local: trust-region
    least squares (scipy) from the ``options.starts`` best of them that lie :data:`START_SEPARATION`
    apart (so that the fits start in different basins, not twice in one). The amplitudes are far from
    monotonic in the parameters (a resonance crosses the 3-12 s band as h leaves h_c), so a local
    search from one point stalls. Returns ``solution`` (the best scipy OptimizeResult), ``samples``
    (points evaluated, u0 included), ``local_searches`` (start, values, nfev, rms log error of each,
    best first) and ``spread`` (of the local optima: their rms log errors, each parameter's range, how
    many distinct optima)."""
    o = options or SearchOptions()
    k = space.dimension
    n = o.sample_size(k)
    pts = np.vstack([u0, qmc.Sobol(k, scramble=True, seed=o.seed).random(n)])
    costs = []
    for j, u in enumerate(pts):
        _set_stage(residual, f"sample {j + 1} of {len(pts)}")
        r = residual(u)
        costs.append(float(np.sum(r * r)))
    costs = np.array(costs)
    order = np.argsort(costs, kind="stable")
    best, local = None, []
    chosen = _distinct(pts, order, o.starts, START_SEPARATION)
    for j, i in enumerate(chosen):
        _set_stage(residual, f"local fit {j + 1} of {len(chosen)}")
        sol = least_squares(residual, pts[i], bounds=(np.zeros(k), np.ones(k)), method="trf",
                            diff_step=1e-3, x_scale=1.0, xtol=1e-8, ftol=1e-10, gtol=1e-10, max_nfev=100)
        local.append({"start": space.to_values(pts[i]), "start_rms_log_error": float(np.sqrt(costs[i] / len(sol.fun))),
                      "nfev": int(sol.nfev), "values": space.to_values(sol.x), "u": sol.x.tolist(),
                      "rms_log_error": float(np.sqrt(2.0 * sol.cost / len(sol.fun)))})
        if best is None or sol.cost < best.cost:
            best = sol
    local.sort(key=lambda d: d["rms_log_error"])
    return {"solution": best, "samples": len(pts), "local_searches": local, "spread": _spread(local, space)}


def _spread(local: list[dict], space: SearchSpace) -> dict:
    """How far the local optima lie apart: their rms log errors, each parameter's range over them and
    the number of distinct optima (closer than :data:`SAME_OPTIMUM` on [0, 1]^k count as one)."""
    errs = [d["rms_log_error"] for d in local]
    distinct: list[np.ndarray] = []
    for d in local:
        u = np.asarray(d["u"])
        if all(np.max(np.abs(u - v)) >= SAME_OPTIMUM for v in distinct):
            distinct.append(u)
    return {"starts": len(local), "distinct_optima": len(distinct),
            "rms_log_error": {"best": min(errs), "worst": max(errs), "all": errs},
            "values": {n: [min(d["values"][n] for d in local), max(d["values"][n] for d in local)]
                       for n in space.names}}


def calibrate(targets: dict, names=("h", "c", "mu"), *, bounds: dict | None = None,
              start: dict | None = None, fixed: dict | None = None, name: str = "",
              options: SearchOptions | None = None, progress=None) -> Fit:
    """Least squares of ln(model/target) over ``targets`` {(T [s], A [deg]): amplitude [deg]}.

    ``names``: IsolatorParameters fields to fit, inside ``bounds`` {name: (lo, hi)} (default
    ``DEFAULT_BOUNDS``), from ``start`` (default: the parameters' defaults); ``fixed`` other
    IsolatorParameters values; ``options`` the search (:class:`SearchOptions`: the Sobol sample and
    its seed, the local fits, the periods per experiment, the worker processes: ``workers`` > 1 runs
    the cases of an evaluation in parallel processes, rockiso.workers). The search: :func:`multistart`
    over the :class:`SearchSpace`. ``progress(n_evaluations, rms_log_error, stage)`` after each
    evaluation (``stage``: "sample 12 of 65", "local fit 2 of 4")."""
    o = options or SearchOptions()
    fixed = dict(fixed or {})
    try:
        IsolatorParameters(**fixed)
    except ParameterError as exc:
        raise RockisoError(f"--set isolator.{exc.name}: {exc}") from None
    names, b, s = _check(names, bounds, start, fixed)
    y = [float(targets[c]) for c in targets]
    if not all(math.isfinite(v) and v > 0 for v in y):
        raise RockisoError(f"target amplitudes {y}: valid are positive numbers of degrees")
    space = SearchSpace.of(names, b, fixed)
    t0 = time.perf_counter()
    pool = None
    if o.workers > 1:
        pool = WorkerPool(o.workers, name="rockiso-calibrate-worker")
    try:
        residual = _Residuals(space, targets, fixed, o.periods, pool, progress)
        u0 = space.to_unit(s)
        model_start = residual.model_at(u0)
        search = multistart(residual, space, u0, o)
        sol = search["solution"]
        model = residual.model_at(sol.x)
    except BaseException:
        if pool is not None:
            pool.close(kill=True)
        raise
    if pool is not None:
        pool.close()
    return Fit(name=name, names=names, targets=dict(zip(residual.cases, y)), start=s,
               values=space.to_values(sol.x), bounds=b, fixed=fixed, model_start=model_start.tolist(),
               model=model.tolist(), success=bool(sol.success), message=str(sol.message), nfev=residual.count,
               periods=o.periods, wall_time=time.perf_counter() - t0,
               info={"method": "scrambled Sobol sample, then trust-region least squares from its best "
                               "points that lie apart", "seed": o.seed, "samples": search["samples"],
                     "starts": len(search["local_searches"]), "spread": search["spread"],
                     "local_searches": [{k: v for k, v in d.items() if k != "u"}
                                        for d in search["local_searches"]]})


def calibrate_paper(names=("h", "c", "mu"), which=("experiment", "theory"), **kw) -> "Calibration":
    """One fit per set of the paper's numbers, each from the same start."""
    return Calibration({w: calibrate(paper_targets(w), names, name=w, **kw) for w in which})


# ------------------------------------------------------------------------------------ files

def _scenario_for(fit: Fit):
    """The paper's T = 12 s, 15 deg scenario with the fit bound to its isolator."""
    scn = load("paper-T12-A15").copy()
    scn.name = f"calibrated-{fit.name}"
    fitted = ", ".join(f"{n} = {fit.values[n]:.6g}" for n in fit.names)
    scn.description = (f"paper-T12-A15 with the isolator calibrated to the paper's {fit.name} amplitudes "
                       f"by 'rockiso calibrate' ({fitted}; rms log error {fit.rms_log_error:.3f}"
                       f"{'' if fit.physical else '; NOT PHYSICAL: a parameter at a bound'})")
    iso = scn.component("isolator")
    for n, v in fit.ssv_values().items():
        typ = "Boolean" if isinstance(v, bool) else "Real"
        iso.parameters[n] = Parameter(n, typ, v if typ == "Boolean" else float(v))
        if iso.connector(n) is None:
            iso.connectors.append(Connector(n, "parameter", typ))
    iso.parameter_file = "resources/isolator.ssv"
    return scn


@dataclass
class Calibration:
    """The result of ``rockiso calibrate``: a :class:`Fit` per target (the protocol of
    rockiso.results.CommandResult)."""

    fits: dict[str, Fit]

    def summary(self) -> dict:
        return {name: fit.summary() for name, fit in self.fits.items()}

    def markdown(self) -> str:
        return "\n".join(fit.markdown() + "\n  as --set: " + " ".join(f"--set isolator.{n}={v!r}"
                                                                     for n, v in fit.values.items())
                         for fit in self.fits.values())

    def plot(self):
        return calibration_figure(self.fits)

    def files(self) -> dict[str, bytes]:
        """{relative path: bytes}: <target>.ssv and calibrated-<target>/ per fit, calibration.json,
        calibration.md and calibration.png."""
        files: dict[str, bytes] = {}
        for name, fit in self.fits.items():
            scn_files = scenario_files(_scenario_for(fit))
            files[f"{name}.ssv"] = scn_files["resources/isolator.ssv"]
            for rel, data in scn_files.items():
                files[f"calibrated-{name}/{rel}"] = data
        report = {name: {**fit.summary(), "ssv": f"{name}.ssv", "scenario": f"calibrated-{name}"}
                  for name, fit in self.fits.items()}
        files["calibration.json"] = (json.dumps(report, indent=2, allow_nan=False) + "\n").encode()
        files["calibration.md"] = ("# Calibration to the paper's experiments\n\n" + "\n\n".join(
            "```\n" + fit.markdown() + "\n```" for fit in self.fits.values()) + "\n").encode()
        files["calibration.png"] = png(self.plot())
        return files

    def write(self, out) -> dict[str, Path]:
        """:meth:`files` into ``out``, all files together (atomically)."""
        return atomic_write_files(out, self.files())


