"""``rockiso linear`` and the linear references: the linearisations against finite differences of
the nonlinear models, and a small-amplitude co-simulation against the linearised mechanism."""
import json
import math
import sys
from pathlib import Path

import pytest

from rockiso.cli import main
from rockiso.analysis.linear import (coupled_spring_damper, linearised_full_mechanism, linearised_reduced_model,
                                     spring_damper)
from rockiso.analysis.linear_compare import isolator_params, linear_models
from rockiso.models import qzs_mechanism as mech
from rockiso.models.qzs_dynamics import FullMechanism, ReducedModel
from rockiso.models.qzs_params import IsolatorParameters

sys.path.insert(0, str(Path(__file__).parent))
from cosim_helpers import fmu_env, scenario_fmus  # noqa: E402,F401


def _jacobian_tf(model, s):
    """phi/theta at s from central differences of the nonlinear acceleration at rest: with
    phi'' = a_p phi + a_v phi' + b_p theta + b_v theta' + b_a theta''."""
    acc, e = model.acceleration, 1e-7
    z = (0.0, 0.0, 0.0, 0.0, 0.0)
    d = []
    for i in range(5):
        up, dn = list(z), list(z)
        up[i], dn[i] = e, -e
        d.append((acc(*up) - acc(*dn)) / (2 * e))
    a_p, a_v, b_p, b_v, b_a = d
    return (b_a * s * s + b_v * s + b_p) / (s * s - a_v * s - a_p)


@pytest.mark.parametrize("kw", [dict(h=-0.025, c_t=0.3), dict(h=0.0, c_paper=4.0, mu=8e-4),
                                dict(h=-0.03, l5=0.2995, c_t=0.1)])
def test_linearisations_match_finite_differences_of_the_nonlinear_models(kw):
    p = IsolatorParameters(**kw)
    for s in (0.3j, 2.0j, 7.0j, 0.5 + 1.0j):
        assert complex(linearised_full_mechanism(p)(s)) == pytest.approx(_jacobian_tf(FullMechanism(p), s), rel=1e-6)
        assert complex(linearised_reduced_model(p)(s)) == pytest.approx(_jacobian_tf(ReducedModel(p), s), rel=1e-6)


def test_isolator_params_follow_the_fmu_rules():
    p = isolator_params({"model": 2, "use_rate_inputs": True, "k": 150.0, "h": IsolatorParameters().h,
                         "max_substep": 0.005})
    # a derived parameter at its derived start value counts as not given (it is derived again)
    assert p.k == 150.0 and "h" in p.derived_fields() and "lambda1" in p.derived_fields()
    from rockiso.errors import RockisoError
    with pytest.raises(RockisoError, match=r"--set isolator.k=-1: k = -1.0 N/m is out of range"):
        isolator_params({"k": -1.0}, {"k": "--set isolator.k=-1"})


def test_spring_damper_reference_has_the_static_secant_stiffness():
    p = IsolatorParameters()
    rho = math.radians(10.0)
    refs = linear_models(p, "full", rho=rho)
    K = float(mech.torque(p, rho)) / rho
    G = refs["spring_damper"].tf
    assert refs["spring_damper"].info["stiffness"] == pytest.approx(K, rel=1e-12)
    assert complex(G(1e-6j)) == pytest.approx(1.0, abs=1e-6)  # a spring: the platform follows slowly
    assert set(refs) == {"linearised", "equivalent_linear", "coupled_spring_damper", "spring_damper"}
    # like for like: the coupled one has the mechanism's inertia and coupling, the bare one only lacks C
    C, I = float(mech.coupling(p, 0.0)), mech.effective_inertia(p)
    assert refs["coupled_spring_damper"].info["coupling"] == pytest.approx(C, rel=1e-12)
    assert refs["spring_damper"].info["inertia"] == refs["coupled_spring_damper"].info["inertia"] == I
    assert complex(refs["coupled_spring_damper"].tf(1e6j)) == pytest.approx(-C / I, rel=1e-6)
    assert abs(complex(G(1e6j))) < 1e-6  # no floor without the coupling
    # each says what it keeps and drops
    assert any("inertial coupling" in k for k in refs["coupled_spring_damper"].keeps)
    assert any("inertial coupling" in d for d in refs["spring_damper"].drops)
    assert not any("inertial coupling" in k for k in refs["spring_damper"].keeps)
    for ref in refs.values():
        assert ref.keeps and ref.drops and {"stiffness", "damping", "inertia"} <= set(ref.matched)
    # the reduced model has no coupling: no coupled reference to set beside the bare one
    assert set(linear_models(p, "reduced", rho=rho)) == {"linearised", "equivalent_linear", "spring_damper"}


