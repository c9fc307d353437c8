"""``rockiso assess``: the isolator's performance over a whole sea state, as offshore practice states it.

One sea state is a stationary process; one run of it is one realisation, and a 10-minute figure of
this isolator is not a 3-hour one (docs/physics.md, "The slow drift"). An assessment runs the
scenario for ``duration`` (default 3 h) with ``seeds`` independent sea realisations (the SeaWave's
``seed``: the scenario's own, then the next ones) on the sweep machinery (local worker processes or
Dask; resumable: ``sweep.csv`` is kept seed by seed), and summarises them:

- per platform angle (``isolator.phi``, ``sensor.phi_measured``), the distribution over the seeds of
  the rms reduction ``1 - rms(phi)/rms(theta)`` over the second half of the run (``rockiso run``'s
  ``rms_reduction``, for the full duration) and over the first 600 s's second half (what a 10-minute
  ``rockiso run`` reports): median, P10, P90;
- the maximum |psi| and |phi| per seed (median, P90) and the most probable maximum in ``duration``
  from a Gumbel fit to block maxima (``models/ensemble_stats.py``: method, standard error);
- the drift fraction: the share of phi's variance below the sea's band, median over the seeds;
- the short-term statistics of deck and payload (:mod:`rockiso.analysis.short_term_figures`): for
  theta, phi, psi and phi_ddot the rms, the significant amplitude, the zero-up-crossing period and
  the most probable maximum over ``duration``, and the payload rigidly mounted (phi = theta) in
  the same terms;
- the sensitivity: the first seed run twice, with phi0 1e-9 rad apart: how long the two agree (phi
  within a tenth of theta's rms);
- a verdict, one of ``holds``, ``degrades``, ``drifts`` (:func:`verdict`).

Each case's figures are computed in its worker as the rows stream by (:class:`AssessSink`: no
results.csv, memory independent of the duration).
"""
from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..binding import BoundScenario
from ..engines.common import RowSink
from ..errors import RockisoError
from ..files import atomic_write_files, json_bytes
from ..provenance import provenance
from ..models.ensemble_stats import band_edge, drift_fraction, gumbel_mpm, percentiles, welch_psd
from ..models.xsd_numbers import INT32_MAX, parse_double
from ..plots import assess_figure, png
from ..quantities import is_platform_angle
from ..run import apply_sets, check_isolator_cost, prepare, run_bound
from ..scenario import parse_value
from ..scenario.model import MAX_STEPS
from ..sweep.cases import MAX_CASES, SweepAxis
from ..sweep.options import BatchOptions
from ..sweep.runner import run_sweep
from . import short_term_figures

__all__ = ["AssessSink", "Assessment", "assess", "assess_case", "verdict", "parse_duration", "check_runs",
           "check_some_ran",
           "DEFAULT_DURATION", "DEFAULT_SEEDS", "DEFAULT_STEP", "SHORT_DURATION", "PERTURBATION",
           "Ensemble", "prepare_assessment", "EV_BLOCKS", "CURVE_POINTS", "SPECTRUM_BANDS", "DRIFT_LIMIT",
           "DEFAULT_TRAVEL_LIMIT_DEG"]

#: s: one short-term sea state, as offshore practice takes it (DNV-RP-C205: 3 h).
DEFAULT_DURATION = 3 * 3600.0
#: Sea realisations. Ten: P10 and P90 then lie between the two lowest and the two highest seeds'
#: figures rather than beyond them, and the median's standard error is about 0.4 of the seeds' spread
#: (sqrt(pi/2)/sqrt(10) sigma): a design that holds spreads by a point or less (docs/physics.md), so
#: its median is stable to a fraction of a point; a drifting one spreads by tens of points, which the
#: P10/P90 then show.
DEFAULT_SEEDS = 10
#: s: the communication step of an assessment, ten times the scenarios' 10 ms. Measured on the designed
#: sea-state-5 (seed 5, 30 min): the reduction at 0.1 s is 61.31510 %, at 0.05 s 61.31516 %, max |psi|
#: 33.8853 deg at both; over 3 h (docs/performance.md) phi at 0.1 s is within 3.9e-7 rad of
#: a 10 ms run. Ten 3-hour seeds then take minutes on two cores (benchmarks/README.md).
DEFAULT_STEP = 0.1
#: s: the duration of the "10-minute" figure (the sea-state scenarios' own stop time).
SHORT_DURATION = 600.0
#: rad: the initial phi offset of the sensitivity pair.
PERTURBATION = 1e-9
#: The pair agrees while |phi_a - phi_b| stays below this fraction of theta's rms.
AGREE_FRACTION = 0.1
#: Blocks per run for the extreme-value fit; points of the reduction-over-time curve; spectrum bands.
EV_BLOCKS = 10
CURVE_POINTS = 24
SPECTRUM_BANDS = np.geomspace(1e-3, 1.0, 31)  # Hz, band edges of the figures' spectra
#: Drift fraction from which a run "drifts": most of phi's variance below the sea's band.
DRIFT_LIMIT = 0.5
#: Reduction points the full duration may lose against the 10-minute figure and still "hold".
DEGRADE_POINTS = 0.05
#: deg: the mechanism's travel the maximum |psi| is held against (the assessment's and the design's
#: default; the paper's Fig. 2 mechanism folds near 45 deg of relative rotation).
DEFAULT_TRAVEL_LIMIT_DEG = 45.0
#: Hz: the rate the slow figures (spectra, the sensitivity pair) are kept at, as 0.5 s means.
SLOW_RATE = 2.0
VERDICT_RULES = (f"drifts: the median drift fraction >= {DRIFT_LIMIT:g}; degrades: else, the full-duration "
                 f"median reduction more than {100 * DEGRADE_POINTS:g} points below the 10-minute one, or its "
                 f"P10 below 0; holds: otherwise")

