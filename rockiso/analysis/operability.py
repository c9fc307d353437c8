"""``rockiso operability``: the share of the time a payload stays within its limits on a route or at
a site, with the isolator and rigidly mounted (docs/operability.md).

Input: a wave scatter diagram (:mod:`rockiso.analysis.scatter`: how often each sea state occurs) and
the payload's limiting criteria (:class:`Criteria`: the most probable maximum of the platform angle
phi over a sea state, of its angular acceleration phi_ddot, and the travel: the probability that
a sea state takes |psi| beyond the mechanism's travel). Every cell of the diagram that occurs is a
sea state: the scenario's sea at the cell's Hs and T_p (a T_z column through the spectrum's
T_z/T_p, :mod:`rockiso.models.sea_periods`), synthesised over the scenario's band scaled with the
peak frequency, run with ``seeds`` independent realisations (and per heading, where the ship's RAO
table has several) on the sweep machinery: resumable, local worker processes or Dask. Per cell
the short-term statistics of deck and payload pooled over the seeds
(:mod:`rockiso.analysis.short_term_figures`), judged against the criteria for the payload on the
isolator and rigidly mounted (phi = theta); the operability is the occurrence-weighted share of the
cells within every criterion.

A cell the models cannot stand for is reported with its status and counted as not operable, never
dropped: ``failed`` (a run of it could not be made: its reason), ``beyond_rao`` (the deck's most
probable roll beyond the linear range a roll RAO holds for, :attr:`Criteria.max_deck_roll_deg`),
``beyond_band`` (more of the sea's variance than :data:`MAX_OUTSIDE_BAND` lies outside the band the
ship's model covers: a ship's RAO table, or the band the synthesis keeps), ``beyond_mechanism``
(|psi| past a quarter turn: the mechanism has folded over, the model no longer describes an
isolator; counted for the isolated payload only).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..binding import BoundScenario
from ..case import rao_table
from ..errors import RockisoError
from ..models.ensemble_stats import gumbel_mpm
from ..models.sea_periods import tp_from_tz, tz_from_tp
from ..models.sea_wave import JONSWAP, RAO_TABLE, dnv_gamma, wave_spectrum
from ..models.short_term import pooled
from ..models.xsd_numbers import parse_double
from ..provenance import provenance
from ..sweep.cases import MAX_CASES, SweepAxis
from ..sweep.options import BatchOptions
from ..sweep.runner import run_sweep
from . import short_term_figures
from ..scenario.model import MAX_STEPS
from .assess import (DEFAULT_STEP, DEFAULT_TRAVEL_LIMIT_DEG, EV_BLOCKS, Ensemble, check_runs, check_some_ran,
                     check_travel_limit, parameter_value, parse_duration, prepare_assessment, run_figures)
from .design import DEFAULT_TRAVEL_PROBABILITY
from .scatter import Cell, ScatterDiagram

__all__ = ["Criteria", "Study", "CellResult", "Operability", "operability", "operability_case", "parse_limits",
           "cell_sea", "judge", "operable_share", "estimate_cost", "CostEstimate", "LIMITS", "STATUSES",
           "DEFAULT_SEEDS", "DEFAULT_TRAVEL_PROBABILITY", "DEFAULT_MAX_DECK_ROLL_DEG", "COARSE",
           "OPERABILITY_FILES"]

#: Seeds per cell: the study's cost is cells x seeds runs of a sea state.
DEFAULT_SEEDS = 10
#: deg: the deck's most probable roll beyond which a (linear) roll RAO is not a model of the ship:
#: righting arms leave their linear range near the deck-edge immersion angle, 20-30 deg for most
#: hulls; the cell is reported ``beyond_rao`` (not counted as operable), with this bound stated.
DEFAULT_MAX_DECK_ROLL_DEG = 30.0
#: deg: |psi| past a quarter turn: the dual parallelogram has folded over.
MECHANISM_PSI_DEG = 90.0
#: what each --limit is, and its unit
LIMITS = {"phi_mpm_deg": ("the payload's most probable maximum |phi| over a sea state", "deg"),
          "phi_ddot_mpm": ("the payload's most probable maximum angular acceleration over a sea state", "rad/s2")}
STATUSES = ("ok", "failed", "beyond_band", "beyond_rao", "beyond_mechanism")
#: The share of a cell's wave variance its synthesis may leave outside the band before the cell is
#: reported ``beyond_band`` (a ship's RAO table known to 3 rad/s cannot carry a 3 s sea). The bundled
#: scenarios' own sea (JONSWAP 9.7 s over 0.2-3 rad/s, 4.6 times the peak frequency) leaves 0.3 % out,
#: nearly all of it above the band (PM's tail: 1.25 (wp/omega_max)^4).
MAX_OUTSIDE_BAND = 0.01
#: what an operability study keeps in its --out folder besides the sweep's files
OPERABILITY_FILES = ("operability.json", "operability.csv", "operability.md", "operability.png")


@dataclass(frozen=True)
class Criteria:
    """The payload's limits: the most probable maxima (None: not a criterion) and the travel."""

    phi_mpm_deg: float | None = None
    phi_ddot_mpm: float | None = None
    travel_probability: float = DEFAULT_TRAVEL_PROBABILITY
    travel_limit_deg: float = DEFAULT_TRAVEL_LIMIT_DEG
    max_deck_roll_deg: float = DEFAULT_MAX_DECK_ROLL_DEG

    def checked(self) -> "Criteria":
        if self.phi_mpm_deg is None and self.phi_ddot_mpm is None:
            raise RockisoError("operability needs at least one --limit: " + ", ".join(
                f"{k}=VALUE ({what}, {unit})" for k, (what, unit) in LIMITS.items()))
        for name in LIMITS:
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise RockisoError(f"--limit {name}={v!r}: valid is a positive number ({LIMITS[name][1]})")
        p = self.travel_probability
        if isinstance(p, bool) or not (isinstance(p, (int, float)) and 0 < p < 1):
            raise RockisoError(f"--travel-probability {p!r}: valid is a probability per sea state, 0 < P < 1 "
                               f"(default {DEFAULT_TRAVEL_PROBABILITY:g})")
        check_travel_limit(self.travel_limit_deg)
        r = self.max_deck_roll_deg
        if not (isinstance(r, (int, float)) and math.isfinite(r) and 0 < r <= 90):
            raise RockisoError(f"--max-deck-roll {r!r}: valid is 0 < angle <= 90 deg (the deck roll a linear RAO "
                               f"holds for)")
        return self


