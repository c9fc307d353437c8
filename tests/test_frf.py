"""``rockiso frf``: stepped-sine sweeps of the real QzsIsolator and SeaWave FMUs, against direct
integration of the same model without FMU, python-control's Bode of the linearised mechanism, and
the reference derivation's direct-integration jump frequencies (docs/derivation.md section 6)."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rockiso.cli import main
from rockiso.analysis.frf import eq18_sets, frequencies, run_frf
from rockiso.models.qzs_dynamics import ReducedModel
from rockiso.models.stepped_sine import DirectPlant, SweepProtocol, find_jumps, stepped_sine

sys.path.insert(0, str(Path(__file__).parent))
from cosim_helpers import fmu_env, scenario_fmus  # noqa: E402,F401
from test_stepped_sine import eq18_params  # noqa: E402


@pytest.fixture(scope="module")
def fmus(built_fmus):
    return {k: str(built_fmus[k]) for k in ("QzsIsolator", "SeaWave")}


def _strict_json(text):
    def bad(name):
        raise AssertionError(f"JSON holds {name}")
    return json.loads(text, parse_constant=bad)


def test_reduced_model_frf_matches_direct_integration_and_the_derivation(fmus):
    # Eq. (18) at Theta 0.26, zeta 0.17 on w0 = 2 pi rad/s (f [Hz] = Omega): the hysteresis band
    f = np.round(np.arange(0.60, 0.9001, 0.025), 6)
    r = run_frf(0.26, model="reduced", f_min=0.6, f_max=0.9, points=len(f), spacing="linear",
                sets=eq18_sets(0.17), fmus=fmus)
    np.testing.assert_allclose(r.frequency_hz, f, rtol=1e-12)
    ref_p = eq18_params(0.17)
    for name in ("I_phi", "c", "c_t", "lambda1", "lambda2", "lambda3"):
        assert getattr(r.params, name) == pytest.approx(getattr(ref_p, name), rel=1e-12)
    # the project's own direct integration of Eq. (17), no FMU, same protocol and grid
    up = stepped_sine(DirectPlant(ReducedModel(ref_p)), f, 0.26).sorted()
    down = stepped_sine(DirectPlant(ReducedModel(ref_p)), f[::-1], 0.26).sorted()
    ref_up, ref_down, _ = find_jumps(f, up.response, down.response)
    # docs/derivation.md section 6 (RK4 sweeps, step 0.025): up-jump 0.66-0.67, down-jump 0.85-0.86, i.e. the
    # up sweep is back on the isolation branch at 0.875, the down sweep on the resonant one at 0.65
    assert (ref_up, ref_down) == (pytest.approx(0.875), pytest.approx(0.65))
    step = 0.025
    assert r.up_sweep_jump_hz == pytest.approx(ref_up, abs=step + 1e-9)
    assert r.down_sweep_jump_hz == pytest.approx(ref_down, abs=step + 1e-9)
    # off the jumps (not the grid points on either side of a jump), every point within 1 %
    near = np.zeros(f.size, dtype=bool)
    for j in (ref_up, ref_down, r.up_sweep_jump_hz, r.down_sweep_jump_hz):
        near |= np.abs(f - j) <= step + 1e-9
    assert (~near).sum() >= 6
    for fmu, direct in ((r.up, up), (r.down, down)):
        assert fmu.settled.all() and direct.settled.all()
        np.testing.assert_allclose(fmu.transmissibility[~near], direct.transmissibility[~near], rtol=0.01)
        np.testing.assert_allclose(fmu.phase_deg[~near], direct.phase_deg[~near], atol=0.6)
    assert r.parallel  # the two directions ran in two processes
    # the averaging's folds (docs/derivation.md section 6: 0.649, 0.776) sit below the time-domain ones
    av = r.averaging_summary()
    assert av["down_sweep_jump_hz"] == pytest.approx(0.649, abs=2e-3)
    assert av["up_sweep_jump_hz"] == pytest.approx(0.776, abs=2e-3)


def test_full_mechanism_at_small_amplitude_is_the_linearised_bode(fmus):
    # a pendulum-like platform (h above h_c: natural frequency 0.37 Hz) with torsional damping, at
    # 0.2 deg: the nonlinear terms are 1e-4 of the linear ones
    r = run_frf(math.radians(0.2), model="full", f_min=0.1, f_max=1.0, points=6,
                sets=["isolator.h=-0.025", "isolator.c_t=0.3"], fmus=fmus, directions=("up",))
    G = r.linearised_response(r.frequency_hz)
    assert np.abs(G).max() > 1.1 and np.abs(G).min() < 0.1  # the resonance and the roll-off are in
    np.testing.assert_allclose(r.up.transmissibility, np.abs(G), rtol=0.01)
    np.testing.assert_allclose(r.up.phase_deg, np.degrees(np.angle(G)), atol=0.5)
    assert r.up_sweep_jump_hz is None and r.down_sweep_jump_hz is None


def test_cli_frf_json_contract_and_files(fmu_env, tmp_path, capsys):
    out = tmp_path / "frf"
    code = main(["frf", "--model", "reduced", "--amplitude", "5", "--f-min", "0.3", "--f-max", "1.2",
                 "--points", "4", "--eq18", "0.3", "--json", "--out", str(out)])
    assert code == 0
    data = _strict_json(capsys.readouterr().out)
    n = len(data["frequency_hz"])
    assert n == 4 and data["frequency_hz"][0] == pytest.approx(0.3)
    for d in ("up", "down"):
        assert len(data[d]["transmissibility"]) == n and len(data[d]["phase_deg"]) == n
        assert all(isinstance(x, float) for x in data[d]["transmissibility"])
    assert data["up_sweep_jump_hz"] is None and data["down_sweep_jump_hz"] is None
    assert "Eq. (18): zeta = 0.3" in data["label"] and data["model"] == "reduced"
    assert {p.name for p in out.iterdir()} == {"frf.json", "frf.csv", "frf.png"}
    assert _strict_json((out / "frf.json").read_text())["frequency_hz"] == data["frequency_hz"]
    assert (out / "frf.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # strongly damped and single-valued: both directions agree
    np.testing.assert_allclose(data["up"]["transmissibility"], data["down"]["transmissibility"], rtol=1e-4)


@pytest.mark.parametrize("args, message", [
    (["--amplitude", "0"], "--amplitude = 0 deg is out of range: valid is 0 deg < amplitude <= 90 deg"),
    (["--amplitude", "5", "--f-min", "-1"], "--f-min = -1 Hz is out of range"),
    (["--amplitude", "5", "--f-min", "1", "--f-max", "0.5"], "--f-max = 0.5 Hz is out of range: valid is f_max > f_min"),
    (["--amplitude", "5", "--points", "1"], "--points = 1 is out of range"),
    (["--amplitude", "5", "--set", "wave.period=3"], "only the isolator's parameters"),
    (["--amplitude", "5", "--set", "isolator.model=2"], "--model full|reduced"),
    (["--amplitude", "5", "--set", "isolator.k=-1"], "k = -1.0 N/m is out of range"),
    (["--amplitude", "5", "--tolerance", "0"], "--tolerance: tolerance = 0.0 is out of range"),
    (["--amplitude", "5", "--eq18", "0.1"], "--eq18 makes the reduced model Eq. (18): it needs --model reduced"),
    (["--amplitude", "5", "--set", "isolator.m0=0.03"], "h was derived from the masses"),
])
def test_cli_frf_errors_are_one_line(fmu_env, tmp_path, capsys, args, message):
    assert main(["frf", "--out", str(tmp_path / "x")] + args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_ctrl_c_stops_both_workers_and_releases_them(fmus):
    # a KeyboardInterrupt in the parent's loop (here from the progress callback, where Ctrl-C lands
    # while the workers run) stops both sweeps at their next period, not at the end of the grid
    import multiprocessing

    calls = []

    def progress(*report):
        calls.append(report)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_frf(math.radians(2.0), model="reduced", f_min=0.5, f_max=1.0, points=40,
                sets=eq18_sets(0.3), fmus=fmus, progress=progress)
    assert len(calls) == 1 and calls[0][1] == 1  # after the first frequency of one direction
    assert multiprocessing.active_children() == []


# ------------------------------------------------------------------ one set of limits, the outputs

@pytest.mark.parametrize("call, args, message", [
    (lambda: frequencies(0.01, 50.0, 3), ["--f-min", "0.01", "--f-max", "50", "--points", "3"],
     "--f-max = 50 Hz is out of range: valid is 0.0001 Hz <= f <= 10 Hz"),
    (lambda: frequencies(1e-5, 1.0, 3), ["--f-min", "1e-5", "--f-max", "1"], "--f-min = 1e-05 Hz is out of range"),
    (lambda: frequencies(0.1, 1.0, 1), ["--points", "1"], "--points = 1 is out of range"),
    (lambda: frequencies(0.1, 1.0, 5000), ["--points", "5000"], "--points = 5000 is out of range"),
    (lambda: eq18_sets(-1.0), ["--model", "reduced", "--eq18", "-1"], "--eq18 = -1 is out of range"),
    (lambda: eq18_sets(11.0), ["--model", "reduced", "--eq18", "11"], "--eq18 = 11 is out of range"),
    (lambda: run_frf(math.radians(100.0)), ["--amplitude", "100"], "--amplitude = 100 deg is out of range"),
    (lambda: run_frf(0.1, points=2000, protocol=SweepProtocol(max_periods=1000)),
     ["--points", "2000", "--max-periods", "1000"], "more than the limit of 1e+08 steps a run"),
])
def test_the_api_and_the_command_line_refuse_the_same_values(call, args, message, tmp_path, capsys):
    from rockiso.errors import RockisoError

    with pytest.raises(RockisoError) as api:
        call()
    assert message in str(api.value)
    cli = ["frf"] + (["--amplitude", "5"] if "--amplitude" not in args else []) + args
    assert main(cli + ["--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    # the same words: the command line adds only its prefix
    assert str(api.value) in err


def _result(params, model, freqs, label=""):
    from rockiso.analysis.frf_result import FrfResult, not_run

    f = np.asarray(freqs, dtype=float)
    return FrfResult(model, 0.26, f, not_run(f), not_run(f), None, None, np.zeros(f.size, dtype=bool),
                     params, label=label)


def test_a_linearised_model_that_is_zero_is_left_out_not_minus_infinity():
    from rockiso.models.qzs_params import IsolatorParameters

    # the reduced model without c_t or friction: G(s) = 0 s/(I s^2) = 0
    r = _result(IsolatorParameters(c_t=0.0, mu=0.0), "reduced", np.geomspace(0.05, 0.5, 5))
    assert r.linearised_response(r.frequency_hz) is None and "G(s) = 0" in r.linearised_note()
    text = r.markdown()
    assert "inf" not in text and "G(s) = 0" in text
    data = _strict_json(r.json_bytes().decode())
    assert data["linearised"] is None and data["linearised_note"]
    rows = r.csv_bytes().decode().splitlines()
    assert rows[0].endswith("linear_isolator_transmissibility,linear_isolator_phase_deg")
    assert all(",,," in row for row in rows[1:])  # empty linearised cells, not "-inf"
    # the linear isolator is there, finite: Eq. (17) has no coupling, so it is the spring-damper
    assert data["linear_isolator"]["name"] == "spring_damper"
    assert all(math.isfinite(x) for x in data["linear_isolator"]["transmissibility"])
    assert r.plot_png()[:4] == b"\x89PNG"
    # with damping it is back, finite
    r2 = _result(IsolatorParameters(c_t=0.01), "reduced", r.frequency_hz)
    assert np.all(np.isfinite(r2.linearised_response(r2.frequency_hz)))


def test_averaging_jumps_are_reported_only_inside_the_swept_range():
    # Eq. (18) at Theta 0.26, zeta 0.17: folds at 0.649 and 0.776 Hz (docs/derivation.md section 6)
    r = _result(eq18_params(0.17), "reduced", np.linspace(0.60, 0.90, 5))
    av = r.averaging_summary()
    assert av["down_sweep_jump_hz"] == pytest.approx(0.649, abs=2e-3)
    assert av["up_sweep_jump_hz"] == pytest.approx(0.776, abs=2e-3)
    inside = _result(eq18_params(0.17), "reduced", np.linspace(0.70, 0.90, 5)).averaging_summary()
    assert inside["down_sweep_jump_hz"] is None and inside["up_sweep_jump_hz"] == pytest.approx(0.776, abs=2e-3)
    assert "down-sweep fold at 0.6488 Hz lies outside the swept 0.7-0.9 Hz" in inside["note"]
    outside = _result(eq18_params(0.17), "reduced", np.linspace(1.0, 2.0, 5)).averaging_summary()
    assert outside["down_sweep_jump_hz"] is None and outside["up_sweep_jump_hz"] is None


def _wrap_free(phases_deg):
    """No step between adjacent points larger than a jump between branches could make."""
    d = np.abs(np.diff(np.asarray([p for p in phases_deg if p is not None])))
    return d.max() < 90.0


@pytest.mark.slow
@pytest.mark.parametrize("model", ["full", "reduced"])
def test_frf_on_its_defaults_settles_at_every_point(model, fmu_env, capsys):
    # the design the FMU's defaults are to become (h = h_c + 0.1 mm, c_t = 0.003 N m s/rad), given
    # explicitly until they are: the paper's bare isolator has no viscous damping, and its free
    # oscillations never decay (flagged, not settled)
    from rockiso.models.qzs_params import IsolatorParameters

    design = ["--set", f"isolator.h={IsolatorParameters().h + 1e-4!r}", "--set", "isolator.c_t=0.003"]
    assert main(["frf", "--amplitude", "15", "--model", model, "--json"] + design) == 0
    data = _strict_json(capsys.readouterr().out)
    n = len(data["frequency_hz"])
    assert n == 20
    for d in ("up", "down"):
        assert all(data[d]["settled"]), (d, data[d]["settled"])
        assert _wrap_free(data[d]["phase_unwrapped_deg"])
    assert data["jump_detection_points"] == n
    lo, hi = data["frequency_hz"][0], data["frequency_hz"][-1]
    for key in ("up_sweep_jump_hz", "down_sweep_jump_hz"):
        assert data[key] is None or lo <= data[key] <= hi
        if data["averaging"] is not None:
            v = data["averaging"][key]
            assert v is None or lo <= v <= hi
    assert data["linearised"] is None or all(x is not None for x in data["linearised"]["transmissibility"])
    assert data["linear_isolator"]["keeps"] and data["settle_criterion"].startswith("a frequency has settled")


def test_phase_is_unwrapped_along_frequency():
    # a response whose phase passes -180 deg: (-180, 180] in phase_deg, continuous in the unwrapped
    from rockiso.analysis.frf_result import FrfResult, not_run
    from rockiso.models.qzs_params import IsolatorParameters
    from rockiso.models.stepped_sine import SteppedSine

    f = np.geomspace(0.1, 0.5, 6)
    deg = np.array([-170.0, -176.0, -179.5, 179.0, 175.0, 170.0])
    resp = 0.3 * np.exp(1j * np.radians(deg))
    up = SteppedSine(f, resp, np.ones(6, dtype=bool), np.full(6, 30), np.zeros(6))
    r = FrfResult("full", 0.26, f, up, not_run(f), None, None, np.zeros(6, dtype=bool),
                  IsolatorParameters(h=IsolatorParameters().h + 1e-4, c_t=0.003))
    data = _strict_json(r.json_bytes().decode())
    assert max(np.abs(np.diff(data["up"]["phase_deg"]))) > 300  # the wrap
    unwrapped = np.array(data["up"]["phase_unwrapped_deg"])
    np.testing.assert_allclose(np.diff(unwrapped), np.diff(np.unwrap(np.radians(deg))) * 180 / np.pi, atol=1e-9)
    assert _wrap_free(unwrapped)
    # placed by whole turns near the linear isolator (about -180 deg here, anti-phase)
    assert abs(unwrapped[0] + 170.0) < 1e-9 or abs(unwrapped[0] - 190.0) < 1e-9