_DURATION = re.compile(r"^[ \t\r\n]*([0-9.eE+-]+)[ \t\r\n]*(s|min|h)?[ \t\r\n]*$", re.ASCII)


def parse_duration(text: str | float, option: str = "--duration") -> float:
    """Seconds from ``10800``, ``10800s``, ``180min`` or ``3h``."""
    if isinstance(text, (int, float)):
        value = float(text)
    else:
        m = _DURATION.match(str(text))
        try:
            value = parse_double(m.group(1)) * {"s": 1.0, None: 1.0, "min": 60.0, "h": 3600.0}[m.group(2)]
        except (AttributeError, ValueError):
            raise RockisoError(f"{option} {text!r}: valid is a number of seconds, or with a unit: "
                               f"10800, 180min, 3h") from None
    if not (math.isfinite(value) and value > 0):
        raise RockisoError(f"{option} {text!r}: valid is a positive duration, e.g. 3h")
    return value


# ------------------------------------------------------------------------------- the per-run sink

class AssessSink(RowSink):
    """The figures of one run, accumulated from its rows as they stream by (a RowSink: ``begin``,
    ``write``, ``end``): sums of squares per 10 s block and for the steady windows, the maxima per
    extreme-value block, and 0.5 s means of theta and phi (for the spectra and the sensitivity)."""

    BLOCK = 10.0  # s

    def __init__(self, t0: float, t_end: float, theta: str, phi: str, psi: str,
                 platform: list[str], short_term: short_term_figures.ShortTermFigures | None = None):
        self.t0, self.t_end = float(t0), float(t_end)
        self.short_term = short_term  # the short-term statistics, streamed beside
        self.T = self.t_end - self.t0
        self.names = dict(theta=theta, phi=phi, psi=psi)
        self.platform = list(platform)
        self.n_blocks = max(1, math.ceil(self.T / self.BLOCK))
        self.n_slow = max(1, math.ceil(self.T * SLOW_RATE) + 1)
        npl = len(self.platform)
        self.sq = np.zeros((self.n_blocks, 1 + npl))  # theta^2, then each platform angle^2
        self.count = np.zeros(self.n_blocks)
        self.steady = np.zeros(1 + npl)
        self.steady_n = 0
        self.short = np.zeros(1 + npl)
        self.short_n = 0
        self.ev_psi = np.zeros(EV_BLOCKS)
        self.ev_phi = np.zeros(EV_BLOCKS)
        self.slow_sum = np.zeros((2, self.n_slow))
        self.slow_n = np.zeros(self.n_slow)
        self.n = 0

    def begin(self, columns: list[str], n_rows: int) -> None:
        try:
            self.i_theta = columns.index(self.names["theta"])
            self.i_phi = columns.index(self.names["phi"])
            self.i_psi = columns.index(self.names["psi"])
            self.i_plat = [columns.index(c) for c in self.platform]
        except ValueError as exc:  # pragma: no cover - checked before the run
            raise RockisoError(f"assess: the run has no column {exc}") from None
        if self.short_term is not None:
            self.short_term.begin(columns)

    def write(self, rows: np.ndarray) -> None:
        t = rows[:, 0] - self.t0
        th = rows[:, self.i_theta]
        sq = np.column_stack([th] + [rows[:, i] for i in self.i_plat]) ** 2
        b = np.minimum((t / self.BLOCK).astype(np.int64), self.n_blocks - 1)
        for j in range(sq.shape[1]):
            self.sq[:, j] += np.bincount(b, sq[:, j], minlength=self.n_blocks)
        self.count += np.bincount(b, minlength=self.n_blocks)
        st = t >= 0.5 * self.T
        self.steady += sq[st].sum(axis=0)
        self.steady_n += int(st.sum())
        short_end = min(SHORT_DURATION, self.T)
        sh = (t >= 0.5 * short_end) & (t <= short_end + 1e-9)
        self.short += sq[sh].sum(axis=0)
        self.short_n += int(sh.sum())
        e = np.minimum((t / self.T * EV_BLOCKS).astype(np.int64), EV_BLOCKS - 1)
        np.maximum.at(self.ev_psi, e, np.abs(rows[:, self.i_psi]))
        np.maximum.at(self.ev_phi, e, np.abs(rows[:, self.i_phi]))
        d = np.minimum((t * SLOW_RATE).astype(np.int64), self.n_slow - 1)
        self.slow_sum[0] += np.bincount(d, th, minlength=self.n_slow)
        self.slow_sum[1] += np.bincount(d, rows[:, self.i_phi], minlength=self.n_slow)
        self.slow_n += np.bincount(d, minlength=self.n_slow)
        self.n += len(rows)
        if self.short_term is not None:
            self.short_term.write(rows)

    def end(self) -> None:
        pass

    # ------------------------------------------------------------------------------------ read
    def slow(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, theta, phi) as 0.5 s means (bins without rows dropped)."""
        ok = self.slow_n > 0
        t = (np.arange(self.n_slow) + 0.5) / SLOW_RATE
        return t[ok], self.slow_sum[0, ok] / self.slow_n[ok], self.slow_sum[1, ok] / self.slow_n[ok]

    def theta_rms(self) -> float:
        return math.sqrt(self.steady[0] / self.steady_n) if self.steady_n else float("nan")

    def figures(self) -> dict[str, float]:
        """The run's figures as one flat row (floats; angles in rad)."""
        row: dict[str, float] = {}
        for j, name in enumerate(self.platform, start=1):
            row[f"{name}:reduction"] = _reduction(self.steady[j], self.steady[0])
            row[f"{name}:reduction_short"] = _reduction(self.short[j], self.short[0])
        # the reduction curve: at t_k, the reduction over [t_k/2, t_k] from the 10 s blocks
        # (blocks [lo, hi): block j holds lo <= t/BLOCK < j + 1; the last row, t = T, is in the last)
        csq = np.vstack([np.zeros((1, self.sq.shape[1])), np.cumsum(self.sq, axis=0)])
        for k in range(1, CURVE_POINTS + 1):
            tk = self.T * k / CURVE_POINTS
            hi = min(self.n_blocks, math.ceil(tk / self.BLOCK - 1e-9))
            lo = min(hi - 1, math.ceil(0.5 * tk / self.BLOCK - 1e-9))
            part = csq[hi] - csq[max(lo, 0)]
            row[f"curve_{k:02d}"] = _reduction(part[1], part[0])
        row["max_psi"] = float(self.ev_psi.max())
        row["max_phi"] = float(self.ev_phi.max())
        for i in range(EV_BLOCKS):
            row[f"psi_block_max_{i:02d}"] = float(self.ev_psi[i])
            row[f"phi_block_max_{i:02d}"] = float(self.ev_phi[i])
        t, th, ph = self.slow()
        st = t >= 0.5 * self.T
        if st.sum() >= 16:
            f, p_th = welch_psd(th[st], SLOW_RATE)
            _, p_ph = welch_psd(ph[st], SLOW_RATE)
            row["drift_fraction"] = drift_fraction(f, p_th, p_ph)
            row["band_edge_hz"] = band_edge(f, p_th)
            for j in range(len(SPECTRUM_BANDS) - 1):
                lo, hi = SPECTRUM_BANDS[j], SPECTRUM_BANDS[j + 1]
                sel = (f >= lo) & (f < hi)
                # a band narrower than the Welch resolution holds no bin: the PSD interpolated at its
                # centre instead (a finite figure, so that sweep.csv's row counts as complete on resume)
                centre = math.sqrt(lo * hi) if lo > 0 else 0.5 * hi
                row[f"psd_theta_{j:02d}"] = float(p_th[sel].mean()) if sel.any() else float(np.interp(centre, f, p_th))
                row[f"psd_phi_{j:02d}"] = float(p_ph[sel].mean()) if sel.any() else float(np.interp(centre, f, p_ph))
        else:
            row["drift_fraction"] = float("nan")
            row["band_edge_hz"] = float("nan")
        if self.short_term is not None:
            row.update(self.short_term.figures())
        return row