def parse_limits(texts) -> dict[str, float]:
    """``["phi_mpm_deg=5", "phi_ddot_mpm=0.1"]`` as {name: value}; one line naming what is valid."""
    out: dict[str, float] = {}
    valid = ", ".join(f"{k} ({unit})" for k, (_, unit) in LIMITS.items())
    for text in texts:
        name, sep, value = str(text).partition("=")
        name = name.strip()
        if not sep or name not in LIMITS:
            raise RockisoError(f"--limit {text!r}: valid is NAME=VALUE with NAME one of {valid}, e.g. "
                               f"--limit phi_mpm_deg=5")
        if name in out:
            raise RockisoError(f"--limit {name} is given twice ({out[name]:g} and {value.strip()})")
        try:
            v = parse_double(value)
        except ValueError as exc:
            raise RockisoError(f"--limit {text!r}: {value.strip()!r} is not a number ({exc})") from None
        if not v > 0:
            raise RockisoError(f"--limit {text!r}: valid is a positive number ({LIMITS[name][1]})")
        out[name] = float(v)
    return out


@dataclass(frozen=True)
class Study:
    """How each cell is simulated: ``seeds`` realisations of ``run_duration`` s (default: the sea
    state's ``duration``) at ``step``; the most probable maxima and the travel's probability are
    stated over ``duration`` (a sea state; 3 h). ``gamma``: the JONSWAP peak enhancement of every
    cell: "scenario" (the scenario's), "dnv" (DNV-RP-C205's gamma(Hs, Tp) per cell) or a number.
    ``headings``: None (the scenario's own), the wave headings [deg] to run every cell at, or "all"
    (every heading of the scenario's roll RAO table)."""

    duration: float = 3 * 3600.0
    seeds: int = DEFAULT_SEEDS
    run_duration: float | None = None
    step: float | None = DEFAULT_STEP
    gamma: str | float = "scenario"
    headings: tuple[float, ...] | str | None = None

    @property
    def run_length(self) -> float:
        return float(self.run_duration if self.run_duration is not None else self.duration)

    def checked(self) -> "Study":
        ens = Ensemble(self.duration, self.seeds, self.step).checked()
        run = ens.duration
        if self.run_duration is not None:
            run = parse_duration(self.run_duration, "--run-duration")
            if self.step is not None and not run / self.step <= MAX_STEPS:
                raise RockisoError(f"--run-duration {run:g} s in steps of {self.step:g} s (--step) is "
                                   f"{run / self.step:.4g} steps, more than the limit of {MAX_STEPS:.0e} steps a run")
        if run > ens.duration:
            raise RockisoError(f"--run-duration {run:g} s is longer than the sea state's --duration {ens.duration:g} s")
        g = self.gamma
        if not (g in ("scenario", "dnv") or (isinstance(g, (int, float)) and not isinstance(g, bool)
                                              and 1.0 <= g <= 7.0)):
            raise RockisoError(f"--gamma {g!r}: valid is 'scenario', 'dnv' (DNV-RP-C205's rule per cell) or "
                               f"1 <= gamma <= 7")
        return replace(self, duration=ens.duration, run_duration=run)


