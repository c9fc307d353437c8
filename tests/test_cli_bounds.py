"""Every command's numeric options are bounded, and a bad one is one line.

The systematic part walks every numeric option of every command (found in the parser itself, so a
new option is walked too) with values no physical quantity, count or time of this project can take
(nan, +-inf, +-1e300, 10**12 for whole numbers): each must be refused up front with exit code 2, one
line on stderr that names the option, no traceback and nothing written. The listed cases of the
issue follow (a step of 5e-324, a huge --stop-time, --period 1e-9, --amplitude 1000, ...), each
checked against the limit it is refused by.
"""
from __future__ import annotations

import argparse
import math

import pytest

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401
from rockiso.cli import build_parser, main

# A command line for each command that runs quickly: the option under test is added to it (replacing
# the base's own value of that option).
BASE = {
    "statics": [],
    "simulate": ["--period", "12", "--amplitude", "3"],
    "paper": ["--out", "{out}"],
    "build": ["--out", "{out}"],
    "run": ["paper-T3-A3", "--stop-time", "0.1", "--out", "{out}"],
    "sweep": ["paper-T3-A3", "--param", "isolator.k=100,200", "--stop-time", "0.1", "--out", "{out}"],
    "assess": ["--duration", "20", "--seeds", "1", "--out", "{out}"],
    "design": ["--vary", "isolator.dh=0,1e-4", "--duration", "20", "--seeds", "1", "--out", "{out}"],
    "operability": ["--limit", "phi_mpm_deg=5", "--duration", "20", "--seeds", "1", "--out", "{out}"],
    "frf": ["--amplitude", "3", "--points", "2", "--out", "{out}"],
    "linear": ["paper-T3-A3", "--stop-time", "60", "--out", "{out}"],
    "calibrate": ["--periods", "8", "--out", "{out}"],
    "export": ["paper-T3-A3", "--out", "{out}.ssp"],
    "list": [],
}

#: options that take a number although argparse reads them as text
TEXT_NUMBERS = {("assess", "--duration"), ("design", "--duration"), ("operability", "--duration"),
                ("operability", "--run-duration")}

NONSENSE_REALS = ["nan", "inf", "-inf", "1e300", "-1e300"]
NONSENSE_WHOLE = ["nan", "1e300", "-1e300", "1000000000000"]


def _subcommands():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def numeric_options():
    """(command, option, is_whole) for every option of every command that takes a number."""
    found = []
    for command, p in _subcommands().items():
        for action in p._actions:
            if not action.option_strings or action.nargs == 0:
                continue
            option = action.option_strings[-1]
            name = getattr(action.type, "__name__", "")
            if (command, option) in TEXT_NUMBERS or name in ("finite_float", "_step", "float"):
                found.append((command, option, False))
            elif name in ("whole_number", "_positive_int", "int"):
                found.append((command, option, True))
    return found


def test_the_walk_finds_the_numeric_options():
    found = {(c, o) for c, o, _ in numeric_options()}
    # a few each command is known to have: the walk is not empty by accident
    for item in [("simulate", "--period"), ("simulate", "--c-paper"), ("statics", "--phi"), ("paper", "--zeta"),
                 ("run", "--step"), ("sweep", "--worker-timeout"), ("assess", "--seeds"), ("design", "--threshold"),
                 ("frf", "--f-max"), ("calibrate", "--periods"), ("linear", "--stop-time"), ("export", "--step")]:
        assert item in found
    assert len(found) >= 40


def _argv(command: str, option: str, value: str, out: str) -> list[str]:
    base = [a.replace("{out}", out) for a in BASE[command]]
    if option in base:
        i = base.index(option)
        del base[i:i + 2]
    return [command, *base, f"{option}={value}"]


def _one_line_refusal(argv, capsys) -> str:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, (argv, code, captured.err[-2000:])
    assert len(lines) == 1, (argv, lines[-20:])
    assert "Traceback" not in captured.err and captured.out == "", argv
    return lines[0]


@pytest.mark.parametrize("command, option, whole", numeric_options(),
                         ids=[f"{c}{o}" for c, o, _ in numeric_options()])