def _reduction(sq_out: float, sq_ref: float) -> float:
    return float(1.0 - math.sqrt(sq_out / sq_ref)) if sq_ref > 0 else float("nan")


# ------------------------------------------------------------------------------ the worker side

@dataclass(frozen=True)
class _Layout:
    """Which columns an assessment reads, and the sea's component."""

    theta: str
    phi: str
    psi: str
    platform: list[str]
    wave: str
    isolator: str


def layout(bound) -> _Layout:
    """The columns of ``bound`` an assessment needs, or RockisoError saying what is missing."""
    ref = bound.base_angle_output()
    name = bound.scenario.name
    if ref is None:
        raise RockisoError(f"scenario '{name}': no output feeds an isolator's theta input: nothing to assess")
    wave = ref.split(".", 1)[0]
    iso = None
    for c in bound.scenario.connections:
        if f"{c.start_element}.{c.start_connector}" == ref and c.end_connector == "theta":
            iso = c.end_element
            break
    bc = bound.component(iso)
    outs = {v.name for v in bc.outputs()}
    if not {"phi", "psi"} <= outs:
        raise RockisoError(f"scenario '{name}': component '{iso}' has no outputs phi and psi: an assessment "
                           f"needs the QzsIsolator")
    if "seed" not in bound.component(wave).variables:
        raise RockisoError(f"scenario '{name}': component '{wave}' (feeding {iso}.theta) has no parameter "
                           f"'seed': an assessment needs a random sea (SeaWave, mode 3)")
    platform = [f"{c.name}.{v.name}" for c in bound.components for v in c.outputs()
                if v.type == "Real" and is_platform_angle(f"{c.name}.{v.name}")]
    return _Layout(ref, f"{iso}.phi", f"{iso}.psi", platform, wave, iso)