@pytest.mark.parametrize("I, C, K, c", [(0.64, 0.2277, 0.03, 0.003), (0.5, 0.0, 2.0, 0.4), (1.2, -0.3, 5.0, 0.0)])
def test_spring_dampers_are_their_closed_forms(I, C, K, c):
    # I phi'' + C theta'' + c (phi' - theta') + K (phi - theta) = 0 at s = j w:
    # phi/theta = (K + C w^2 + j c w)/(K - I w^2 + j c w)
    for w in (0.05, 0.3, 1.0, 3.0, 40.0):
        closed = (K + C * w * w + 1j * c * w) / (K - I * w * w + 1j * c * w)
        assert complex(coupled_spring_damper(I, C, K, c)(1j * w)) == pytest.approx(closed, rel=1e-12)
        bare = (K + 1j * c * w) / (K - I * w * w + 1j * c * w)
        assert complex(spring_damper(I, K, c)(1j * w)) == pytest.approx(bare, rel=1e-12)


def test_coupled_spring_damper_forced_response_is_its_ode():
    # python-control's forced_response against scipy's integration of the equation of motion itself
    import control
    import numpy as np
    from scipy.integrate import solve_ivp

    I, C, K, c, A, w = 0.64, 0.2277, 0.6, 0.2, 0.1, 1.3
    t = np.linspace(0.0, 40.0, 40001)  # 1 ms: forced_response's linear hold of theta is then within 1e-7
    theta = lambda x: A * np.sin(w * x) * (1 - np.exp(-x))  # noqa: E731
    dth = lambda x: A * (w * np.cos(w * x) * (1 - np.exp(-x)) + np.sin(w * x) * np.exp(-x))  # noqa: E731
    ddth = lambda x: A * (-w * w * np.sin(w * x) * (1 - np.exp(-x)) + 2 * w * np.cos(w * x) * np.exp(-x)  # noqa: E731
                          - np.sin(w * x) * np.exp(-x))

    def rhs(x, y):
        phi, dphi = y
        return [dphi, -(C * ddth(x) + c * (dphi - dth(x)) + K * (phi - theta(x))) / I]

    ode = solve_ivp(rhs, (0, 40), [0.0, 0.0], t_eval=t, rtol=1e-11, atol=1e-13).y[0]
    r = control.forced_response(coupled_spring_damper(I, C, K, c), T=t, U=theta(t))
    assert np.max(np.abs(np.asarray(r.outputs).ravel() - ode)) < 1e-6 * A


def test_cli_linear_small_amplitude_gives_the_linearised_reduction(fmu_env, tmp_path, capsys):
    # 0.5 deg at T = 3 s on a pendulum-like platform with torsional damping: near its resonance
    out = tmp_path / "lin"
    code = main(["linear", "paper-T3-A3", "--set", f"wave.amplitude={math.radians(0.5)!r}",
                 "--set", "isolator.h=-0.025", "--set", "isolator.c_t=0.3", "--json", "--out", str(out)])
    assert code == 0
    data = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"JSON holds {c}"))
    cos, lin = data["cosim"], data["linear"]["linearised"]
    assert abs(cos["reduction"]) > 0.05  # not a trivial case: phi differs clearly from theta
    assert lin["reduction"] == pytest.approx(cos["reduction"], abs=0.005)
    assert lin["rms"] == pytest.approx(cos["rms"], rel=0.005)
    assert lin["rms_error"] < 0.005 * cos["rms"]
    # a harmonic run is judged at its one frequency, 1/3 Hz, not over a band
    assert data["excitation"]["kind"] == "tone"
    assert data["excitation"]["frequency_hz"] == pytest.approx(1 / 3, rel=1e-12)
    assert lin["within_10_percent_hz"] == [[pytest.approx(1 / 3), pytest.approx(1 / 3)]]
    assert lin["tone"]["within_10_percent"] is True
    assert data["excited_band_hz"] == [[pytest.approx(1 / 3), pytest.approx(1 / 3)]]
    # the first harmonic of the linearised model's forced response is its Bode value at the tone
    assert lin["tone"]["transmissibility"] == pytest.approx(lin["tone"]["bode"]["transmissibility"], rel=1e-3)
    for key in ("rms", "reduction", "rms_error"):
        assert all(key in m for m in data["linear"].values())
    assert {p.name for p in out.iterdir()} == {"linear.json", "time_series.png", "transfer.png", "verdict.md"}
    assert "linearised" in (out / "verdict.md").read_text()


