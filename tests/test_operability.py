"""rockiso operability: a cell's sea from the scatter diagram (T_z -> T_p, DNV's gamma, the band), the
verdicts and shares against hand-made cells, the rigidly mounted payload against the pure sea model
it then moves with, cells the models cannot stand for reported (not dropped), resume, Dask, and bad
input in one line."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rockiso.analysis.operability import (Cell, CellResult, Criteria, Study, cell_sea, judge, operability,
                                          operable_share, parse_limits)
from rockiso.analysis.scatter import parse_scatter
from rockiso.cli import main
from rockiso.errors import RockisoError
from rockiso.models.sea_periods import tz_from_tp
from rockiso.models.sea_wave import dnv_gamma, make_excitation
from rockiso.models.short_term import ShortTerm, most_probable_maximum
from rockiso.run import prepare
from rockiso.sweep import BatchOptions

SEA = {"spectrum": 2, "gamma": 3.3, "Tp": 9.7, "omega_min": 0.2, "omega_max": 3.0}
RUN = 240.0  # s: each seed's run in the end-to-end tests
STUDY = Study(duration=3 * 3600.0, seeds=2, run_duration=RUN, step=0.1)


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


def test_a_tz_cell_becomes_the_tp_of_its_spectrum():
    cell = Cell(0, 0, 2.25, 7.5, 1.0, 1.0)
    s = cell_sea(cell, "Tz", SEA, "scenario")
    assert s["gamma"] == 3.3 and tz_from_tp(s["Tp"], 2, 3.3) == pytest.approx(7.5, rel=1e-12)
    assert s["Tz"] == pytest.approx(7.5, rel=1e-12)
    # the scenario's band, as multiples of its peak frequency, moved to the cell's
    assert s["omega_min"] * s["Tp"] == pytest.approx(0.2 * 9.7) and s["omega_max"] * s["Tp"] == pytest.approx(3.0 * 9.7)
    # a Tp column is taken as it is
    assert cell_sea(cell, "Tp", SEA, 2.0)["Tp"] == 7.5


def test_dnvs_gamma_is_solved_together_with_tp():
    for hs, tz in ((0.75, 3.5), (2.25, 6.5), (6.25, 8.5), (1.25, 11.5)):
        s = cell_sea(Cell(0, 0, hs, tz, 1.0, 1.0), "Tz", SEA, "dnv")
        assert s["gamma"] == pytest.approx(dnv_gamma(hs, s["Tp"]), abs=1e-8)
        assert tz_from_tp(s["Tp"], 2, s["gamma"]) == pytest.approx(tz, rel=1e-10)


def _cell(p, figures, status="ok") -> CellResult:
    c = CellResult(Cell(0, 0, 1.0, 5.0, p, p), None, {}, status=status, figures=figures)
    iso, rig = judge(figures, CRIT)
    c.failing = {"isolated": iso, "rigid": rig}
    c.isolated = status == "ok" and not iso
    c.rigid = status in ("ok", "beyond_mechanism") and not rig
    return c


CRIT = Criteria(phi_mpm_deg=5.0, phi_ddot_mpm=0.1)


def test_verdicts_and_shares_of_hand_made_cells():
    good = {"phi_mpm_deg": 4.0, "phi_ddot_mpm": 0.05, "rigid_phi_mpm_deg": 4.5, "rigid_phi_ddot_mpm": 0.09,
            "travel_probability": 0.01}
    assert judge(good, CRIT) == ([], [])
    assert judge({**good, "phi_mpm_deg": 5.01, "travel_probability": 0.2}, CRIT) == (["phi_mpm_deg", "travel"], [])
    assert judge({**good, "rigid_phi_ddot_mpm": float("nan")}, CRIT) == ([], ["phi_ddot_mpm"])
    cells = [_cell(0.5, good), _cell(0.2, {**good, "rigid_phi_mpm_deg": 9.0}), _cell(0.1, {**good, "phi_mpm_deg": 6}),
             _cell(0.15, {}, "failed"), _cell(0.05, good, "beyond_rao")]
    s = operable_share(cells)
    assert s["isolated"] == pytest.approx(0.7) and s["rigid"] == pytest.approx(0.6)
    assert s["failed"] == pytest.approx(0.15) and s["beyond_rao"] == pytest.approx(0.05)


def test_limits_are_read_as_given():
    assert parse_limits(["phi_mpm_deg=5", " phi_ddot_mpm = 0.1"]) == {"phi_mpm_deg": 5.0, "phi_ddot_mpm": 0.1}
    for bad, words in ((["phi=5"], ["valid is NAME=VALUE", "phi_mpm_deg"]), (["phi_mpm_deg=x"], ["not a number"]),
                       (["phi_mpm_deg=-1"], ["positive"]), (["phi_mpm_deg=1", "phi_mpm_deg=2"], ["twice"]),
                       (["phi_mpm_deg=٥"], ["not a number"])):
        with pytest.raises(RockisoError) as e:
            parse_limits(bad)
        assert all(w in str(e.value) for w in words), str(e.value)
    with pytest.raises(RockisoError, match="at least one --limit"):
        Criteria().checked()
    with pytest.raises(RockisoError, match="--travel-probability"):
        Criteria(phi_mpm_deg=1, travel_probability=1.0).checked()


TABLE = "# source: two sea states\nHs [m] \\ Tz [s],6.5,7.5\n2.25,10,30\n3.25,0,0\n"


@pytest.fixture(scope="module")
def study(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("op") / "o"
    sd = parse_scatter(TABLE, "t")
    sd.name = "two"
    op = operability(prepare("sea-state-5", fmu_dir=fmu_dir), sd, Criteria(phi_mpm_deg=10.0, phi_ddot_mpm=0.2),
                     study=STUDY, options=BatchOptions(workers=2, out=out))
    return op, out


def test_the_rigid_payload_moves_with_the_pure_sea(study):
    # rigidly mounted the payload is the deck: its figures are the sea model's own, evaluated here over the
    # same window (the runs' second half) and pooled over the same seeds
    op, _ = study
    for c in op.cells:
        acc_th, acc_dd = [], []
        for seed in op.seeds:
            sea = make_excitation(3, Hs=c.sea["Hs"], Tp=c.sea["Tp"], gamma=c.sea["gamma"], omega_min=c.sea["omega_min"],
                                  omega_max=c.sea["omega_max"], seed=seed, ramp_time=30.0, roll_period=8.0,
                                  roll_damping=0.1)
            t = np.arange(0.5 * RUN, RUN + 1e-9, 0.1)
            th, _, thdd = sea(t)
            for acc, x in ((acc_th, th), (acc_dd, thdd)):
                st = ShortTerm()
                st.update(t, x)
                acc.append(st.result(STUDY.duration))
        from rockiso.models.short_term import pooled

        th, dd = pooled(acc_th, STUDY.duration), pooled(acc_dd, STUDY.duration)
        assert c.figures["rigid_phi_mpm_deg"] == pytest.approx(math.degrees(th.mpm), rel=1e-6)
        assert c.figures["rigid_phi_ddot_mpm"] == pytest.approx(dd.mpm, rel=1e-6)
        assert th.mpm == pytest.approx(most_probable_maximum(th.sigma, STUDY.duration / th.tz))
        # the isolator attenuates the payload's maxima
        assert c.figures["phi_mpm_deg"] < 0.6 * c.figures["rigid_phi_mpm_deg"]


def test_the_files_and_the_shares(study):
    op, out = study
    s = json.loads((out / "operability.json").read_text())
    assert [c["status"] for c in s["cells"]] == ["ok", "ok"] and len(op.cells) == 2
    share = s["operability"]["None"]
    expect_iso = sum(c["probability"] for c in s["cells"] if c["operable_isolated"])
    expect_rig = sum(c["probability"] for c in s["cells"] if c["operable_rigid"])
    assert share["isolated"] == pytest.approx(expect_iso) and share["rigid"] == pytest.approx(expect_rig)
    assert [c["probability"] for c in s["cells"]] == [0.25, 0.75]
    assert s["study"]["coarse"] and s["study"]["run_duration_s"] == RUN and s["study"]["seeds"] == op.seeds
    assert s["timing"]["cases"] == 4 and s["timing"]["case_cpu_s"] > 0
    for name in ("operability.csv", "operability.md", "operability.png", "sweep.csv"):
        assert (out / name).is_file()
    assert "| scenario |" in (out / "operability.md").read_text()


def test_resuming_runs_nothing_and_gives_the_same_study(study, fmu_dir):
    op, out = study
    events = []
    sd = parse_scatter(TABLE, "t")
    sd.name = "two"
    again = operability(prepare("sea-state-5", fmu_dir=fmu_dir), sd, Criteria(phi_mpm_deg=10.0, phi_ddot_mpm=0.2),
                        study=STUDY, options=BatchOptions(workers=2, out=out, events=events.append))
    assert any(e.kind == "resumed" and "nothing to run" in e.message for e in events)
    assert [c.figures for c in again.cells] == [c.figures for c in op.cells]


def test_a_cell_the_ship_model_cannot_take_is_reported(fmu_dir):
    # the barge's RAO table is known to 3 rad/s: a 2.5 s sea holds much of its variance above that (reported
    # beyond_band, not dropped); a cell whose run cannot be made (a roll damping out of range) fails with its reason
    sd = parse_scatter("Hs [m] \\ Tz [s],2.5,7.5\n0.75,1,1\n", "t")
    sd.name = "short"
    op = operability(prepare("sea-state-5-barge", fmu_dir=fmu_dir), sd, Criteria(phi_mpm_deg=10.0),
                     study=Study(duration=3600.0, seeds=1, run_duration=120.0), options=BatchOptions(workers=2))
    by = {c.cell.period: c for c in op.cells}
    assert by[2.5].status == "beyond_band" and "outside the band 0.2 to 3 rad/s" in by[2.5].reason
    assert not by[2.5].isolated and not by[2.5].rigid and by[2.5].figures  # its figures are still shown
    assert by[7.5].status == "ok" and by[7.5].sea["outside_band"] < 0.01
    assert operable_share(op.cells)["beyond_band"] == pytest.approx(0.5)


@pytest.mark.slow
def test_dask_gives_the_local_pools_figures(study, fmu_dir):
    op, _ = study
    sd = parse_scatter(TABLE, "t")
    sd.name = "two"
    d = operability(prepare("sea-state-5", fmu_dir=fmu_dir), sd, Criteria(phi_mpm_deg=10.0, phi_ddot_mpm=0.2),
                    study=STUDY, options=BatchOptions(executor="dask", workers=2))
    for a, b in zip(d.cells, op.cells):
        assert {k: v for k, v in a.figures.items() if k != "case_seconds"} == \
            {k: v for k, v in b.figures.items() if k != "case_seconds"}


BAD = {
    "no limit": ([], ["at least one --limit"]),
    "bad limit": (["--limit", "phi=3"], ["--limit 'phi=3'", "phi_mpm_deg"]),
    "coarse and run duration": (["--limit", "phi_mpm_deg=3", "--coarse", "--run-duration", "10min"],
                                ["--coarse", "--run-duration"]),
    "bad scatter": (["--limit", "phi_mpm_deg=3", "--scatter", "/nonexistent/x.csv"], ["--scatter", "cannot be read"]),
    "bad headings": (["--limit", "phi_mpm_deg=3", "--headings", "90,x"], ["--headings", "'x' is not a number"]),
    "bad gamma": (["--limit", "phi_mpm_deg=3", "--gamma", "9"], ["--gamma", "1 <= gamma <= 7"]),
    # bounded before the cases are listed, in the study's own options (the sweep's message said --zip)
    "too many runs": (["--limit", "phi_mpm_deg=3", "--seeds", "2000"],
                      ["--scatter ndbc-44007 (94 sea states that occur) x --seeds 2000 = 188000 runs", "at most 100000"]),
    "2e9 seeds": (["--limit", "phi_mpm_deg=3", "--seeds", "2000000000"], ["--seeds 2000000000", "1 <= N <= 100000"]),
    "huge cell": (["--limit", "phi_mpm_deg=3", "--scatter", "{big}"], ["line 2: not a CSV line (field larger than"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_and_no_files(case, tmp_path, capsys, fmu_dir):
    argv, words = BAD[case]
    big = tmp_path / "big.csv"
    big.write_text("Hs [m] \\ Tz [s],5,6\n1.0,\"" + "x" * 200_000 + "\",1\n")
    argv = [a.replace("{big}", str(big)) for a in argv]
    out = tmp_path / "out"
    code = main(["operability", "sea-state-5", *argv, "--out", str(out), "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err
    assert "--zip" not in err and "Traceback" not in err, err
    assert not out.exists()


def test_every_heading_of_the_ships_rao_table(fmu_dir):
    # --headings all: the barge's table has 90, 120, 150, 180 deg; head seas (180) roll a barge least
    sd = parse_scatter("Hs [m] \\ Tz [s],7.5\n1.25,1\n", "t")
    sd.name = "one"
    op = operability(prepare("sea-state-5-barge", fmu_dir=fmu_dir), sd, Criteria(phi_mpm_deg=10.0),
                     study=Study(duration=3600.0, seeds=1, run_duration=120.0, headings="all"),
                     options=BatchOptions(workers=2))
    assert op.headings == [90.0, 120.0, 150.0, 180.0] and len(op.cells) == 4
    roll = {c.heading: c.figures["rigid_phi_mpm_deg"] for c in op.cells}
    assert roll[180.0] < roll[90.0]
    assert set(op.shares()) == {"90.0", "120.0", "150.0", "180.0"}
    with pytest.raises(RockisoError, match="no roll RAO table"):
        operability(prepare("sea-state-5", fmu_dir=fmu_dir), sd, Criteria(phi_mpm_deg=10.0),
                    study=Study(duration=3600.0, seeds=1, run_duration=120.0, headings="all"))
