"""rockiso assess and rockiso design on short sea states: the same numbers serially, on the local pool
and on a real Dask cluster on loopback; a resumed assessment gives the same table; the design's edge
where the pure model (no FMU) puts it; the recommended scenario runs; bad input is one line and no
files."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy import optimize

from rockiso.analysis.assess import (CURVE_POINTS, EV_BLOCKS, PERTURBATION, Ensemble, assess, assess_case,
                                     prepare_assessment)
from rockiso.analysis.design import critical_height, design
from rockiso.cli import main
from rockiso.models.qzs_dynamics import FullMechanism, simulate
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.sea_wave import IrregularSea
from rockiso.run import prepare, run_bound
from rockiso.sweep import BatchOptions

DURATION = 60.0  # s: a short sea state (the ramp is 30 s)
STEP = 0.05


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


@pytest.fixture(scope="module")
def pooled(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("assess") / "a"
    return assess(prepare("sea-state-5", fmu_dir=fmu_dir), ensemble=Ensemble(DURATION, 2, STEP),
                  options=BatchOptions(workers=2, out=out)), out


def _figures(row: dict) -> dict:
    # NaN (a spectrum band without a frequency in a short run) as None, so that equal rows compare equal
    return {k: None if math.isnan(v) else v for k, v in row.items() if isinstance(v, float) and k != "case"}


def test_serial_pool_and_dask_give_the_same_numbers(pooled, fmu_dir):
    a, _ = pooled
    assert not a.failed and a.seeds == [5, 6]  # the scenario's own seed, then the next
    bound, lay, seeds, _ = prepare_assessment(prepare("sea-state-5", fmu_dir=fmu_dir), Ensemble(DURATION, 2, STEP))
    serial = [assess_case(bound, [f"wave.seed={s}", f"isolator.phi0={PERTURBATION if i == 0 else 0.0!r}"])
              for i, s in enumerate(seeds)]
    dask = assess(prepare("sea-state-5", fmu_dir=fmu_dir), ensemble=Ensemble(DURATION, 2, STEP),
                  options=BatchOptions(executor="dask", workers=2))
    for r_pool, r_serial, r_dask in zip(a.rows, serial, dask.rows):
        assert _figures(r_pool) == _figures(r_serial) == _figures(r_dask)
    assert a.summary() == {**dask.summary(), "executor": "local"}


def test_assessment_figures(pooled):
    a, out = pooled
    s = a.summary()
    # the short runs hold: 64 % as rockiso run says for the first minutes, no drift, the pair agrees
    assert s["verdict"] == "holds"
    assert 0.6 < s["reduction"]["p10"] <= s["reduction"]["median"] <= s["reduction"]["p90"] < 0.7
    assert s["drift_fraction"] < 0.05 and s["sensitivity"]["whole_run"]
    assert s["sensitivity"]["max_difference_rad"] < 1e-6
    m = s["max_psi_deg"]
    assert 15 < m["median"] < 35 and math.isfinite(m["mpm"]) and m["mpm_error"] > 0
    assert m["fit"]["n_maxima"] == 2 * EV_BLOCKS
    # a reduction is the rms over the run's second half, as rockiso run's rms_reduction
    run = run_bound(prepare("sea-state-5", stop_time=DURATION, step=STEP)).summary()["outputs"]["isolator.phi"]
    assert a.rows[0]["isolator.phi:reduction"] == pytest.approx(run["rms_reduction"], abs=1e-12)
    assert a.rows[0]["max_phi"] == pytest.approx(run["peak"], abs=1e-15)
    assert a.rows[0][f"curve_{CURVE_POINTS:02d}"] == pytest.approx(run["rms_reduction"], abs=1e-12)
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert {"assess.json", "assess.csv", "assess.md", "assess.png", "sweep.csv", "sweep.json"} <= set(names)
    rows = list(csv.DictReader((out / "assess.csv").open()))
    assert [r["seed"] for r in rows] == ["5", "6"]
    assert float(rows[0]["max_psi_deg"]) == pytest.approx(math.degrees(a.rows[0]["max_psi"]))


def test_travel_against_the_limit(pooled):
    import dataclasses

    from scipy import stats

    a, out = pooled
    s = a.summary()
    assert s["travel"]["limit_deg"] == 45.0 and s["travel"]["seeds"] == 2
    largest = max(math.degrees(r["max_psi"]) for r in a.rows)
    assert s["travel"]["largest_deg"] == pytest.approx(largest, rel=1e-12)
    assert "Travel: max |psi| beyond the 45 deg travel limit" in (out / "assess.md").read_text()
    fit = s["max_psi_deg"]["fit"]
    # a limit between the two seeds' maxima: one seed over; the probability is 1 - F^10 of the fit
    lo, hi = sorted(math.degrees(r["max_psi"]) for r in a.rows)
    for limit, over in ((0.5 * (lo + hi), 1), (0.5 * lo, 2), (hi + 1.0, 0)):
        t = dataclasses.replace(a, travel_limit_deg=limit).summary()["travel"]
        assert t["seeds_over"] == over
        expected = 1.0 - stats.gumbel_r.cdf(limit, fit["mu"], fit["beta"]) ** EV_BLOCKS
        assert t["p_exceed"] == pytest.approx(expected, rel=1e-9, abs=1e-15)
    assert json.loads((out / "assess.json").read_text())["travel"]["seeds_over"] == s["travel"]["seeds_over"]


def test_resuming_gives_the_same_table(pooled, fmu_dir):
    a, out = pooled
    table = (out / "assess.csv").read_bytes()
    sweep = out / "sweep.csv"
    lines = sweep.read_text().splitlines(keepends=True)
    sweep.write_text("".join(lines[:-1]))  # the last seed lost, as when interrupted
    again = assess(prepare("sea-state-5", fmu_dir=fmu_dir), ensemble=Ensemble(DURATION, 2, STEP),
                   options=BatchOptions(workers=1, out=out))
    assert again.info["resumed"] == 1
    assert (out / "assess.csv").read_bytes() == table


def test_resuming_a_finished_assessment_runs_nothing(pooled, fmu_dir):
    # only the sensitivity pair's row has the agree_* cells; the other seeds' rows have none, by design,
    # and must count as done (they were judged by every column of the table, and run again)
    a, out = pooled
    table = (out / "assess.csv").read_bytes()
    events = []
    again = assess(prepare("sea-state-5", fmu_dir=fmu_dir), ensemble=Ensemble(DURATION, 2, STEP),
                   options=BatchOptions(workers=1, out=out, events=events.append))
    assert again.info["resumed"] == 2
    assert not [e for e in events if getattr(e, "kind", "") == "started"]
    assert (out / "assess.csv").read_bytes() == table


def _pure_reduction(c_t: float, duration: float) -> float:
    """The pure model (FullMechanism, solve_ivp; the paper's isolator with c_t) under sea state 5's
    theta(t) (seed 5, the SeaWave's parameters of scenarios/sea-state-5-bare): the rms reduction over
    the second half on the 0.05 s grid."""
    sea = IrregularSea(Hs=3.25, Tp=9.7, spectrum=2, gamma=3.3, seed=5, ramp_time=30.0, roll_period=8.0,
                       roll_damping=0.1, slope_factor=1.0)
    r = simulate(FullMechanism(IsolatorParameters(k=200.0, c=10.0, c_t=c_t)), sea, duration, dt_out=STEP,
                 rtol=1e-9, atol=1e-11)
    st = r.t >= duration / 2 - 1e-9
    return float(1 - np.sqrt(np.sum(r.phi[st] ** 2) / np.sum(r.theta[st] ** 2)))


@pytest.mark.slow
def test_design_brackets_the_edge_of_the_pure_model_and_its_scenario_runs(fmu_dir, tmp_path, capsys):
    dur, grid = 120.0, [0.01, 0.1, 0.2, 0.4]
    out = tmp_path / "d"
    d = design(prepare("sea-state-5-bare", fmu_dir=fmu_dir), ["isolator.c_t=" + ",".join(map(str, grid))],
               ensemble=Ensemble(dur, 1, STEP), threshold=0.5, options=BatchOptions(workers=2, out=out))
    reds = [p["reduction_min"] for p in d.points]
    for c_t, red in zip(grid, reds):  # each point against the pure model
        assert red == pytest.approx(_pure_reduction(c_t, dur), abs=2e-3)
    edge = optimize.brentq(lambda c: _pure_reduction(c, dur) - 0.5, grid[0], grid[-1], xtol=1e-3)
    inside = [p["isolator.c_t"] for p in d.points if p["inside"]]
    outside = [p["isolator.c_t"] for p in d.points if not p["inside"]]
    assert inside and outside and max(inside) < edge < min(outside)
    m = d.margins["isolator.c_t"]["up"]  # the recommended design is inside, its margin brackets the edge
    rec = d.recommended["isolator.c_t"]
    assert rec in inside and (m["inside"], m["outside"]) == (max(inside), min(outside))
    assert rec + m["at_least"] < edge < rec + m["at_most"]
    assert d.extend == ({"isolator.c_t": "down"} if rec == grid[0] else {})
    assert (out / "recommended.ssv").is_file() and (out / "design.png").is_file()
    scn = out / "scenario"
    assert main(["run", str(scn), "--stop-time", "5", "--step", "0.05", "--out", str(tmp_path / "r")]) == 0
    assert main(["assess", str(scn), "--duration", "20", "--seeds", "1", "--out", str(tmp_path / "a"),
                 "--fmu-dir", str(fmu_dir)]) == 0
    assert "Verdict" in capsys.readouterr().out


def test_dh_is_an_offset_from_the_critical_height(fmu_dir):
    h_c = critical_height({"k": 200.0, "c": 10.0})
    assert h_c == pytest.approx(IsolatorParameters().h, abs=1e-15) and h_c == pytest.approx(-0.036870, abs=1e-6)


BAD = {
    "duration under Tp": (["assess", "--duration", "5", "--seeds", "1"], ["--duration 5 s", "peak period Tp = 9.7 s"]),
    "zero seeds": (["assess", "--duration", "60", "--seeds", "0"], ["--seeds 0", "whole number 1 <= N <= 100000"]),
    # the seed list was built in memory (MemoryError traceback under 2 GB), 150000 seeds accepted
    "2e9 seeds": (["assess", "--duration", "60", "--seeds", "2000000000"], ["--seeds 2000000000", "1 <= N <= 100000"]),
    "150000 seeds": (["design", "--vary", "isolator.c_t=0,0.01", "--duration", "60", "--seeds", "150000"],
                     ["--seeds 150000", "1 <= N <= 100000"]),
    # the seeds past 32 bits: said as --seeds, not as a --set wave.seed=2147483648 the user never gave
    "seeds past 32 bits": (["assess", "--duration", "60", "--seeds", "100", "--set", "wave.seed=2147483600"],
                           ["--seeds 100", "wave.seed = 2147483600 to 2147483699", "beyond 2147483647"]),
    # the messages name what the user gave: --duration (not --stop-time), the --vary value (not a --set
    # isolator.h the design computed), no case with the phi0 perturbation the user never gave
    "duration off the grid": (["assess", "--duration", "60", "--step", "0.07", "--seeds", "1"],
                              ["--duration 60 s is not a whole number of steps of 0.07 s (--step)"]),
    "stiff assess": (["assess", "--duration", "3h", "--seeds", "1", "--set", "isolator.c_t=1e6"],
                     ["of each seed's run", "shorten --duration to at most 8.73 s"]),
    "stiff design point": (["design", "--vary", "isolator.c_t=1e5,1e6", "--duration", "3h", "--seeds", "1"],
                           ["--vary isolator.c_t=100000.0: component 'isolator'", "shorten --duration to at most"]),
    "dh out of range": (["design", "--vary", "isolator.dh=0,10", "--duration", "60", "--seeds", "1"],
                        ["--vary isolator.dh: 10.0 is out of range: valid is ", " <= dh <= "]),
    "c_t out of range": (["design", "--vary", "isolator.c_t=-1,1", "--duration", "60", "--seeds", "1"],
                         ["--vary isolator.c_t: -1.0 is out of range: valid is 0 <= c_t <= "]),
    # a design's grid x seeds, bounded in its own terms (the sweep's message named --param)
    "design runs": (["design", "--vary", "isolator.dh=0:1e-4:33285", "--duration", "60", "--seeds", "4"],
                    ["--vary isolator.dh (33285) x --seeds 4 = 133140 runs", "at most 100000"]),
    "bad duration": (["assess", "--duration", "3 weeks"], ["--duration '3 weeks'", "3h"]),
    "unknown parameter": (["design", "--vary", "isolator.nope=1,2", "--duration", "60", "--seeds", "1"],
                          ["'nope' is not a Real parameter of the isolator", "dh"]),
    "not the isolator": (["design", "--vary", "wave.Hs=1,2", "--duration", "60", "--seeds", "1"],
                         ["only the isolator's parameters", "'isolator'"]),
    "assess travel limit": (["assess", "--duration", "60", "--seeds", "1", "--travel-limit", "200"],
                            ["--travel-limit 200.0", "0 < limit <= 180 deg"]),
    "travel limit 0": (["design", "--vary", "isolator.c_t=0,0.01", "--travel-limit", "0", "--duration", "60",
                        "--seeds", "1"], ["--travel-limit 0", "0 < limit <= 180 deg"]),
    "dh with a fixed h": (["design", "--vary", "isolator.dh=0,1e-5", "--set", "isolator.h=-0.0368", "--duration",
                           "60", "--seeds", "1"], ["--set isolator.h=-0.0368 fixes isolator.h = -0.0368 m",
                                                   "state the load height as isolator.dh"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_and_no_files(case, tmp_path, capsys, fmu_dir):
    argv, expected = BAD[case]
    out = tmp_path / "out"
    code = main(argv + ["--out", str(out), "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    for text in expected:
        assert text in err
    for never in ("--param", "--set wave.seed=", "--zip", "--stop-time", "phi0=1e-09", "the case", "--set 'isolator.h"):
        assert never not in err, err
    assert not out.exists()


def test_the_scenario_is_bound_once_per_process_its_sets_applied_once(fmu_dir, monkeypatch):
    """An assessment of N seeds binds its scenario once in the host and once in each worker process
    (it was 3N + 2 binds for N seeds: every case bound in the host, twice in its worker), applies the
    user's --set once in the host (it was N + 2 times) and reads --duration once."""
    import rockiso.analysis.assess as assess_module
    import rockiso.binding as binding
    import rockiso.run as run_module
    from rockiso.export import ssp_bytes
    from rockiso.sweep.worker import run_case

    counts = {"bind": 0, "set": 0, "duration": 0}

    def counted(name, real):
        def call(*args, **kwargs):
            if name != "set" or args[1] == "isolator.c_t=0.01":
                counts[name] += 1
            return real(*args, **kwargs)
        return call

    monkeypatch.setattr(run_module, "bind", counted("bind", binding.bind))  # what prepare calls
    monkeypatch.setattr(binding, "_apply_set", counted("set", binding._apply_set))
    monkeypatch.setattr(assess_module, "parse_duration", counted("duration", assess_module.parse_duration))
    ensemble = Ensemble(20.0, 3, 0.1)
    a = assess(prepare("sea-state-5", fmu_dir=fmu_dir), ensemble=ensemble, sets=["isolator.c_t=0.01"],
               options=BatchOptions(workers=1))
    assert not a.failed and len(a.rows) == 3
    assert counts == {"bind": 1, "set": 1, "duration": 1}
    # a worker process: its cases apply their own sets to the scenario it bound once
    bound, _, seeds, _ = prepare_assessment(prepare("sea-state-5", fmu_dir=fmu_dir), ensemble)
    counts["bind"] = 0
    archive = ssp_bytes(bound)
    rows = [run_case({"index": i, "case": {}, "sets": [f"wave.seed={s}", "isolator.phi0=0.0"],
                      "digest": f"test-bind-once-{id(archive)}", "origin": "sea-state-5", "function": assess_case},
                     archive) for i, s in enumerate(seeds)]
    assert [r["error"] for r in rows] == ["", "", ""] and counts["bind"] == 1
    # and each case is what a run bound on its own gives (the sets of the case applied to a copy)
    run = run_bound(prepare("sea-state-5", stop_time=20.0, step=0.1, sets=[f"wave.seed={seeds[1]}"], fmu_dir=fmu_dir))
    assert rows[1]["isolator.phi:reduction"] == pytest.approx(run.summary()["outputs"]["isolator.phi"]["rms_reduction"],
                                                              abs=1e-12)


# ----------------------------------------------------------------------------- nothing to run, nothing left
@pytest.mark.parametrize("command", ["assess", "design"])
def test_an_ensemble_no_case_of_which_can_run_is_refused_up_front_as_run_refuses_it(command, tmp_path, capsys,
                                                                                    fmu_dir, monkeypatch):
    """Every seed failed (a bad RAO table): assess started its workers, printed a table of 'nan %',
    wrote NaN assess.json/.md/.png with a matplotlib warning, and gave the reason only in assess.csv.
    A heading outside the barge's table is refused by the FMU itself, at its initialization."""
    import rockiso.analysis.assess as assess_module
    import rockiso.analysis.design as design_module

    for module in (assess_module, design_module):
        monkeypatch.setattr(module, "run_sweep", lambda *a, **k: pytest.fail("workers started"))
    out = tmp_path / "out"
    extra = ["--vary", "isolator.c_t=0.003,0.01"] if command == "design" else []
    code = main([command, "sea-state-5-barge", *extra, "--set", "wave.heading=45", "--duration", "60",
                 "--seeds", "2", "--out", str(out), "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "heading = 45.0 deg is out of range: valid is 90 deg <= heading <= 180 deg" in err[0], err
    capsys.readouterr()
    assert main(["run", "sea-state-5-barge", "--set", "wave.heading=45", "--stop-time", "1", "--out",
                 str(tmp_path / "run"), "--fmu-dir", str(fmu_dir)]) == 2
    assert "heading = 45.0 deg is out of range: valid is 90 deg <= heading <= 180 deg" in capsys.readouterr().err
    assert not out.exists()


def test_no_report_is_written_of_an_ensemble_every_case_of_which_failed():
    from rockiso.analysis.assess import check_some_ran
    from rockiso.errors import RockisoError

    with pytest.raises(RockisoError, match=r"every one of the 2 seeds failed, the first with: RockisoError: x"):
        check_some_ran([{"error": "RockisoError: x"}, {"error": "RockisoError: y"}], "seeds")
    check_some_ran([{"error": "RockisoError: x"}, {"error": ""}], "seeds")  # one ran: reported


def test_an_assessment_removes_every_stale_temporary_of_its_folder(fmu_dir, tmp_path, capsys):
    """Killed runs leave .<file>.<random>.part and its .lock: the assessment's own (assess.json)
    were never removed, and a stale .sweep.csv.*.part lost only its .part, not its .lock."""
    out = tmp_path / "a"
    argv = ["assess", "--duration", "20", "--seeds", "1", "--out", str(out), "--fmu-dir", str(fmu_dir)]
    assert main(argv) == 0
    stale = [f".{name}.0123456789ab{suffix}" for name in ("assess.json", "assess.png", "sweep.csv", "sweep.json")
             for suffix in (".part", ".lock")]
    for name in stale:
        (out / name).write_text("left by a killed run")
    capsys.readouterr()
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "rockiso assess: nothing to run: all 1 cases are done" in err, err  # named after the command given
    assert "rockiso sweep:" not in err
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [".sweep.lock"]


def test_an_assessment_runs_a_component_with_any_name_a_scenario_may_give_it(fmu_dir, tmp_path, capsys):
    """A component named w"a,v&<>'$e runs (rockiso run), but assess and sweep refused it as a
    malformed --set: every case's sets named it."""
    from xml.sax.saxutils import quoteattr

    from cosim_helpers import copy_scenario
    from rockiso.scenario import SSD_NAME

    name = "w\"a,v&<>'$e"
    folder = copy_scenario("sea-state-5", tmp_path)
    ssd = folder / SSD_NAME
    text = ssd.read_text()
    for attribute in ("name", "startElement", "endElement"):
        text = text.replace(f'{attribute}="wave"', f"{attribute}={quoteattr(name)}")
    ssd.write_text(text)
    a = assess(prepare(folder, fmu_dir=fmu_dir), ensemble=Ensemble(20.0, 1, 0.1), sets=[f"{name}.Hs=3.0"],
               options=BatchOptions(workers=1))
    assert not a.failed and math.isfinite(a.rows[0]["isolator.phi:reduction"]), a.rows


def test_a_large_design_says_at_once_that_it_checks_its_points(fmu_dir, tmp_path, monkeypatch):
    """A 99,855-case design grid spent minutes checking its cases before its first line."""
    import rockiso.analysis.design as design_module

    events = []
    monkeypatch.setattr(design_module, "run_sweep", lambda *a, **k: pytest.fail("checked: enough"))
    with pytest.raises(BaseException):
        design(prepare("sea-state-5", fmu_dir=fmu_dir), ["isolator.c_t=0.003:0.03:1200"],
               ensemble=Ensemble(20.0, 1, 0.1), options=BatchOptions(events=events.append))
    assert events and events[0].kind == "checking" and "1200 design points" in events[0].message