def test_every_numeric_option_refuses_nonsense_in_one_line(command, option, whole, tmp_path, capsys, fmu_env):
    out = str(tmp_path / "out")
    for value in NONSENSE_WHOLE if whole else NONSENSE_REALS:
        line = _one_line_refusal(_argv(command, option, value, out), capsys)
        assert option in line, line
    assert list(tmp_path.iterdir()) == [], "a refused command wrote something"


# ----------------------------------------------------------------- the issue's cases, and more of them

@pytest.mark.parametrize("argv, expected", [
    # a step of 5e-324 gave OverflowError in steps_for: refused with the count and the limit
    (["run", "paper-T3-A3", "--step", "5e-324"], "more than the limit of 1e+08 steps a run"),
    (["export", "paper-T3-A3", "--step", "5e-324", "--out", "{out}.ssp"], "more than the limit of 1e+08 steps"),
    (["run", "paper-T3-A3", "--stop-time", "1e9"], "1e+11 steps, more than the limit of 1e+08"),
    (["run", "paper-T3-A3", "--step", "1e-7"], "6e+08 steps, more than the limit"),
    (["paper", "--zeta", "1e300", "--out", "{out}"], "--zeta = 1e+300 is out of range: valid is 0 < zeta <= 10"),
    (["paper", "--periods", "100000", "--out", "{out}"], "--periods = 100000 is out of range"),
    (["simulate", "--period", "1e-9", "--amplitude", "3"], "--period = 1e-09 s is out of range: valid is 0.1 s <= period"),
    (["simulate", "--period", "1e300", "--amplitude", "3"], "--period = 1e+300 s is out of range"),
    (["simulate", "--period", "12", "--amplitude", "3", "--stop-time", "1e9"],
     "8.333e+07 periods of 12 s: more than the limit of 2000 periods"),
    (["simulate", "--period", "12", "--amplitude", "3", "--c-paper", "1e300"],
     "c_paper = 1e+300 N.s/m is out of range: valid is 0 N.s/m <= c_paper <= 1e+06 N.s/m"),
    (["simulate", "--period", "12", "--amplitude", "3", "--c-t", "2e6"], "c_t = 2000000.0 N.m.s/rad is out of range"),
    (["simulate", "--period", "12", "--amplitude", "3", "--c", "1e7"], "c = 10000000.0 N.s/m is out of range"),
    # the base's amplitude is an angle below 90 deg, as the sea's is
    (["simulate", "--period", "12", "--amplitude", "1000"], "--amplitude = 1000 deg is out of range: valid is 0 deg < amplitude <= 90 deg"),
    (["simulate", "--period", "12", "--amplitude", "90.5"], "<= 90 deg"),
    (["frf", "--amplitude", "1000"], "--amplitude = 1000 deg is out of range"),
    (["frf", "--amplitude", "3", "--f-max", "1e6"], "--f-max = 1e+06 Hz is out of range"),
    (["frf", "--amplitude", "3", "--f-min", "1e-9"], "--f-min = 1e-09 Hz is out of range"),
    (["frf", "--amplitude", "3", "--points", "2000", "--max-periods", "1000000"], "more than the limit of 1e+08"),
    (["frf", "--model", "reduced", "--amplitude", "3", "--eq18", "1e300"], "--eq18 = 1e+300 is out of range"),
    (["statics", "--phi", "1e300"], "--phi = 1e+300 rad is out of range: valid is -pi rad <= phi <= pi rad"),
    (["statics", "--phi", "-4"], "--phi = -4 rad is out of range"),
    (["calibrate", "--periods", "1000000"], "--periods = 1000000 is out of range"),
    (["calibrate", "--workers", "100000"], "--workers = 100000 is out of range"),
    (["calibrate", "--bounds", "h=nan:1"], "--bounds 'h=nan:1'"),
    (["calibrate", "--bounds", "h=1_0:2"], "--bounds 'h=1_0:2'"),
    (["sweep", "paper-T3-A3", "--param", "isolator.k=1,2", "--workers", "100000"], "--workers = 100000 is invalid"),
    (["sweep", "paper-T3-A3", "--param", "isolator.k=1,2", "--worker-timeout", "1e9"], "--worker-timeout 1000000000.0"),
    (["assess", "--duration", "1e300", "--out", "{out}"], "--duration 1e+300 s in steps of 0.1 s"),
    (["run", "paper-T3-A3", "--step", "auto", "--tolerance", "1e300"], "--tolerance 1e+300: valid is 1e-15 <= tolerance <= 1"),
    # a Dask scheduler address no client can use: one line at once (it was 63 s and a traceback)
    (["sweep", "paper-T3-A3", "--param", "isolator.k=1,2", "--executor", "dask", "--scheduler", "garbage://x"],
     "--scheduler 'garbage://x': unknown protocol 'garbage'"),
    (["sweep", "paper-T3-A3", "--param", "isolator.k=1,2", "--executor", "dask", "--scheduler", "tcp://:8786"],
     "--scheduler 'tcp://:8786': no host"),
    (["assess", "--executor", "dask", "--scheduler", "nope://h:1", "--out", "{out}"], "unknown protocol 'nope'"),
])
def test_the_issues_cases_are_one_line_with_the_limit(argv, expected, tmp_path, capsys, fmu_env, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a command that took its default --out would write here
    out = str(tmp_path / "out")
    line = _one_line_refusal([a.replace("{out}", out) for a in argv], capsys)
    assert expected in line, line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["run", "sweep", "assess", "design", "frf", "linear", "calibrate", "paper",
                                     "export", "build"])
