"""rockiso design as a designer relies on it: the scenario it writes carries every --set and the
ship's RAO and runs as written (and its assessment is the design point's); every --vary parameter
reaches the FMU (the point's figures are those of a run with that value set) or is refused; the
recommendation lies inside the region, away from the grid's end where the region's extent is not
known, and a best point on the grid's edge says which way to extend the grid."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rockiso.analysis.assess import Ensemble, assess
from rockiso.analysis.design import design, recommend
from rockiso.cli import main
from rockiso.run import load, prepare, run_bound
from rockiso.sweep import BatchOptions

DURATION = 60.0
STEP = 0.1
ONE = Ensemble(DURATION, 1, STEP)  # one seed of a minute: what a design point's figures are checked on


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


def _reduction(scenario, sets, fmu_dir) -> float:
    """1 - rms(phi)/rms(theta) over the second half of one run, from its rows."""
    res = run_bound(prepare(scenario, stop_time=DURATION, step=STEP, sets=list(sets), fmu_dir=fmu_dir))
    st = res.time >= 0.5 * DURATION - 1e-9
    return float(1 - np.sqrt(np.sum(res["isolator.phi"][st] ** 2) / np.sum(res["wave.theta"][st] ** 2)))


def _param(scn, comp: str, name: str):
    p = scn.component(comp).parameters.get(name)
    return None if p is None else p.value


def test_the_designed_scenario_carries_every_set_and_the_rao_and_runs(fmu_dir, tmp_path, monkeypatch, capsys):
    out = tmp_path / "d"
    sets = ["wave.Hs=2.5", "wave.Tp=9", "isolator.c=12"]
    d = design(prepare("sea-state-5-barge", fmu_dir=fmu_dir), ["isolator.c_t=0.05,0.1"], ensemble=ONE, sets=sets,
               threshold=-0.9, travel_limit_deg=180, options=BatchOptions(workers=2, out=out))
    assert d.recommended is not None
    scn = load(out / "scenario")
    assert _param(scn, "wave", "Hs") == 2.5 and _param(scn, "wave", "Tp") == 9.0
    assert _param(scn, "isolator", "c") == 12.0
    assert _param(scn, "isolator", "c_t") == d.recommended["isolator.c_t"]
    barge = load("sea-state-5-barge")
    assert (out / "scenario" / "resources" / "roll_rao.csv").read_bytes() == \
        (barge.root / "resources" / "roll_rao.csv").read_bytes()
    # runs as written, from another folder
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["run", str(out / "scenario"), "--stop-time", "5", "--out", "r", "--fmu-dir", str(fmu_dir)]) == 0
    capsys.readouterr()
    # and its assessment is the design point's: the same seed, the same figures
    a = assess(prepare(out / "scenario", fmu_dir=fmu_dir), ensemble=ONE, sensitivity=False)
    assert a.rows[0]["isolator.phi:reduction"] == pytest.approx(d.recommended["reduction_min"], abs=1e-12)


def test_a_varied_phi0_reaches_the_fmu(fmu_dir):
    d = design(prepare("sea-state-5", fmu_dir=fmu_dir), ["isolator.phi0=0,0.3"], ensemble=ONE, threshold=-0.9,
               travel_limit_deg=180, options=BatchOptions(workers=2))
    by = {p["isolator.phi0"]: p for p in d.points}
    for phi0 in (0.0, 0.3):
        ref = _reduction("sea-state-5", [f"isolator.phi0={phi0!r}"], fmu_dir)
        assert by[phi0]["reduction_min"] == pytest.approx(ref, abs=1e-12), phi0
    assert by[0.0]["reduction_min"] != by[0.3]["reduction_min"]


@pytest.mark.parametrize("vary, sets, words", [
    (["isolator.dh=0,1e-5"], ["isolator.h=-0.0368"], ["--set isolator.h", "isolator.dh"]),
    (["isolator.c_t=0.01,0.02"], ["isolator.c_t=0.5"], ["--set isolator.c_t", "--vary isolator.c_t"]),
])
def test_a_set_the_grid_would_override_is_refused(vary, sets, words, fmu_dir, tmp_path):
    from rockiso.errors import RockisoError

    with pytest.raises(RockisoError) as e:
        design(prepare("sea-state-5", fmu_dir=fmu_dir), vary, ensemble=ONE, sets=sets,
               options=BatchOptions(out=tmp_path / "x"))
    for w in words:
        assert w in str(e.value)
    assert not (tmp_path / "x").exists()


def _grid(shape, inside_fn):
    idx = np.indices(shape)
    return inside_fn(*idx)


def test_the_recommendation_keeps_away_from_the_grids_end():
    # a region that reaches the grid's lower end along axis 0 (inside for i <= 4 of 0..9): the point
    # farthest from the known edge (i = 5 outside) *and* from the grid's end is in the middle of 0..4,
    # not i = 0, whose distance to the (unknown) region's edge is nothing known
    inside = _grid((10,), lambda i: i <= 4)
    r = recommend(inside, np.zeros(10))
    assert r.index == (2,)
    assert r.extend == {}  # the best point is not on the grid's edge


def test_a_best_point_on_the_grids_edge_says_which_way_to_extend():
    # only the last two points of 0..5 are inside (the region continues beyond the grid's upper end)
    inside = _grid((6, 3), lambda i, j: (i >= 4) & (j >= 0))
    r = recommend(inside, np.zeros((6, 3)))
    assert r.index[0] in (4, 5) and r.index[1] == 1
    assert r.extend == {0: "up"} or (r.index[0] == 4 and r.extend == {})
    # the one inside point at the corner: extend both ways it touches
    inside = _grid((3, 3), lambda i, j: (i == 0) & (j == 2))
    r = recommend(inside, np.zeros((3, 3)))
    assert r.index == (0, 2) and r.extend == {0: "down", 1: "up"}


def test_the_whole_grid_inside_is_said():
    inside = np.ones((3, 4), dtype=bool)
    r = recommend(inside, np.zeros((3, 4)))
    assert r.index == (1, 1) or r.index == (1, 2)
    assert r.no_edge  # no edge of the region inside the grid: the margins are lower bounds


def test_a_single_valued_axis_is_not_an_edge():
    inside = _grid((5, 1), lambda i, j: i <= 3)
    r = recommend(inside, np.zeros((5, 1)))
    assert r.index == (1, 0) or r.index == (2, 0)
    assert 1 not in r.extend


def test_the_markdown_names_the_direction_to_extend(fmu_dir, tmp_path):
    # two points, both inside: the best is on the grid's edge whichever it is
    d = design(prepare("sea-state-5", fmu_dir=fmu_dir), ["isolator.c_t=0.003,0.01"], ensemble=ONE,
               threshold=-0.9, travel_limit_deg=180, options=BatchOptions(workers=2, out=tmp_path / "d"))
    md = d.markdown()
    assert "extend the grid" in md and "isolator.c_t" in md
    s = json.loads((tmp_path / "d" / "design.json").read_text())
    assert s["recommended"]["on_grid_edge"] and s["extend"]
    assert "at least 0.0" not in md


def _other_value(v) -> float | None:
    """A value of the Real parameter ``v`` other than its start, inside its range."""
    start = float(v.start) if v.start is not None else 0.0
    lo = float(v.min) if v.min is not None else -math.inf
    hi = float(v.max) if v.max is not None else math.inf
    for cand in (start * 1.05 if start else 1e-3, start * 0.95 if start else -1e-3, 0.5 * (lo + hi)):
        if lo <= cand <= hi and cand != start and math.isfinite(cand):
            return cand
    return None


def test_every_real_isolator_parameter_reaches_the_run(fmu_dir):
    # the class, not the case: for each Real parameter design can vary, a design case with it set runs
    # what a run with that --set runs (same figures, or the same refusal)
    from rockiso.analysis.assess import layout
    from rockiso.analysis.design import design_case
    from rockiso.errors import RockisoError

    bound = prepare("sea-state-5", stop_time=30.0, step=STEP, fmu_dir=fmu_dir)
    iso = layout(bound).isolator
    reals = {n: v for n, v in bound.component(iso).variables.items() if v.causality == "parameter" and v.type == "Real"}
    assert len(reals) > 10
    checked = 0
    for name, v in sorted(reals.items()):
        value = _other_value(v)
        if value is None:
            continue
        sets = [f"{iso}.{name}={value!r}"]
        try:
            res = run_bound(bound.with_sets(sets))
        except RockisoError:
            with pytest.raises(RockisoError):
                design_case(bound, sets)
            continue
        st = res.time >= 15.0 - 1e-9
        ref = float(1 - np.sqrt(np.sum(res["isolator.phi"][st] ** 2) / np.sum(res["wave.theta"][st] ** 2)))
        row = design_case(bound, sets)
        assert row["isolator.phi:reduction"] == pytest.approx(ref, abs=1e-12, nan_ok=True), name
        checked += 1
    assert checked > 10


def _rows(mu: float, beta: float, seeds: int, rng, clip: float | None = None, force: float | None = None):
    """Design rows whose psi block maxima (deg) are Gumbel(mu, beta) draws; reductions that hold."""
    from rockiso.analysis.assess import EV_BLOCKS

    rows = []
    for s in range(seeds):
        b = rng.gumbel(mu, beta, EV_BLOCKS)
        if clip is not None:
            b = np.minimum(b, clip)
        if force is not None and s == 0:
            b[3] = force
        rows.append({"isolator.phi:reduction": 0.6, "isolator.phi:reduction_short": 0.6, "drift_fraction": 0.01,
                     "max_psi": math.radians(b.max()),
                     **{f"psi_block_max_{i:02d}": math.radians(v) for i, v in enumerate(b)}})
    return rows


def test_travel_is_judged_by_the_fitted_probability_not_the_worst_seed():
    from rockiso.analysis.design import judge_point

    rng = np.random.default_rng(12)
    # blocks Gumbel(30, 3): one run of 10 blocks exceeds 45 deg with probability 1 - exp(-10 e^-5) = 6.5 %;
    # one seed's maximum is made 46 deg: the worst seed is over, the fit says the point holds its travel
    low = judge_point(_rows(30.0, 3.0, 10, rng, force=46.0), "isolator.phi", 0.5, 45.0, 0.10)
    assert low["max_psi_deg_max"] >= 46.0 and low["travel_probability"] < 0.10 and low["inside"]
    # blocks Gumbel(38, 2): 26 % of runs exceed 45 deg; every seed's maximum clipped below it: the worst seed
    # is within, the fit says the point overtravels in a quarter of the sea states
    high = judge_point(_rows(38.0, 2.0, 10, rng, clip=44.9), "isolator.phi", 0.5, 45.0, 0.10)
    assert high["max_psi_deg_max"] < 45.0 and high["travel_probability"] > 0.10 and not high["inside"]
    # the exact probabilities the fits estimate, within their sampling spread
    assert low["travel_probability"] == pytest.approx(-math.expm1(-10 * math.exp(-5)), abs=0.06)


def test_design_with_a_users_rao_from_any_folder_writes_a_scenario_that_runs(fmu_dir, tmp_path, monkeypatch, capsys):
    barge = load("sea-state-5-barge")
    mine = tmp_path / "ship data" / "my roll rao.csv"
    mine.parent.mkdir()
    mine.write_bytes((barge.root / "resources" / "roll_rao.csv").read_bytes())
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code = main(["design", "sea-state-5", "--rao", str(mine), "--set", "wave.Hs=2.5", "--vary", "isolator.c_t=0.05,0.1",
                 "--duration", "60", "--seeds", "1", "--step", "0.1", "--threshold", "-0.9", "--travel-limit", "180",
                 "--out", "d", "--fmu-dir", str(fmu_dir)])
    capsys.readouterr()
    assert code == 0
    scn = load(work / "d" / "scenario")
    wave = scn.component("wave").parameters
    assert wave["Hs"].value == 2.5 and wave["roll_model"].value == 2
    assert (work / "d" / "scenario" / "resources" / wave["rao_file"].value).read_bytes() == mine.read_bytes()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["run", str(work / "d" / "scenario"), "--stop-time", "5", "--out", "r", "--fmu-dir", str(fmu_dir)]) == 0