def run_figures(bound) -> AssessSink:
    """Run ``bound`` (one seed) into an :class:`AssessSink`: the figures of one assessment run."""
    lay = layout(bound)
    scn = bound.scenario
    t_end = scn.start_time + scn.n_steps * scn.step_size
    columns, derive_from = short_term_figures.signal_columns(bound, lay)
    sink = AssessSink(scn.start_time, t_end, lay.theta, lay.phi, lay.psi, lay.platform,
                      short_term_figures.ShortTermFigures(scn.start_time, t_end, columns, derive_from,
                                                          short_term_figures.stop_column(bound, lay)))
    run_bound(bound, sink=sink)
    return sink


def parameter_value(bound, component: str, name: str):
    """The value ``component.name`` has in ``bound``: the scenario's (or --set's), else the FMU's start."""
    bc = bound.component(component)
    p = bc.component.parameters.get(name)
    if p is not None:
        return p.value
    v = bc.variables[name]
    return parse_value(v.type, v.start) if v.start is not None else None


def assess_case(scenario: BoundScenario, sets: list[str]) -> dict[str, float]:
    """One case of an assessment (in a worker; the sweep's case function): the figures of one seed's
    run of ``scenario`` (bound once per worker process) with the case's ``sets``. A case whose sets
    give the isolator a ``phi0`` :data:`PERTURBATION` away from the scenario's is the sensitivity
    pair: it runs the seed unperturbed (its figures are the seed's) and perturbed, and adds
    ``agree_time`` (s: how long the two phi agree) and ``pair_max_difference`` (rad)."""
    bound = scenario.with_sets(sets)
    lay = layout(bound)
    base = scenario.with_sets([s for s in sets if not s.startswith(f"{lay.isolator}.phi0=")])
    phi0 = float(parameter_value(base, lay.isolator, "phi0") or 0.0)
    perturbed = float(parameter_value(bound, lay.isolator, "phi0") or 0.0) != phi0
    main = run_figures(base)
    row = main.figures()
    row["pair"] = 0.0
    if perturbed:
        other = run_figures(bound)
        t, _, a = main.slow()
        _, _, b = other.slow()
        diff = np.abs(a - b)
        limit = AGREE_FRACTION * main.theta_rms()
        over = np.flatnonzero(diff > limit)
        row["pair"] = 1.0
        row["agree_time"] = float(t[over[0]] if len(over) else main.T)
        row["pair_max_difference"] = float(diff.max())
        row["agree_limit"] = float(limit)
        # e-folding time of the separation: a line through log(running max |phi_a - phi_b|) from where
        # it has grown tenfold over the perturbation to where the two part (or the end)
        rm = np.maximum.accumulate(diff)
        sel = (rm > 10 * PERTURBATION) & (t <= row["agree_time"])
        if sel.sum() >= 10 and np.ptp(np.log(rm[sel])) > 1.0:
            slope = np.polyfit(t[sel], np.log(rm[sel]), 1)[0]
            row["pair_efold_time"] = float(1.0 / slope) if slope > 0 else float("inf")
    return row