@pytest.mark.parametrize("args, message", [
    (["no-such-scenario"], "unknown scenario 'no-such-scenario'"),
    (["paper-T3-A3", "--set", "isolator.k=-1"], "k = -1.0 N/m is out of range"),
    (["paper-T3-A3", "--stop-time", "-5"], "--stop-time -5.0"),
])
def test_cli_linear_errors_are_one_line(fmu_env, tmp_path, capsys, args, message):
    assert main(["linear"] + args + ["--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def _bundled():
    from rockiso.scenario import list_scenarios

    return [p.name for p in list_scenarios()]


@pytest.mark.parametrize("name", _bundled())
def test_every_bundled_scenario_runs_on_its_defaults(name, fmu_env, capsys):
    # whatever the scenarios' designs and stop times are: each is a template a user copies
    code = main(["linear", name, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    data = json.loads(captured.out)
    refs = data["linear"]
    assert {"linearised", "equivalent_linear", "spring_damper"} <= set(refs)
    for ref in refs.values():
        assert ref["keeps"] and ref["drops"] and ref["label"] and ref["matched"]["stiffness"]
    if data["model"] == "full":
        assert "coupled_spring_damper" in refs
        assert any("inertial coupling" in d for d in refs["spring_damper"]["drops"])
    est = data["transfer_estimate"]
    assert est["coherence_threshold"] == 0.9 and est["window"] == "hann" and est["averages"] >= 2
    assert est["used_for_verdict"] is (data["excitation"]["kind"] == "broadband")
    if data["excitation"]["kind"] == "tone":
        f = data["excitation"]["frequency_hz"]
        assert data["excited_band_hz"] == [[f, f]]
        for ref in refs.values():
            assert ref["within_10_percent_hz"] in ([], [[f, f]])
    else:
        # every band lies inside one run of bins that count
        valid = est["valid_bands_hz"]
        for ref in refs.values():
            for lo, hi in ref["within_10_percent_hz"]:
                assert any(a <= lo <= hi <= b for a, b in valid), (lo, hi, valid)


def test_a_run_too_short_says_the_shortest_stop_time_that_works(fmu_env, tmp_path, capsys):
    from cosim_helpers import copy_scenario, edit_text

    # 20 s of a 3 s tone: 10 s of steady state, 3 whole periods; 4 need 24 s
    assert main(["linear", "paper-T3-A3", "--stop-time", "20"]) == 2
    err = capsys.readouterr().err
    assert "--stop-time 20: " in err and "the shortest stop time that works is 24 s" in err, err
    assert main(["linear", "paper-T3-A3", "--stop-time", "24", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["excitation"]["periods"] == 4
    # the chirp: its cycles over the steady half follow from its parameters
    assert main(["linear", "chirp", "--stop-time", "5"]) == 2
    err = capsys.readouterr().err
    shortest = float(err.split("the shortest stop time that works is ")[1].split(" s")[0])
    assert main(["linear", "chirp", "--stop-time", repr(shortest), "--json"]) == 0, capsys.readouterr().err
    capsys.readouterr()
    # a scenario whose own stop time is too short: the message does not blame an option not given
    folder = copy_scenario("paper-T3-A3", tmp_path)
    edit_text(folder / "SystemStructure.ssd", 'stopTime="60.0"', 'stopTime="20.0"')
    assert main(["linear", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "--stop-time" not in err and "the shortest stop time that works is 24 s" in err, err
    assert err.count("\n") == 1


def test_reduced_model_has_no_coupled_reference_and_says_why(fmu_env, capsys):
    assert main(["linear", "paper-T3-A3", "--set", "isolator.model=2", "--set", "isolator.c_t=0.05",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["model"] == "reduced"
    assert set(data["linear"]) == {"linearised", "equivalent_linear", "spring_damper"}
    assert any("no inertial coupling" in n for n in data["notes"])


def test_references_follow_the_fmus_own_defaults(scenario_fmus):
    # the FMU's start values under the scenario's values: an FMU whose default c_t differs gives
    # references with its c_t, and h is derived again from its payload as the FMU derives it
    import copy
    from types import SimpleNamespace

    from rockiso.analysis.linear_compare import component_model, component_parameters
    from rockiso.run import prepare

    iso = prepare("paper-T3-A3", fmus=scenario_fmus, sets=["isolator.k=150"]).component("isolator")
    variables = {v.name: copy.copy(v) for v in iso.md.modelVariables}
    variables["c_t"].start = "0.05"
    variables["m0"].start = "32.0"
    scenario_values = copy.copy(iso.component)
    scenario_values.parameters = {n: p for n, p in iso.component.parameters.items() if n not in ("c_t", "m0")}
    fake = SimpleNamespace(name="isolator", md=iso.md, variables=variables, component=scenario_values)
    p = component_parameters(fake)
    assert p.c_t == 0.05 and p.k == 150.0 and p.m0 == 32.0
    assert p.h == pytest.approx(IsolatorParameters(m0=32.0, dh=p.dh).h, rel=1e-12)
    assert component_model(fake) == "full"
    variables["model"].start = "2"
    assert component_model(fake) == "reduced"