#: A first look: 3 seeds of 20 minutes a cell (the maxima still stated over the sea state's 3 h, by
#: Rice's formula from the shorter runs' sigma and T_z); docs/operability.md states its error.
COARSE = {"seeds": 3, "run_duration": 1200.0}


# ------------------------------------------------------------------------------ a cell's sea

def cell_sea(cell: Cell, kind: str, sea: dict, gamma_rule) -> dict:
    """The sea state of ``cell`` as SeaWave parameters: Hs, Tp, gamma (JONSWAP), the band, and the
    cell's T_z. ``sea``: the scenario's spectrum, gamma, Tp, omega_min, omega_max; ``gamma_rule``:
    as :attr:`Study.gamma`. A T_z column is turned into T_p through the spectrum's T_z/T_p, solved
    together with DNV's gamma(Hs, Tp) when that is the rule."""
    spectrum = int(sea["spectrum"])
    gamma = float(sea["gamma"]) if gamma_rule == "scenario" else (None if gamma_rule == "dnv" else float(gamma_rule))
    hs = cell.hs
    if kind == "Tp":
        tp = cell.period
        if gamma is None:
            gamma = dnv_gamma(hs, tp)
    else:
        tz = cell.period
        if gamma is None:  # gamma depends on Tp, Tp on gamma: a fixed point (gamma is monotonic in Tp)
            g = 3.3
            for _ in range(60):
                g_new = dnv_gamma(hs, tp_from_tz(tz, spectrum, g))
                if abs(g_new - g) < 1e-10:
                    break
                g = 0.5 * (g + g_new)
            gamma = g
        tp = tp_from_tz(tz, spectrum, gamma)
    if int(sea.get("roll_model", 1)) == RAO_TABLE:
        # a ship's RAO table is known over its own frequencies: the scenario's band stays (the SeaWave
        # refuses a sea whose energy lies outside it, and the cell is reported with that reason)
        band = (float(sea["omega_min"]), float(sea["omega_max"]))
    else:  # the scenario's band as multiples of its peak frequency, moved with the cell's
        scale = float(sea["Tp"]) / tp
        band = (float(sea["omega_min"]) * scale, min(float(sea["omega_max"]) * scale, 100.0))
    return {"Hs": hs, "Tp": tp, "gamma": gamma, "omega_min": band[0], "omega_max": band[1],
            "Tz": tz_from_tp(tp, spectrum, gamma), "outside_band": outside_band(spectrum, tp, gamma, band)}


def outside_band(spectrum: int, tp: float, gamma: float, band: tuple[float, float]) -> float:
    """The share of the wave spectrum's variance outside ``band`` (rad/s): what a synthesis over it leaves out."""
    from scipy.integrate import quad

    f = lambda w: float(wave_spectrum(w, 1.0, tp, spectrum, gamma))  # noqa: E731
    wp = 2.0 * math.pi / tp
    inside = quad(f, band[0], band[1], limit=400, points=[wp] if band[0] < wp < band[1] else None)[0]
    total = quad(f, 0.0, 3.0 * wp, limit=400, points=[wp])[0] + quad(f, 3.0 * wp, math.inf, limit=200)[0]
    return float(max(0.0, 1.0 - inside / total))


# ------------------------------------------------------------------------------ the worker side

def operability_case(scenario: BoundScenario, sets: list[str]) -> dict[str, float]:
    """One case (in a worker; the sweep's case function): one seed of one cell, the assessment's
    figures of the run (its short-term statistics among them) and the CPU time it took (the worker
    process's own: a loaded machine's waiting is not in it)."""
    t0 = time.process_time()
    row = run_figures(scenario.with_sets(sets)).figures()
    row["case_seconds"] = time.process_time() - t0
    return row


# ------------------------------------------------------------------------------ judging a cell