# ------------------------------------------------------------------------------- the assessment

def verdict(reduction_median: float, reduction_short_median: float, reduction_p10: float,
            drift: float) -> tuple[str, str]:
    """``holds``, ``degrades`` or ``drifts``, with why:

    - drifts: the median drift fraction is at least :data:`DRIFT_LIMIT` (most of phi's variance is
      below the sea's band: a slow motion the sea does not contain);
    - degrades: not drifting, but the full-duration median reduction is more than
      :data:`DEGRADE_POINTS` below the 10-minute one, or its P10 is below zero (a seed amplifies);
    - holds: otherwise.
    """
    pts = lambda x: f"{100 * x:.1f} %"  # noqa: E731
    if math.isfinite(drift) and drift >= DRIFT_LIMIT:
        return "drifts", (f"{pts(drift)} of phi's variance (median over the seeds) is below the sea's band "
                          f"(>= {pts(DRIFT_LIMIT)})")
    if reduction_median < reduction_short_median - DEGRADE_POINTS:
        return "degrades", (f"the full-duration median reduction {pts(reduction_median)} is more than "
                            f"{100 * DEGRADE_POINTS:.0f} points below the 10-minute one "
                            f"{pts(reduction_short_median)}")
    if reduction_p10 < 0:
        return "degrades", f"P10 of the reduction is {pts(reduction_p10)}: some seeds amplify the rocking"
    return "holds", (f"median reduction {pts(reduction_median)} (10 min: {pts(reduction_short_median)}), "
                     f"P10 {pts(reduction_p10)}, drift fraction {pts(drift)}")


