"""The error-controlled communication step (``--step auto``, rockiso.engines.fmpy_master.AdaptiveStep):
it meets its tolerance against a fine fixed-step reference on three scenarios and takes
fewer steps than the fixed step whose coupling error meets the same tolerance; a rerun gives the
same rows; a rejected-and-redone interval leaves no trace (the rows equal a replay of the accepted
steps, which rejects nothing)."""
from __future__ import annotations

import numpy as np
import pytest

from rockiso.engines import get_engine
from rockiso.engines.common import ArraySink
from rockiso.engines.fmpy_master import AdaptiveStep
from rockiso.errors import RockisoError
from rockiso.run import prepare, run_bound, run_scenario

GRID = 0.5   # s: the output grid every step lands on
TOL = 1e-5   # rad

CASES = [("paper-T12-A15", 120.0), ("chirp", 300.0), ("sea-state-5", 150.0)]


def value_estimate(res) -> float:
    """The largest coupling-error estimate of a connection carrying a value."""
    conns = res.summary()["coupling"]["connections"]
    return max(e["max"] for e in conns.values() if e["derivative"] == 0)


@pytest.mark.slow
@pytest.mark.parametrize("name,stop", CASES)
def test_auto_meets_its_tolerance_with_fewer_steps_than_the_fixed_step(name, stop):
    auto = run_scenario(name, stop_time=stop, step="auto", tolerance=TOL, output_interval=GRID)
    a = auto.summary()["adaptive_step"]
    assert a["rejected"] >= 1 and a["smallest_step"] < a["largest_step"]
    np.testing.assert_allclose(auto.time, np.arange(round(stop / GRID) + 1) * GRID, rtol=0, atol=1e-12)
    assert value_estimate(auto) <= TOL
    # against a fine fixed-step reference, at the output grid
    ref = run_scenario(name, stop_time=stop, step=0.01)
    idx = np.searchsorted(ref.time, auto.time - 1e-9)
    assert np.all(np.abs(ref.time[idx] - auto.time) < 1e-9)
    for column in ("isolator.phi", "isolator.psi"):
        assert np.max(np.abs(ref[column][idx] - auto[column])) <= TOL, column
    # the fixed step on the same grid whose coupling error meets the same tolerance
    for m in range(1, 40):
        fixed = run_scenario(name, stop_time=stop, step=GRID / m)
        if value_estimate(fixed) <= TOL:
            break
    else:  # pragma: no cover
        pytest.fail("no fixed step met the tolerance")
    assert a["steps_taken"] < fixed.summary()["n_steps"], (a, m)


def test_a_rerun_is_identical_and_a_redone_interval_leaves_no_trace():
    bound = prepare("chirp", stop_time=120.0, step=GRID)
    eng = get_engine("fmpy")
    first = AdaptiveStep(TOL)
    a = eng.run(bound, "jacobi", adaptive=first)
    again = eng.run(bound, "jacobi", adaptive=AdaptiveStep(TOL))
    np.testing.assert_array_equal(a.data, again.data)
    assert first.rejected >= 1 and len(set(first.accepted)) > 1
    # the accepted steps replayed, nothing rejected: the very same rows and estimates
    replay = AdaptiveStep(TOL, replay=list(first.accepted))
    b = eng.run(bound, "jacobi", adaptive=replay)
    assert replay.rejected == 0 and replay.work == first.steps
    np.testing.assert_array_equal(a.data, b.data)
    assert a.coupling == b.coupling


def test_auto_streams_to_a_sink_and_to_a_folder(tmp_path):
    bound = prepare("paper-T3-A3", stop_time=6.0, step=GRID)
    kept = ArraySink()
    assert run_bound(bound, sink=kept, tolerance=1e-4) is None
    mem = run_bound(bound, tolerance=1e-4)
    np.testing.assert_array_equal(kept.data, mem.matrix())
    res = run_scenario("paper-T3-A3", stop_time=6.0, step="auto", tolerance=1e-4,
                       output_interval=GRID, out=tmp_path / "out")
    np.testing.assert_array_equal(res.array.view(np.float64).reshape(len(res.array), -1), mem.matrix())
    assert res.summary()["adaptive_step"]["tolerance"] == 1e-4


@pytest.mark.parametrize("kw,message", [
    (dict(tolerance=-1.0), "--tolerance -1.0: valid is 1e-15 <= tolerance <= 1"),
    (dict(tolerance=1e-5, engine="libcosim"), "--step auto runs on our master's Jacobi algorithm only"),
    (dict(tolerance=1e-5, algorithm="gauss-seidel"), "--step auto runs on our master's Jacobi"),
])
def test_bad_adaptive_settings_are_one_clear_line(kw, message):
    bound = prepare("paper-T3-A3", stop_time=2.0, step=GRID)
    if kw.get("engine") == "libcosim" and get_engine("libcosim").available():
        pytest.skip("libcosim not installed")
    with pytest.raises(RockisoError, match=message.replace("(", r"\(")):
        run_bound(bound, **kw)
    with pytest.raises(RockisoError, match="only with step='auto'"):
        run_scenario("paper-T3-A3", stop_time=2.0, tolerance=1e-5)