def test_an_empty_out_is_refused_not_taken_for_the_default(command, tmp_path, capsys, fmu_env, monkeypatch):
    # --out "" meant results/<name>: a typo (an unset shell variable) wrote into the default folder
    monkeypatch.chdir(tmp_path)
    for option in ("--out", "--fmu-dir"):
        if option == "--fmu-dir" and command in ("paper", "calibrate", "build"):
            continue
        base = [a.replace("{out}", str(tmp_path / "o")) for a in BASE[command]]
        if option in base:
            i = base.index(option)
            del base[i:i + 2]
        line = _one_line_refusal([command, *base, f"{option}="], capsys)
        assert f"argument {option}: '' is no folder name" in line, line
    assert list(tmp_path.iterdir()) == []


def test_a_scenario_step_of_5e_324_is_one_line(tmp_path, capsys, fmu_env):
    from cosim_helpers import copy_scenario

    folder = copy_scenario("paper-T3-A3", tmp_path)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    assert 'baseStepSize="0.01"' in text
    ssd.write_text(text.replace('baseStepSize="0.01"', 'baseStepSize="5e-324"'))
    line = _one_line_refusal(["run", str(folder), "--out", str(tmp_path / "out")], capsys)
    assert "SystemStructure.ssd" in line and "more than the limit of 1e+08 steps a run" in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])
def test_an_fmu_without_a_binary_for_this_platform_is_one_line(engine, tmp_path, capsys, scenario_fmus, fmu_env):
    import zipfile

    from cosim_helpers import copy_scenario

    folder = copy_scenario("paper-T3-A3", tmp_path)
    fmu = folder / "resources" / "Wave2.fmu"  # a third-party FMU: not one rockiso builds
    with zipfile.ZipFile(scenario_fmus["SeaWave"]) as src, zipfile.ZipFile(fmu, "w") as dst:
        for info in src.infolist():
            if not info.filename.startswith("binaries/linux64/"):
                dst.writestr(info, src.read(info))
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace("resources/SeaWave.fmu", "resources/Wave2.fmu"))
    line = _one_line_refusal(["run", str(folder), "--engine", engine, "--out", str(tmp_path / "out")], capsys)
    assert "Wave2.fmu: the FMU has no binary for this platform (binaries/linux64/*.so)" in line, line
    assert "win64" in line
    assert not (tmp_path / "out").exists()


def _no_cosimulation(*args, **kwargs):
    raise AssertionError("the co-simulation ran although its --stop-time was known to be too short")