@dataclass
class Assessment:
    """The result of :func:`assess`: the per-seed rows and the summary (``summary()``)."""

    scenario: str
    duration: float
    step: float
    seeds: list[int]
    sets: list[str]
    rows: list[dict]                 # one per seed, in seed order (the pair's row is the first seed's)
    platform: list[str]
    phi: str
    info: dict = field(default_factory=dict)
    paths: dict[str, Path] = field(default_factory=dict)
    travel_limit_deg: float = DEFAULT_TRAVEL_LIMIT_DEG

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r.get("error")]

    def _ok(self) -> list[dict]:
        return [r for r in self.rows if not r.get("error")]

    def summary(self) -> dict:
        ok = self._ok()
        deg = 180.0 / math.pi
        outputs = {}
        for name in self.platform:
            outputs[name] = {"reduction": percentiles([r[f"{name}:reduction"] for r in ok]),
                             "reduction_short": percentiles([r[f"{name}:reduction_short"] for r in ok])}
        maxima, fits = {}, {}
        for what in ("psi", "phi"):
            per_seed = np.array([r[f"max_{what}"] for r in ok]) * deg
            fit = fits[what] = gumbel_mpm([r[f"{what}_block_max_{i:02d}"] * deg for r in ok
                                           for i in range(EV_BLOCKS)], EV_BLOCKS)
            p = percentiles(per_seed)
            maxima[what] = {"median": p["median"], "p90": p["p90"], "mpm": fit.mpm,
                            "mpm_error": fit.mpm_error, "fit": fit.as_dict()}
        limit = float(self.travel_limit_deg)
        travel = {"limit_deg": limit, "seeds": len(ok),
                  "seeds_over": int(sum(r["max_psi"] * deg > limit for r in ok)),
                  "largest_deg": float(max((r["max_psi"] for r in ok), default=float("nan")) * deg),
                  "p_exceed": fits["psi"].exceedance(limit) if ok else float("nan"),
                  "method": f"seeds_over: the seeds whose max |psi| exceeds limit_deg; p_exceed: the "
                            f"probability that one run of {self.duration:g} s does, from the Gumbel fit of "
                            f"max_psi_deg (1 - F(limit)^{EV_BLOCKS}); on Rayleigh peaks this estimate is "
                            f"conservative in the tail (a true 5 % reads about 12 %, tests/test_ensemble_stats.py)"}
        drift = percentiles([r["drift_fraction"] for r in ok])["median"]
        main = outputs.get(self.phi, {"reduction": percentiles([]), "reduction_short": percentiles([])})
        word, why = verdict(main["reduction"]["median"], main["reduction_short"]["median"],
                            main["reduction"]["p10"], drift) if ok else ("", "no seed ran")
        pair = next((r for r in ok if r.get("pair")), None)
        sensitivity = None if pair is None else {
            "perturbation_rad": PERTURBATION, "agree_time_s": pair["agree_time"],
            "agree_limit_rad": pair["agree_limit"], "max_difference_rad": pair["pair_max_difference"],
            "efold_time_s": pair.get("pair_efold_time"),
            "whole_run": pair["agree_time"] >= self.duration - 1.0}
        return {"scenario": self.scenario, "output": self.phi, "duration": self.duration, "step": self.step,
                "seeds": self.seeds, "n_failed": len(self.failed), "sets": self.sets,
                "reduction": main["reduction"], "reduction_short": main["reduction_short"],
                "max_psi_deg": maxima["psi"], "max_phi_deg": maxima["phi"], "travel": travel,
                "drift_fraction": drift,
                "band_edge_hz": percentiles([r["band_edge_hz"] for r in ok])["median"],
                "sensitivity": sensitivity, "verdict": word, "verdict_reason": why,
                "short_term": short_term_figures.summary(
                    [r for r in ok if f"{short_term_figures.PREFIX}window" in r], self.duration),
                "outputs": outputs, "short_duration": min(SHORT_DURATION, self.duration),
                "method": {"reduction": "1 - rms(phi)/rms(theta) over the second half of the run "
                                        "(rockiso run's rms_reduction); reduction_short: the same over "
                                        f"the first {min(SHORT_DURATION, self.duration):g} s",
                           "mpm": "block maxima (%d per run, pooled over the seeds), Gumbel fitted by "
                                  "maximum likelihood; mode of the run's maximum mu + beta ln(%d), "
                                  "standard error by the delta method" % (EV_BLOCKS, EV_BLOCKS),
                           "drift_fraction": "share of phi's variance (Welch, second half) below half the "
                                             "frequency under which theta holds 1 % of its variance",
                           "verdict": VERDICT_RULES},
                **self.info}

    # ----------------------------------------------------------------------------- the files
    def csv_bytes(self) -> bytes:
        deg = 180.0 / math.pi
        cols = ["seed"]
        for name in self.platform:
            cols += [f"{name}:reduction", f"{name}:reduction_short"]
        cols += ["max_psi_deg", "max_phi_deg", "drift_fraction", "band_edge_hz", "agree_time"]
        short_cols = short_term_figures.csv_columns()
        cols += short_cols + ["error"]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for seed, r in zip(self.seeds, self.rows):
            vals = []
            short = dict(zip(short_cols, short_term_figures.csv_values(r, self.duration)))
            for c in cols:
                if c in short:
                    vals.append(short[c])
                elif c == "seed":
                    vals.append(seed)
                elif c == "error":
                    vals.append(r.get("error", ""))
                elif c.endswith("_deg"):
                    v = r.get(c[:-4])
                    vals.append("" if v is None else repr(float(v) * deg))
                else:
                    v = r.get(c)
                    vals.append("" if v is None else repr(float(v)))
            w.writerow(vals)
        return buf.getvalue().encode()

    def markdown(self) -> str:
        s = self.summary()
        pct = lambda x: f"{100 * x:.1f} %"  # noqa: E731
        lines = [f"# Assessment of {self.scenario}", "",
                 f"{len(self.seeds)} seeds ({', '.join(map(str, self.seeds))}) of {self.duration:g} s each "
                 f"at a {self.step:g} s step" + (f", with {', '.join(self.sets)}" if self.sets else "") + ".",
                 "", f"**Verdict: {s['verdict']}** ({s['verdict_reason']}).", "",
                 "| figure | median | P10 | P90 |", "|---|---|---|---|"]
        for name, o in s["outputs"].items():
            for key, label in (("reduction_short", f"{name} reduction, first {s['short_duration']:g} s"),
                               ("reduction", f"{name} reduction, {self.duration:g} s")):
                p = o[key]
                lines.append(f"| {label} | {pct(p['median'])} | {pct(p['p10'])} | {pct(p['p90'])} |")
        lines += ["", "| maximum | median over seeds | P90 | most probable maximum (+- std. error) |",
                  "|---|---|---|---|"]
        for what in ("psi", "phi"):
            m = s[f"max_{what}_deg"]
            lines.append(f"| max abs {what} | {m['median']:.2f} deg | {m['p90']:.2f} deg | "
                         f"{m['mpm']:.2f} +- {m['mpm_error']:.2f} deg |")
        t = s["travel"]
        if t["seeds"]:
            over = (f"in {t['seeds_over']} of {t['seeds']} seeds (largest {t['largest_deg']:.1f} deg)"
                    if t["seeds_over"] else f"in none of {t['seeds']} seeds (largest {t['largest_deg']:.1f} deg)")
            p_txt = f"{pct(t['p_exceed'])}" if math.isfinite(t["p_exceed"]) else "not estimable"
            lines += ["", f"Travel: max |psi| beyond the {t['limit_deg']:g} deg travel limit {over}; the "
                          f"probability that one {self.duration:g} s sea state takes it there, from the fit: "
                          f"{p_txt} (conservative in the tail)."]
        if s["short_term"]["seeds"]:
            lines += [""] + short_term_figures.markdown_lines(s["short_term"])
        lines += ["", f"Drift fraction (median): {pct(s['drift_fraction'])} of phi's variance below "
                      f"{s['band_edge_hz']:.4f} Hz, the sea's band's lower edge."]
        sens = s["sensitivity"]
        if sens:
            ef = sens.get("efold_time_s")
            grow = f"; the difference e-folds in {ef:.0f} s" if ef is not None and math.isfinite(ef) else ""
            if sens["whole_run"]:
                lines.append(f"Sensitivity: runs {PERTURBATION:g} rad apart in phi0 agree for the whole run "
                             f"(largest difference {sens['max_difference_rad']:.2e} rad{grow}).")
            else:
                lines.append(f"Sensitivity: runs {PERTURBATION:g} rad apart in phi0 agree (within "
                             f"{sens['agree_limit_rad']:.3g} rad) for {sens['agree_time_s']:.0f} s{grow}: a "
                             f"single run is one sample of a spread.")
        lines += ["", "Methods:"] + [f"- {k}: {v}" for k, v in s["method"].items()]
        if self.failed:
            lines += ["", f"{len(self.failed)} seeds failed: " + "; ".join(r["error"] for r in self.failed)]
        return "\n".join(lines) + "\n"

    #: what plots.assess_figure reads: the points of the reduction curve and the spectra's band edges
    curve_points = CURVE_POINTS
    spectrum_bands = SPECTRUM_BANDS

    def plot(self):
        return assess_figure(self)

    def write(self, out) -> dict[str, Path]:
        payload = {"assess.json": json_bytes(self.summary()), "assess.csv": self.csv_bytes(),
                   "assess.md": self.markdown().encode(), "assess.png": png(self.plot())}
        return atomic_write_files(out, payload)


