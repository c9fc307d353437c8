"""``rockiso calibrate``: recovering known parameters from synthetic targets made by the same
monolithic model, the not-physical flag, and the written parameter sets bound to the real FMUs."""
import json
import math
import sys
from pathlib import Path

import pytest

from rockiso.analysis.calibrate import CASES, Calibration, Fit, SearchOptions, amplitudes, calibrate, paper_targets
from rockiso.cli import main
from rockiso.models.qzs_params import IsolatorParameters

sys.path.insert(0, str(Path(__file__).parent))
from cosim_helpers import scenario_fmus  # noqa: E402,F401

PERIODS = 12  # shorter than the CLI's 40: the targets come from the same protocol, so nothing is lost


@pytest.fixture(scope="module")
def synthetic_fit():
    true = IsolatorParameters(h=-0.030, c=20.0)  # 6.9 mm above h_c: T = 3 s near resonance
    targets = dict(zip(CASES, amplitudes(true, periods=PERIODS)))
    fit = calibrate(targets, ("h", "c"), name="synthetic", options=SearchOptions(samples=8, starts=1, periods=PERIODS))
    return true, targets, fit


@pytest.mark.slow
def test_calibration_recovers_known_parameters_from_synthetic_targets(synthetic_fit):
    true, targets, fit = synthetic_fit
    # the start (h_c, c = 10) is far off: 5.5 deg instead of 0.34 deg at T = 12 s, 15 deg
    assert fit.model_start[0] > 10 * targets[CASES[0]]
    assert fit.values["h"] == pytest.approx(true.h, abs=1e-6)
    assert fit.values["c"] == pytest.approx(true.c, rel=1e-4)
    assert all(abs(r) < 1e-5 for r in fit.residuals)
    assert fit.physical and fit.at_bound == []
    j = fit.summary()
    assert [c["target_deg"] for c in j["cases"]] == pytest.approx(list(targets.values()))
    assert j["fitted"]["h"]["bounds"][0] == pytest.approx(IsolatorParameters().h)  # h from h_c up


def test_a_fit_at_a_bound_is_flagged_not_physical():
    fit = Fit("experiment", ("h", "mu"), dict(zip(CASES, (7.0, 0.62, 2.7, 0.43))), {"h": -0.03, "mu": 0.0},
              {"h": -0.03, "mu": 0.0}, {"h": (-0.0369, 0.063), "mu": (0.0, 0.01)}, {}, [1.0] * 4, [1.0] * 4,
              True, "", 1, PERIODS)
    assert fit.at_bound == ["mu"] and not fit.physical
    assert "NOT PHYSICAL: mu = 0 at its lower bound" in fit.markdown()
    assert fit.summary()["physical"] is False