@dataclass
class CellResult:
    """One cell (at one heading): its sea, its status, the pooled short-term figures and the verdicts."""

    cell: Cell
    heading: float | None
    sea: dict
    status: str = "ok"
    reason: str = ""
    seeds_ok: int = 0
    figures: dict = field(default_factory=dict)   # the criteria's figures, and more
    isolated: bool = False
    rigid: bool = False
    failing: dict = field(default_factory=dict)   # {"isolated": [...], "rigid": [...]}

    def as_dict(self) -> dict:
        return {"hs_m": self.cell.hs, "period_s": self.cell.period, "row": self.cell.row, "col": self.cell.col,
                "probability": self.cell.probability, "occurrences": self.cell.occurrences,
                "heading_deg": self.heading, "sea": self.sea, "status": self.status, "reason": self.reason,
                "seeds_ok": self.seeds_ok, **self.figures, "operable_isolated": self.isolated,
                "operable_rigid": self.rigid, "failing": self.failing}


def judge(figures: dict, criteria: Criteria) -> tuple[list[str], list[str]]:
    """The criteria a cell's ``figures`` fail, (isolated, rigid): names of :data:`LIMITS` and
    ``travel``. A figure that is not finite fails its criterion (it could not be shown to hold)."""
    iso, rig = [], []

    def over(value, limit) -> bool:
        return not (isinstance(value, (int, float)) and math.isfinite(value) and value <= limit)

    if criteria.phi_mpm_deg is not None:
        if over(figures.get("phi_mpm_deg"), criteria.phi_mpm_deg):
            iso.append("phi_mpm_deg")
        if over(figures.get("rigid_phi_mpm_deg"), criteria.phi_mpm_deg):
            rig.append("phi_mpm_deg")
    if criteria.phi_ddot_mpm is not None:
        if over(figures.get("phi_ddot_mpm"), criteria.phi_ddot_mpm):
            iso.append("phi_ddot_mpm")
        if over(figures.get("rigid_phi_ddot_mpm"), criteria.phi_ddot_mpm):
            rig.append("phi_ddot_mpm")
    if over(figures.get("travel_probability"), criteria.travel_probability):
        iso.append("travel")
    return iso, rig


def operable_share(cells: list[CellResult]) -> dict:
    """The occurrence-weighted shares of the time: operable with the isolator, rigidly mounted,
    and in cells of each status other than ok (counted as not operable)."""
    total = sum(c.cell.probability for c in cells) or float("nan")
    out = {"isolated": sum(c.cell.probability for c in cells if c.isolated) / total,
           "rigid": sum(c.cell.probability for c in cells if c.rigid) / total}
    for s in STATUSES[1:]:
        out[s] = sum(c.cell.probability for c in cells if c.status == s) / total
    out["cells"] = len(cells)
    return out


def _cell_result(cell: Cell, heading, sea: dict, rows: list[dict], study: Study, criteria: Criteria) -> CellResult:
    r = CellResult(cell, heading, sea)
    ok = [x for x in rows if not x.get("error")]
    bad = [x for x in rows if x.get("error")]
    r.seeds_ok = len(ok)
    if bad:
        r.status, r.reason = "failed", f"{len(bad)} of {len(rows)} seeds failed: {bad[0]['error']}"
    if ok:
        st = [short_term_figures.stats_of_row(x, study.duration) for x in ok]
        deg = 180.0 / math.pi
        p = {s: pooled([q[s] for q in st], study.duration) for s in short_term_figures.SIGNALS}
        blocks = EV_BLOCKS * study.duration / study.run_length  # blocks of a run in a whole sea state
        maxima = [x[f"psi_block_max_{i:02d}"] * deg for x in ok for i in range(EV_BLOCKS)]
        f = {"phi_mpm_deg": p["phi"].mpm * deg, "phi_ddot_mpm": p["phi_ddot"].mpm,
             "rigid_phi_mpm_deg": p["theta"].mpm * deg, "rigid_phi_ddot_mpm": p["theta_ddot"].mpm,
             "theta_rms_deg": p["theta"].rms * deg, "phi_rms_deg": p["phi"].rms * deg,
             "psi_mpm_deg": p["psi"].mpm * deg, "theta_tz_s": p["theta"].tz, "phi_tz_s": p["phi"].tz,
             "max_psi_deg": max(x["max_psi"] for x in ok) * deg,
             "travel_probability": travel_probability(maxima, criteria.travel_limit_deg, blocks),
             "stop_seeds": int(sum(1 for x in ok if x.get(f"{short_term_figures.PREFIX}stop_time", 0.0) > 0)),
             "case_seconds": float(sum(x.get("case_seconds", 0.0) for x in ok))}
        r.figures = f
        if r.status == "ok" and sea.get("outside_band", 0.0) > MAX_OUTSIDE_BAND:
            r.status, r.reason = "beyond_band", (f"{100 * sea['outside_band']:.2g} % of the sea's variance lies outside "
                                                 f"the band {sea['omega_min']:.3g} to {sea['omega_max']:.3g} rad/s the "
                                                 f"ship's model covers (at most {100 * MAX_OUTSIDE_BAND:g} %)")
        elif r.status == "ok" and f["rigid_phi_mpm_deg"] > criteria.max_deck_roll_deg:
            r.status, r.reason = "beyond_rao", (f"the deck's most probable roll {f['rigid_phi_mpm_deg']:.1f} deg is beyond "
                                                f"the {criteria.max_deck_roll_deg:g} deg a linear roll RAO holds for")
        elif r.status == "ok" and f["max_psi_deg"] > MECHANISM_PSI_DEG:
            r.status, r.reason = "beyond_mechanism", (f"|psi| reached {f['max_psi_deg']:.0f} deg, past a quarter turn: "
                                                      f"the mechanism folds over")
    iso, rig = judge(r.figures, criteria) if ok else (["not simulated"], ["not simulated"])
    r.failing = {"isolated": iso, "rigid": rig}
    r.isolated = r.status == "ok" and not iso
    r.rigid = r.status in ("ok", "beyond_mechanism") and not rig
    return r