@dataclass(frozen=True)
class Ensemble:
    """The runs of an assessment: ``seeds`` independent sea realisations of ``duration`` each (s, or
    a text with a unit: ``3h``), at a communication ``step`` (s; None: the scenario's)."""

    duration: float | str = DEFAULT_DURATION
    seeds: int = DEFAULT_SEEDS
    step: float | None = DEFAULT_STEP

    def checked(self) -> "Ensemble":
        """The ensemble with its duration in seconds, or RockisoError naming the option out of range."""
        seeds, step = self.seeds, self.step
        if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_CASES:
            raise RockisoError(f"--seeds {seeds!r}: valid is a whole number 1 <= N <= {MAX_CASES} (independent sea "
                               f"realisations, one case each of the sweep that runs them)")
        duration = parse_duration(self.duration)
        if step is not None and not (math.isfinite(step) and step > 0):
            raise RockisoError(f"--step {step!r}: valid is a positive number of seconds")
        if step is not None and not duration / step <= MAX_STEPS:
            raise RockisoError(f"--duration {duration:g} s in steps of {step:g} s (--step) is {duration / step:.4g} "
                               f"steps, more than the limit of {MAX_STEPS:.0e} steps a run")
        return Ensemble(duration, seeds, step)


def prepare_assessment(scenario, ensemble: Ensemble, sets=()):
    """Every check of an assessment, before anything runs: (bound scenario, layout, seed values,
    the checked ensemble). ``scenario`` is a BoundScenario (``rockiso.run.prepare``: bound once, its
    experiment and ``sets`` applied here without binding again) or what ``prepare`` takes."""
    ens = ensemble.checked()
    duration = ens.duration
    if not isinstance(scenario, BoundScenario):
        scenario = prepare(scenario)
    start = float(scenario.scenario.start_time)  # each run lasts --duration from the scenario's start
    step = float(ens.step or scenario.scenario.step_size)
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise RockisoError(f"--duration {duration:g} s is not a whole number of steps of {step:g} s (--step): "
                           f"valid is a multiple of the step, e.g. {max(n, 1) * step:g} s")
    try:
        bound = scenario.with_experiment(start + duration, ens.step)
    except RockisoError as exc:  # said as --duration, the option an assessment has (not --stop-time)
        why = str(exc).split(": ", 1)[-1]
        raise RockisoError(f"--duration {duration:g} s{f' --step {ens.step:g}' if ens.step else ''}: {why}") from None
    bound = apply_sets(bound, sets)
    lay = layout(bound)
    mode = parameter_value(bound, lay.wave, "mode") if "mode" in bound.component(lay.wave).variables else 3
    if mode != 3:
        raise RockisoError(f"scenario '{bound.scenario.name}': {lay.wave}.mode = {mode}: an assessment needs "
                           f"an irregular sea (mode 3), whose seed draws a realisation")
    tp = float(parameter_value(bound, lay.wave, "Tp"))
    if duration < tp:
        raise RockisoError(f"--duration {duration:g} s is shorter than the sea's peak period Tp = {tp:g} s: "
                           f"valid is at least one peak period (a sea state is assessed over 3 h)")
    if duration < bound.scenario.step_size * 16:
        raise RockisoError(f"--duration {duration:g} s: valid is at least 16 steps of {bound.scenario.step_size:g} s")
    check_isolator_cost(bound, duration, "of each seed's run", "shorten --duration to at most")
    seed0 = int(parameter_value(bound, lay.wave, "seed") or 0)
    if seed0 + ens.seeds - 1 > INT32_MAX:  # said in the user's terms, not as a --set of a seed never given
        raise RockisoError(f"--seeds {ens.seeds}: the seeds run from {lay.wave}.seed = {seed0} to {seed0 + ens.seeds - 1}, "
                           f"beyond {INT32_MAX}, the largest FMI Integer: fewer seeds, or a lower {lay.wave}.seed")
    return bound, lay, [seed0 + i for i in range(ens.seeds)], ens


