"""``rockiso linear`` and the linear references: the linearisations against finite differences of
the nonlinear models, and a small-amplitude co-simulation against the linearised mechanism."""
import json
import math
import sys
from pathlib import Path

import pytest

from rockiso.cli import main
from rockiso.analysis.linear import linearised_full_mechanism, linearised_reduced_model
from rockiso.analysis.linear_compare import isolator_params, linear_models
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
    from rockiso.models import qzs_mechanism as mech
    K = float(mech.torque(p, rho)) / rho
    G = refs["spring_damper"].tf
    assert refs["spring_damper"].info["stiffness"] == pytest.approx(K, rel=1e-12)
    assert complex(G(1e-6j)) == pytest.approx(1.0, abs=1e-6)  # a spring: the platform follows slowly
    assert set(refs) == {"linearised", "equivalent_linear", "spring_damper"}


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
    # the verdict: within 10 % around the excitation frequency 1/3 Hz
    assert any(lo <= 1 / 3 <= hi for lo, hi in lin["within_10_percent_hz"])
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