def test_a_scenario_asks_for_an_adaptive_step_in_its_default_experiment(tmp_path):
    from dataclasses import replace

    from rockiso.export import write_ssp
    from rockiso.scenario import read_scenario
    from rockiso.scenario.writer import write_scenario

    base = prepare("paper-T3-A3", stop_time=6.0, step=GRID).scenario
    folder = write_scenario(replace(base, step_tolerance=1e-4), tmp_path / "auto-scenario")
    text = (folder / "SystemStructure.ssd").read_text() if folder.is_dir() else folder.read_text()
    assert 'type="org.rockiso.adaptivestep"' in text and 'tolerance="0.0001"' in text
    scn = read_scenario(folder)
    assert scn.step_tolerance == 1e-4 and scn.step_size == GRID
    res = run_scenario(scn)  # no step given: the scenario's error-controlled step
    a = res.summary()["adaptive_step"]
    assert a["tolerance"] == 1e-4 and a["output_interval"] == GRID
    np.testing.assert_array_equal(res.matrix(), run_scenario(base, step="auto", tolerance=1e-4).matrix())
    assert run_scenario(scn, step=0.1).summary()["adaptive_step"] is None  # a step given: fixed
    # the annotation survives an export
    ssp = write_ssp(prepare(scn), tmp_path / "x.ssp")
    assert read_scenario(ssp).step_tolerance == 1e-4
    bad = text.replace('tolerance="0.0001"', 'tolerance="-1"')
    (tmp_path / "bad").mkdir()
    for p in folder.iterdir():
        if p.is_dir():
            import shutil
            shutil.copytree(p, tmp_path / "bad" / p.name)
    (tmp_path / "bad" / "SystemStructure.ssd").write_text(bad)
    with pytest.raises(RockisoError, match="AdaptiveStep tolerance=...> must be a number > 0"):
        read_scenario(tmp_path / "bad")


# ----------------------------------------------------------------------------- bounded and said
@pytest.mark.parametrize("tolerance", ["1e-300", "1e-16", "0", "2"])
def test_an_unreachable_tolerance_is_refused_before_any_work(tolerance, tmp_path, capsys, monkeypatch):
    """1e-300 ran at the limit of 4096 steps every interval (600 s of it: 2.5e8 steps, past the 1e8
    a run may take) and said nothing; below 1e-15 the estimate is the values' own roundoff."""
    import rockiso.cli.run
    import rockiso.run
    from rockiso.cli import main

    for module in (rockiso.run, rockiso.cli.run):  # wherever the command finds it
        monkeypatch.setattr(module, "prepare", lambda *a, **k: pytest.fail("bound before refusing"))
    code = main(["run", "sea-state-5", "--step", "auto", "--tolerance", tolerance, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"--tolerance {float(tolerance)!r}: valid is 1e-15 <= tolerance <= 1" in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_a_scenarios_unreachable_tolerance_is_refused_naming_its_annotation():
    from dataclasses import replace

    base = prepare("paper-T3-A3", stop_time=1.0, step=GRID)
    bound = replace(base, scenario=replace(base.scenario, step_tolerance=1e-300))
    from rockiso.run import auto_tolerance

    with pytest.raises(RockisoError, match=r"paper-T3-A3: <rockisostep:AdaptiveStep tolerance=...> 1e-300: valid"):
        auto_tolerance(bound, None)


def test_a_tolerance_not_met_at_the_step_limit_is_said_in_the_summary_and_a_warning():
    from rockiso.results import adaptive_warning, format_summary

    res = run_scenario("paper-T3-A3", stop_time=1.0, step="auto", tolerance=1e-14, output_interval=0.01)
    s = res.summary()
    a = s["adaptive_step"]
    assert a["max_steps_per_interval"] == 4096 and a["intervals"] == 100
    assert a["tolerance_met"] is False and a["intervals_over_tolerance"] >= 1
    assert a["largest_estimate_over_tolerance"] > 1
    line = adaptive_warning(s)
    assert line.startswith("warning: --step auto did not meet --tolerance 1e-14 in ") and line in format_summary(s)
    met = run_scenario("paper-T3-A3", stop_time=1.0, step="auto", tolerance=1e-5, output_interval=0.01).summary()
    assert met["adaptive_step"]["tolerance_met"] is True and adaptive_warning(met) is None


def test_the_steps_an_interval_are_bounded_so_that_a_run_stays_within_the_step_limit(monkeypatch):
    import rockiso.scenario.model
    from rockiso.run import adaptive_step_limit

    assert adaptive_step_limit(prepare("sea-state-5")) == 10 ** 8 // (2 * 60000)  # 600 s on 10 ms: 833
    assert adaptive_step_limit(prepare("sea-state-5", stop_time=200.0, step=0.5)) == 4096
    # the bound is what the run takes: with a limit of 2000 steps a run (100 intervals), 10 an interval
    monkeypatch.setattr(rockiso.scenario.model, "MAX_STEPS", 2000)
    bound = prepare("paper-T3-A3", stop_time=1.0, step=0.01)
    control = AdaptiveStep(1e-15, max_steps_per_interval=adaptive_step_limit(bound))
    assert control.max_steps_per_interval == 10
    get_engine("fmpy").run(bound, "jacobi", sink=ArraySink(), adaptive=control)
    assert max(control.accepted) == 10 and control.work <= 2000 and control.over_tolerance >= 1
    monkeypatch.setattr(rockiso.scenario.model, "MAX_STEPS", 150)
    with pytest.raises(RockisoError, match=r"--step auto: 100 intervals of 0.01 s could take 200 steps"):
        run_bound(bound, tolerance=1e-5)