def check_runs(bound: BoundScenario) -> None:
    """Run ``bound``'s first communication step here, as ``rockiso run`` would: what no case could
    run (a table the FMU refuses, a parameter refused at initialization) is one line, RockisoError,
    before a worker starts or a report of nothing is written."""
    scn = bound.scenario
    run_bound(bound.with_experiment(scn.start_time + scn.step_size, None), progress=False)


def check_some_ran(rows: list[dict], what: str) -> None:
    """RockisoError with the first error when every one of ``rows`` failed: no report of nothing
    (NaN figures and an empty plot) is written for them."""
    if rows and all(r.get("error") for r in rows):
        raise RockisoError(f"every one of the {len(rows)} {what} failed, the first with: {rows[0]['error']}")


def assess(scenario, *, ensemble: Ensemble | None = None, sets=(), sensitivity: bool = True,
           travel_limit_deg: float = DEFAULT_TRAVEL_LIMIT_DEG, options: BatchOptions | None = None) -> Assessment:
    """Assess ``scenario`` over the ``ensemble``'s sea realisations (default: :class:`Ensemble`, 10
    seeds of 3 h; module docstring), ``sets`` applied over the scenario's parameters. ``options``
    (:class:`~rockiso.sweep.BatchOptions`) say where the seeds run; with its ``out``, the sweep's
    table is kept there seed by seed (``sweep.csv``; run again, it resumes) and ``assess.json``,
    ``assess.csv``, ``assess.md``, ``assess.png`` are written at the end."""
    options = options or BatchOptions()
    check_travel_limit(travel_limit_deg)
    bound, lay, seed_values, ens = prepare_assessment(scenario, ensemble or Ensemble(), sets)
    phi0 = float(parameter_value(bound, lay.isolator, "phi0") or 0.0)
    phis = [repr(phi0 + PERTURBATION if (i == 0 and sensitivity) else phi0) for i in range(len(seed_values))]
    axes = [SweepAxis(f"{lay.wave}.seed", tuple(str(s) for s in seed_values)),
            SweepAxis(f"{lay.isolator}.phi0", tuple(phis))]
    out = options.out_path
    if out is not None:
        _check_out(out)
    check_runs(bound)
    res = run_sweep(bound, axes, mode="zip", case_function=assess_case, own_files=ASSESS_FILES, options=options)
    rows = sorted(res.rows, key=lambda r: r["case"])
    check_some_ran(rows, "seeds")
    a = Assessment(bound.scenario.name, ens.duration, bound.scenario.step_size, seed_values, list(sets), rows,
                   lay.platform, lay.phi, {"executor": options.executor, "workers": res.info.get("workers"),
                                           "resumed": res.info.get("resumed", 0),
                                           "provenance": provenance(bound, seeds=seed_values)},
                   travel_limit_deg=float(travel_limit_deg))
    if out is not None:
        try:
            a.paths = {**res.paths, **a.write(out)}
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write the assessment: {exc.strerror or exc}") from None
    return a


def check_travel_limit(value) -> None:
    """--travel-limit: a finite angle in (0, 180] deg, or RockisoError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not 0 < value <= 180:
        raise RockisoError(f"--travel-limit {value!r}: valid is 0 < limit <= 180 deg (the largest |psi|)")


#: what an assessment keeps in its --out folder besides the sweep's files
ASSESS_FILES = ("assess.json", "assess.csv", "assess.md", "assess.png")


def _check_out(out: Path) -> None:
    for name in ASSESS_FILES:
        if (out / name).is_dir():
            raise RockisoError(f"--out {out}: {out / name} is a folder")