@pytest.mark.slow
def test_written_fit_is_a_parameter_set_the_scenarios_use(synthetic_fit, scenario_fmus, tmp_path):
    from lxml import etree

    from rockiso.binding import bind
    from rockiso.scenario import read_scenario

    _, _, fit = synthetic_fit
    Calibration({"synthetic": fit}).write(tmp_path)
    root = etree.parse(str(tmp_path / "synthetic.ssv")).getroot()
    assert etree.QName(root).localname == "ParameterSet"
    assert root.get("version") == "1.0" and root.get("name") == "rockiso"
    scn = read_scenario(tmp_path / "calibrated-synthetic")
    bound = bind(scn, fmus=scenario_fmus)
    iso = bound.component("isolator").component.parameters
    assert iso["h"].value == pytest.approx(fit.values["h"], rel=1e-15)
    assert iso["c"].value == pytest.approx(fit.values["c"], rel=1e-15)
    assert iso["use_rate_inputs"].value is True
    report = json.loads((tmp_path / "calibration.json").read_text())
    assert report["synthetic"]["ssv"] == "synthetic.ssv" and report["synthetic"]["physical"] is True
    assert (tmp_path / "calibration.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_cli_calibrate_one_parameter_to_the_paper(tmp_path, capsys):
    code = main(["calibrate", "--params", "c_paper", "--target", "experiment", "--periods", "8",
                 "--workers", "1", "--json", "--out", str(tmp_path / "cal")])
    assert code == 0
    data = json.loads(capsys.readouterr().out)["experiment"]
    assert [c["target_deg"] for c in data["cases"]] == [7.0, 0.62, 2.7, 0.43]  # the paper's experiments
    assert set(data["fitted"]) == {"c_paper"} and len(data["cases"]) == 4
    assert all(math.isfinite(c["log_residual"]) for c in data["cases"])
    assert (tmp_path / "cal" / "experiment.ssv").is_file()
    assert (tmp_path / "cal" / "calibrated-experiment" / "SystemStructure.ssd").is_file()


@pytest.mark.parametrize("args, message", [
    (["--params", "hh"], "--params: 'hh' is not an isolator parameter"),
    (["--params", "h", "--bounds", "h=1:x"], "--bounds 'h=1:x': expected NAME=LO:HI with numbers"),
    (["--params", "h", "--bounds", "c=0:5"], "--bounds c: c is not fitted"),
    (["--params", "h", "--bounds", "h=0.05:0.01"], "valid is finite LO < HI"),
    (["--params", "h", "--set", "wave.period=3"], "only isolator parameters"),
    (["--params", "k", "--set", "isolator.k=300"], "a parameter is fitted or fixed, not both"),
    (["--params", "h", "--periods", "3"], "--periods = 3 is out of range: valid is 8 <= periods <= 2000"),
    (["--params", "h", "--set", "isolator.c=-1"], "c = -1.0 N.s/m is out of range"),
])
def test_cli_calibrate_errors_are_one_line(tmp_path, capsys, args, message):
    assert main(["calibrate"] + args + ["--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_the_search_is_deterministic_under_its_seed_and_reports_its_spread():
    true = IsolatorParameters(c=30.0)
    targets = dict(zip(CASES, amplitudes(true, periods=8)))
    o = SearchOptions(samples=4, starts=2, periods=8, seed=7)
    a = calibrate(targets, ("c",), name="a", options=o)
    b = calibrate(targets, ("c",), name="b", options=o)
    assert a.values == b.values and a.nfev == b.nfev
    assert a.info["local_searches"] == b.info["local_searches"]
    other = calibrate(targets, ("c",), name="c", options=SearchOptions(samples=4, starts=2, periods=8, seed=8))
    assert other.info["local_searches"][0]["start"] != a.info["local_searches"][0]["start"]
    sp = a.info["spread"]
    assert a.info["seed"] == 7 and a.info["samples"] == 5 and sp["starts"] == a.info["starts"] == 2
    assert sp["rms_log_error"]["best"] == pytest.approx(a.rms_log_error, rel=1e-9)
    assert sp["rms_log_error"]["all"] == sorted(sp["rms_log_error"]["all"])
    lo, hi = sp["values"]["c"]
    assert lo <= a.values["c"] <= hi and 1 <= sp["distinct_optima"] <= 2
    assert a.values["c"] == pytest.approx(30.0, rel=1e-3)
    assert "2 local fits" in a.markdown() and "seed 7" in a.markdown()


@pytest.mark.slow
def test_calibration_to_the_experiments_finds_the_better_optimum():
    # h, c, mu against the paper's four experiments on the defaults: one local search from the best
    # of 33 Sobol points ended at 0.687; a Sobol start elsewhere reaches 0.647
    fit = calibrate(paper_targets("experiment"), ("h", "c", "mu"), name="experiment",
                    options=SearchOptions(workers=2))
    assert fit.rms_log_error <= 0.647, fit.markdown()
    sp = fit.info["spread"]
    assert sp["starts"] == SearchOptions().starts and sp["rms_log_error"]["best"] == pytest.approx(fit.rms_log_error)


@pytest.mark.parametrize("option, value, message", [
    ("periods", 3, "--periods = 3 is out of range: valid is 8 <= periods <= 2000"),
    ("periods", 10 ** 6, "--periods = 1000000 is out of range"),
    ("workers", 0, "--workers = 0 is out of range: valid is a whole number 1 <= N <= 64"),
    ("workers", 100000, "--workers = 100000 is out of range"),
    ("samples", 0, "--samples = 0 is out of range"),
    ("starts", 0, "--starts = 0 is out of range"),
    ("seed", -1, "--seed = -1 is out of range"),
])
def test_the_api_and_the_command_line_refuse_the_same_search(option, value, message, tmp_path, capsys):
    from rockiso.errors import RockisoError

    with pytest.raises(RockisoError, match=message.replace("(", r"\(").replace(")", r"\)")):
        calibrate(paper_targets("experiment"), ("h",), options=SearchOptions(**{option: value}))
    assert main(["calibrate", "--params", "h", f"--{option}", str(value), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