def travel_probability(block_maxima, limit: float, blocks: float) -> float:
    """P(the maximum over ``blocks`` blocks exceeds ``limit``) from a Gumbel fit to ``block_maxima``
    (1 - F(limit)^blocks); NaN when the fit is degenerate."""
    fit = gumbel_mpm(block_maxima, EV_BLOCKS)
    if not (fit.beta > 0 and math.isfinite(fit.mu)):
        return float("nan")
    return float(-math.expm1(-blocks * math.exp(-(limit - fit.mu) / fit.beta)))


# ------------------------------------------------------------------------------ the cost

@dataclass(frozen=True)
class CostEstimate:
    """What a study will cost, from probe runs of a few of its cells in this process."""

    cases: int
    run_seconds: float        # simulated seconds per case
    per_case_s: float         # CPU seconds a case, estimated
    fixed_s: float            # of which a case's fixed cost (setup)
    workers: int
    wall_s: float             # cases x per case / workers

    def line(self) -> str:
        return (f"{self.cases} cases of {self.run_seconds:g} s of sea: about {_duration(self.per_case_s)} of CPU each "
                f"(probe runs of the cells of the lowest, middle and highest Hs here), so about "
                f"{_duration(self.cases * self.per_case_s)} of CPU, {_duration(self.wall_s)} on {self.workers} "
                f"worker{'s' if self.workers != 1 else ''} (and their start)")


def _duration(s: float) -> str:
    if s < 90:
        return f"{s:.1f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def estimate_cost(bound: BoundScenario, probes: list[list[str]], run_seconds: float, cases: int,
                  workers: int) -> CostEstimate:
    """Time two short runs of each cell in ``probes`` (its sets) in this process (its CPU time, which
    other processes' load leaves alone), extrapolate each linearly in the simulated time to a run of
    ``run_seconds``, and take their mean for ``cases`` runs on ``workers`` workers. A cell's cost
    grows with its sea (the isolator's error-controlled step takes more sub-steps for larger
    motions: on the bundled table the first, calmest cell cost a third of the mean), hence cells
    across the range of Hs."""
    lengths = [min(30.0, run_seconds), min(330.0, run_seconds)]
    per_case, fixed = [], []
    for sets in probes:
        probe = bound.with_sets(sets)
        times = []
        for length in lengths:
            b = probe.with_experiment(probe.scenario.start_time + length, None)
            t0 = time.process_time()
            run_figures(b)
            times.append(time.process_time() - t0)
        slope = (times[1] - times[0]) / (lengths[1] - lengths[0]) if lengths[1] > lengths[0] else times[1] / lengths[1]
        slope = max(slope, 0.0)
        fixed.append(max(times[0] - slope * lengths[0], 0.0))
        per_case.append(fixed[-1] + slope * run_seconds)
    mean = float(np.mean(per_case))
    return CostEstimate(cases, run_seconds, mean, float(np.mean(fixed)), workers, cases * mean / max(workers, 1))


# ------------------------------------------------------------------------------ the study