def test_linear_refuses_a_run_too_short_for_a_verdict(tmp_path, capsys, fmu_env, monkeypatch):
    # 0.05 s of a 3 s rocking gave "usable over 33.3-33.3 Hz" with library warnings and exit 0; the
    # check ran after the co-simulation: it runs before it now, from the stop time and the excitation
    import rockiso.run

    monkeypatch.setattr(rockiso.run, "run_bound", _no_cosimulation)
    line = _one_line_refusal(["linear", "paper-T3-A3", "--stop-time", "0.05", "--out", str(tmp_path / "o")], capsys)
    assert "--stop-time 0.05: the steady half of the run (0.025 s of 0.05 s) holds at most 0 whole periods of " \
           "wave.theta (a harmonic of period 3 s)" in line, line
    assert "needs at least 4: the shortest stop time that works is 24 s" in line, line
    # 20 s of it: 10 s of steady state, 3 whole periods of 3 s: still too few
    line = _one_line_refusal(["linear", "paper-T3-A3", "--stop-time", "20"], capsys)
    assert "holds at most 3 whole periods" in line, line
    # the chirp and the irregular sea by their highest frequency
    line = _one_line_refusal(["linear", "chirp", "--stop-time", "5"], capsys)
    assert "holds at most 1 period of wave.theta (a chirp of 0.02 to 0.5 Hz over 400 s)" in line, line
    line = _one_line_refusal(["linear", "sea-state-5", "--stop-time", "10"], capsys)
    assert "(an irregular sea of components up to omega_max = 3 rad/s)" in line, line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("mode, stop", [(1, 48.0), (2, 120.0), (3, 600.0)])
def test_the_up_front_period_count_is_an_upper_bound(mode, stop, scenario_fmus):
    # the count made before the run never refuses a run the count after it would take: checked on the
    # base angle of the pure model of each SeaWave mode, counted as the check after the run counts it
    import numpy as np

    from rockiso.analysis.linear_compare import most_steady_periods
    from rockiso.analysis.linear_spectra import steady, whole_periods
    from rockiso.models.sea_wave import SeaWaveParameters
    from rockiso.run import prepare

    name = {1: "paper-T3-A3", 2: "chirp", 3: "sea-state-5"}[mode]
    bound = prepare(name, stop_time=stop, fmus=scenario_fmus)
    wave = bound.component("wave")
    assert wave.md.coSimulation.modelIdentifier == "SeaWave"
    given = {n: p.value for n, p in wave.component.parameters.items()}
    params = SeaWaveParameters(**{n: v for n, v in given.items() if n != "rao_file"})
    assert params.mode == mode
    e = params.excitation()
    t = np.arange(0.0, stop + 1e-9, bound.scenario.step_size)
    theta = np.array([e(x)[0] for x in t])
    ss = steady(t)
    x = theta[ss] - theta[ss].mean()
    # a tone is counted in whole periods after the run, anything else by its upward crossings
    counted = whole_periods(t, 1.0 / params.period) if mode == 1 else \
        int(np.count_nonzero((x[:-1] < 0) & (x[1:] >= 0)))
    most, _ = most_steady_periods(bound, "wave.theta")
    assert counted <= most, (counted, most)
    if mode in (1, 2):  # exact but for the one crossing a window's ends may cut
        assert counted >= most - 1, (counted, most)
    else:  # a guarantee, not an estimate: omega_max bounds the sea's frequencies (here 4 times its
        # crossings: 36 of at most 144); the check after the run counts them
        assert 0.1 * most <= counted, (counted, most)


def test_a_stiff_monolithic_run_stops_at_its_evaluation_limit():
    # c_t = 1e5 N m s/rad (within MAX_DAMPING) ran for many minutes: now it stops at the documented
    # number of evaluations of the equations of motion, with the figures
    from rockiso.models.excitation import Harmonic
    from rockiso.models.qzs_dynamics import make_model, simulate
    from rockiso.models.qzs_params import IsolatorParameters
    from rockiso.models.validation import LimitError

    # (the explicit DOP853 forced: the default now takes Radau for it, tests/test_stiff_damping.py)
    with pytest.raises(LimitError, match=r"needs more than 20,000 evaluations .* stopped at t = "):
        simulate(make_model("full", IsolatorParameters(c_t=1e5)), Harmonic(math.radians(3), 12.0), 120.0,
                 max_evaluations=20_000, method="DOP853")
    # the same run without the stiff damper takes fewer (about 7,400 for 40 periods): not stopped
    r = simulate(make_model("full", IsolatorParameters()), Harmonic(math.radians(3), 12.0), 120.0,
                 max_evaluations=20_000)
    assert r.info["nfev"] <= 20_000