@dataclass
class Operability:
    """The result of :func:`operability`: per cell and heading the figures and verdicts, the shares."""

    scenario: str
    scatter: ScatterDiagram
    study: Study
    criteria: Criteria
    cells: list[CellResult]
    headings: list
    seeds: list[int]
    sets: list[str]
    info: dict = field(default_factory=dict)
    paths: dict[str, Path] = field(default_factory=dict)

    def shares(self) -> dict:
        return {str(h): operable_share([c for c in self.cells if c.heading == h]) for h in self.headings}

    def summary(self) -> dict:
        crit = {k: v for k, v in asdict(self.criteria).items()}
        return {"scenario": self.scenario, "scatter": self.scatter.as_dict(),
                "study": {"duration_s": self.study.duration, "run_duration_s": self.study.run_length,
                          "seeds": self.seeds, "step_s": self.study.step, "gamma": self.study.gamma,
                          "headings_deg": self.headings, "coarse": self.study.run_length < self.study.duration},
                "criteria": crit, "sets": self.sets, "operability": self.shares(),
                "cells": [c.as_dict() for c in self.cells], "method": METHOD, **self.info}

    def csv_bytes(self) -> bytes:
        import csv
        import io

        cols = ["heading_deg", "hs_m", f"{self.scatter.kind.lower()}_s", "tp_s", "gamma", "probability", "status",
                "seeds_ok", "phi_mpm_deg", "phi_ddot_mpm", "rigid_phi_mpm_deg", "rigid_phi_ddot_mpm", "theta_rms_deg",
                "phi_rms_deg", "psi_mpm_deg", "travel_probability", "stop_seeds", "operable_isolated",
                "operable_rigid", "failing_isolated", "failing_rigid", "reason"]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for c in self.cells:
            f = c.figures
            vals = {"heading_deg": "" if c.heading is None else repr(c.heading), "hs_m": repr(c.cell.hs),
                    f"{self.scatter.kind.lower()}_s": repr(c.cell.period), "tp_s": repr(c.sea["Tp"]),
                    "gamma": repr(c.sea["gamma"]), "probability": repr(c.cell.probability), "status": c.status,
                    "seeds_ok": c.seeds_ok, "operable_isolated": int(c.isolated), "operable_rigid": int(c.rigid),
                    "failing_isolated": " ".join(c.failing.get("isolated", [])),
                    "failing_rigid": " ".join(c.failing.get("rigid", [])), "reason": c.reason}
            for k in cols:
                if k not in vals:
                    v = f.get(k)
                    vals[k] = "" if v is None else repr(float(v))
            w.writerow([vals[k] for k in cols])
        return buf.getvalue().encode()

    def markdown(self) -> str:
        s = self.summary()
        st = s["study"]
        c = self.criteria
        pct = lambda x: f"{100 * x:.1f} %"  # noqa: E731
        limits = [f"{k} <= {getattr(c, k):g} {LIMITS[k][1]}" for k in LIMITS if getattr(c, k) is not None]
        limits.append(f"travel: P(|psi| > {c.travel_limit_deg:g} deg in a sea state) <= {c.travel_probability:g}"
                      f" (isolated only)")
        lines = [f"# Operability of {self.scenario} over {self.scatter.name}", "",
                 f"Scatter diagram: {self.scatter.name} ({self.scatter.kind} columns, {len(self.scatter.cells())} sea "
                 f"states that occur, {self.scatter.total:g} occurrences). {self.scatter.source}".rstrip(), "",
                 f"Each cell: {len(self.seeds)} seeds of {st['run_duration_s']:g} s at a {st['step_s']:g} s step, the "
                 f"most probable maxima over a {st['duration_s']:g} s sea state" +
                 (" (coarse: maxima from shorter runs by Rice's formula)" if st["coarse"] else "") +
                 (f"; with {', '.join(self.sets)}" if self.sets else "") + ".", "",
                 "Criteria: " + "; ".join(limits) + ".", "",
                 "| heading | operable, isolated | operable, rigidly mounted | not simulated | beyond the RAO's range "
                 "| mechanism folded |", "|---|---|---|---|---|---|"]
        for h, o in s["operability"].items():
            lines.append(f"| {h if h != 'None' else 'scenario'} | {pct(o['isolated'])} | {pct(o['rigid'])} | "
                         f"{pct(o['failed'])} | {pct(o['beyond_rao'])} | {pct(o['beyond_mechanism'])} |")
        lines += ["", f"| Hs [m] | {self.scatter.kind} [s] | P | status | phi MPM [deg] | phi_ddot MPM [rad/s2] "
                      f"| rigid phi MPM [deg] | rigid phi_ddot MPM [rad/s2] | P(travel) | isolated | rigid |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        num = lambda v, f: "-" if v is None or not math.isfinite(v) else format(v, f)  # noqa: E731
        for cr in self.cells:
            f = cr.figures
            lines.append(f"| {cr.cell.hs:g} | {cr.cell.period:g} | {cr.cell.probability:.4f} | {cr.status} | "
                         f"{num(f.get('phi_mpm_deg'), '.2f')} | {num(f.get('phi_ddot_mpm'), '.4f')} | "
                         f"{num(f.get('rigid_phi_mpm_deg'), '.2f')} | {num(f.get('rigid_phi_ddot_mpm'), '.4f')} | "
                         f"{num(f.get('travel_probability'), '.3f')} | {'yes' if cr.isolated else 'no'} | "
                         f"{'yes' if cr.rigid else 'no'} |")
        other = [cr for cr in self.cells if cr.status != "ok"]
        if other:
            lines += ["", "Cells reported, not simulated as sea states of this model (counted as not operable):"]
            lines += [f"- Hs {cr.cell.hs:g} m, {self.scatter.kind} {cr.cell.period:g} s: {cr.status}: {cr.reason}"
                      for cr in other]
        lines += ["", "Methods:"] + [f"- {k}: {v}" for k, v in METHOD.items()]
        return "\n".join(lines) + "\n"

    def plot(self):
        from ..plots import operability_figure

        return operability_figure(self)

    def write(self, out) -> dict[str, Path]:
        from ..files import atomic_write_files, json_bytes
        from ..plots import png

        payload = {"operability.json": json_bytes(self.summary()), "operability.csv": self.csv_bytes(),
                   "operability.md": self.markdown().encode(), "operability.png": png(self.plot())}
        return atomic_write_files(out, payload)


METHOD = {
    "sea": "each cell the scenario's spectrum at the cell's Hs and Tp (a Tz column through the spectrum's Tz/Tp "
           "with its gamma, rockiso.models.sea_periods), synthesised over the scenario's band scaled with the peak "
           "frequency (omega/omega_p kept; a ship's RAO table keeps the scenario's band, its frequencies' range)",
    "statistics": short_term_figures.METHOD,
    "travel": "the probability that one sea state's max |psi| exceeds the travel limit: Gumbel fit of the runs' "
              f"block maxima ({EV_BLOCKS} a run, pooled over the seeds), extrapolated to the blocks of a whole sea "
              "state",
    "operability": "the occurrence-weighted share of the scatter diagram's sea states whose figures meet every "
                   "criterion; cells not simulated, beyond the RAO's linear range or with the mechanism folded "
                   "count as not operable (the last for the isolated payload only)",
}


def _sea_of(bound, wave: str) -> dict:
    out = {}
    for name, default in (("spectrum", JONSWAP), ("gamma", 3.3), ("Tp", None), ("omega_min", None),
                          ("omega_max", None), ("roll_model", 1)):
        v = parameter_value(bound, wave, name) if name in bound.component(wave).variables else default
        if v is None:
            raise RockisoError(f"scenario '{bound.scenario.name}': component '{wave}' has no parameter '{name}': "
                               f"operability needs the SeaWave's irregular sea")
        out[name] = float(v)
    return out


def operability(scenario, scatter: ScatterDiagram, criteria: Criteria, *, study: Study | None = None,
                sets=(), options: BatchOptions | None = None, cost=None) -> Operability:
    """The operability of ``scenario`` (a BoundScenario or what :func:`rockiso.run.prepare` takes) over
    ``scatter`` (module docstring). ``cost(estimate)`` is told the :class:`CostEstimate` before the
    first case runs."""
    options = options or BatchOptions()
    criteria = criteria.checked()
    study = (study or Study()).checked()
    bound, lay, seeds, _ = prepare_assessment(scenario, Ensemble(study.run_length, study.seeds, study.step), sets)
    wave = lay.wave
    sea = _sea_of(bound, wave)
    has_heading = "heading" in bound.component(wave).variables
    if study.headings and not has_heading:
        raise RockisoError(f"--headings: component '{wave}' has no parameter 'heading'")
    if study.headings == "all":
        table = rao_table(bound, wave)
        if table is None:
            raise RockisoError(f"--headings all: the sea of scenario '{bound.scenario.name}' is no roll RAO table's "
                               f"(roll_model 2, or --rao FILE): it has no headings to run")
        headings = [float(h) for h in table.heading]
    else:
        headings = list(study.headings) if study.headings else [None]
    gammas = "gamma" in bound.component(wave).variables
    cells = scatter.cells()
    runs = len(cells) * len(headings) * len(seeds)
    if runs > MAX_CASES:  # before the cases are listed, and said in operability's own options
        per = f" x --headings ({len(headings)})" if study.headings else ""
        raise RockisoError(f"--scatter {scatter.name} ({len(cells)} sea states that occur){per} x --seeds "
                           f"{len(seeds)} = {runs} runs; a study runs at most {MAX_CASES}: fewer seeds or headings, "
                           f"or a coarser table")
    seas = [cell_sea(c, scatter.kind, sea, study.gamma) for c in cells]
    names = [f"{wave}.Hs", f"{wave}.Tp", f"{wave}.omega_min", f"{wave}.omega_max"] + \
        ([f"{wave}.gamma"] if gammas and sea["spectrum"] == JONSWAP else []) + \
        ([f"{wave}.heading"] if headings != [None] else []) + [f"{wave}.seed"]
    values: dict[str, list[str]] = {n: [] for n in names}
    keys = []
    for ci, (cell, s) in enumerate(zip(cells, seas)):
        for h in headings:
            for seed in seeds:
                row = {f"{wave}.Hs": s["Hs"], f"{wave}.Tp": s["Tp"], f"{wave}.omega_min": s["omega_min"],
                       f"{wave}.omega_max": s["omega_max"], f"{wave}.gamma": s["gamma"], f"{wave}.heading": h,
                       f"{wave}.seed": seed}
                for n in names:
                    values[n].append(str(int(row[n])) if n.endswith(".seed") else repr(float(row[n])))
                keys.append((ci, h))
    axes = [SweepAxis(n, tuple(v)) for n, v in values.items()]
    if cost is not None:
        order = sorted(range(len(cells)), key=lambda i: cells[i].hs)
        picks = sorted({order[0], order[len(order) // 2], order[-1]})
        per_cell = len(headings) * len(seeds)  # the cases of a cell follow each other
        probes = [[f"{n}={values[n][i * per_cell]}" for n in names] for i in picks]
        workers = options.workers or _default_workers(len(keys))
        cost(estimate_cost(bound, probes, study.run_length, len(keys), workers))
    out = options.out_path
    if out is not None:
        for name in OPERABILITY_FILES:
            if (out / name).is_dir():
                raise RockisoError(f"--out {out}: {out / name} is a folder")
    check_runs(bound)  # what no cell could run is run's one line, before a worker starts
    t0 = time.monotonic()
    res = run_sweep(bound, axes, mode="zip", case_function=operability_case, own_files=OPERABILITY_FILES,
                    options=options)
    wall = time.monotonic() - t0
    rows = sorted(res.rows, key=lambda r: r["case"])
    check_some_ran(rows, "runs of the study")
    by: dict = {}
    for key, row in zip(keys, rows):
        by.setdefault(key, []).append(row)
    results = [_cell_result(cells[ci], h, seas[ci], by[(ci, h)], study, criteria)
               for ci in range(len(cells)) for h in headings]
    cpu = float(sum(r.get("case_seconds", 0.0) for r in rows if not r.get("error")))
    workers = res.info.get("workers") or 1
    info = {"executor": options.executor, "workers": workers, "resumed": res.info.get("resumed", 0),
            "timing": {"wall_s": wall, "cases": len(rows), "case_cpu_s": cpu,
                       "projected_wall_s": {str(n): _projected(rows, n) for n in (workers, 64)},
                       "method": "case_cpu_s: the CPU time of the cases in their workers (resumed ones included); "
                                 "projected_wall_s: those times dealt to N workers longest first, each on a core "
                                 "of its own (the workers' start, a few seconds each, is not in it)"}}
    info["provenance"] = provenance(bound, seeds=seeds)
    op = Operability(bound.scenario.name, scatter, study, criteria, results, headings, seeds, list(sets), info)
    if out is not None:
        try:
            op.paths = {**res.paths, **op.write(out)}
        except OSError as exc:
            raise RockisoError(f"--out {out}: cannot write the operability study: {exc.strerror or exc}") from None
    return op


def _default_workers(cases: int) -> int:
    import os

    return max(1, min(cases, os.cpu_count() or 1))


def _projected(rows: list[dict], workers: int) -> float:
    """The wall time of the cases' measured times dealt to ``workers`` workers, longest first."""
    times = sorted((float(r.get("case_seconds", 0.0)) for r in rows if not r.get("error")), reverse=True)
    load = np.zeros(max(1, workers))
    for t in times:
        load[int(np.argmin(load))] += t
    return float(load.max())
