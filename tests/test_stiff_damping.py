"""A heavily damped isolator (c_t, c_paper up to their 1e6 limit) is simulated, in bounded
time, not stopped by the evaluation limit after two minutes.

The monolithic reference (``qzs_dynamics.simulate``) chooses its method from the damping rate
|d phi''/d phi'| (``choose_method``): DOP853 as before unless the damper would hold an explicit step
below what the accuracy needs, then the implicit Radau, whose cost does not grow with the damping.
The references: DOP853 itself where it still finishes (a second method), and the heavy-damping limit
in closed form: with the rate r >> 1/T the fast mode has died out and psi' follows quasi-statically,
psi' = (a0(t) - theta''(t)) / r with a0 the acceleration at psi = psi' = 0 (phi'' = theta'' + psi''
and psi'' is of order 1/r smaller).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401
from rockiso.models.excitation import Harmonic
from rockiso.models.qzs_dynamics import choose_method, damping_rate, make_model, simulate
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.validation import LimitError

ROCKING = Harmonic(math.radians(3.0), 12.0)


# (the reduced model has no c_paper damper: that case is the full mechanism's only)
@pytest.mark.parametrize("kind, damping", [(k, d) for k in ("full", "reduced")
                                           for d in (dict(c_t=1e3), dict(c_t=1e5), dict(c_t=1e6), dict(c_paper=1e6))
                                           if not (k == "reduced" and "c_paper" in d)],
                         ids=lambda x: x if isinstance(x, str) else ",".join(f"{k}={v:g}" for k, v in x.items()))
def test_a_heavily_damped_isolator_follows_the_deck_in_bounded_evaluations(kind, damping):
    model = make_model(kind, IsolatorParameters(**damping))
    rate = damping_rate(model, ROCKING)
    assert rate > 100.0  # stiff: an explicit step would have to stay below 3 / rate
    r = simulate(model, ROCKING, 48.0)
    assert r.info["method"] == "Radau" and r.info["damping_rate"] == rate
    # bounded whatever the damping: measured 16,500 for 48 s (DOP853 needed 396,000 at c_t = 1e3
    # and passed 2,000,000 at 1e4)
    assert r.info["nfev"] < 40_000, r.info
    # the closed form of the heavy-damping limit, over the second half (the start's transient gone)
    late = r.t >= 24.0
    a0 = np.array([model.acceleration(th, thd, th, thd, thdd)
                   for th, thd, thdd in zip(r.theta[late], r.theta_dot[late], r.theta_ddot[late])])
    quasi = (a0 - r.theta_ddot[late]) / rate
    psi_dot = r.phi_dot[late] - r.theta_dot[late]
    scale = float(np.abs(quasi).max())
    assert scale > 0
    assert float(np.abs(psi_dot - quasi).max()) < 0.02 * scale, (float(np.abs(psi_dot - quasi).max()), scale)
    if "c_t" in damping:  # the platform follows the deck: |psi| below 0.1 % of the deck's 3 deg
        assert float(np.abs(r.psi[late]).max()) < 1e-3 * math.radians(3.0)


def test_radau_agrees_with_dop853_where_dop853_still_finishes():
    model = make_model("full", IsolatorParameters(c_t=1e3))
    implicit = simulate(model, ROCKING, 24.0)
    explicit = simulate(model, ROCKING, 24.0, method="DOP853")
    assert implicit.info["method"] == "Radau" and explicit.info["method"] == "DOP853"
    assert explicit.info["nfev"] > 5 * implicit.info["nfev"]  # measured 198,149 and 9,652
    # measured 1.9e-12 rad over 48 s; psi itself is 3e-5 rad
    assert float(np.abs(implicit.phi - explicit.phi).max()) < 1e-10


def test_an_ordinary_isolator_keeps_dop853():
    # the paper's isolator (friction mu = 8e-4, 10 ms-scale rate 9.6 /s) over its 40 periods, and the
    # defaults: the reference results of every accuracy test are unchanged
    for params, t_end in [(IsolatorParameters(mu=8e-4), 480.0), (IsolatorParameters(), 3600.0),
                          (IsolatorParameters(c=1e6), 480.0)]:
        method, rate = choose_method(make_model("full", params), ROCKING, t_end)
        assert method == "DOP853", (params, rate)
    assert simulate(make_model("full", IsolatorParameters()), ROCKING, 12.0).info["method"] == "DOP853"


def test_the_evaluation_limit_still_stops_a_run_that_needs_more():
    # DOP853 forced on the stiff damper: stopped at the limit with the figures, as before
    with pytest.raises(LimitError, match=r"needs more than 20,000 evaluations .* stopped at t = "):
        simulate(make_model("full", IsolatorParameters(c_t=1e5)), ROCKING, 120.0, method="DOP853",
                 max_evaluations=20_000)


def test_simulate_command_takes_the_largest_damping(capsys):
    # it was stopped by the evaluation limit after about two minutes
    from rockiso.cli import main

    assert main(["simulate", "--period", "12", "--amplitude", "3", "--c-t", "1e6", "--stop-time", "120",
                 "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["reduction"] == pytest.approx(0.0, abs=1e-4), out  # the platform follows the deck


# ------------------------------------------------------- the co-simulation: the FMU's own stepper

def test_the_cost_estimate_matches_the_fmus_stepper():
    # the evaluations the estimate predicts per second of run against those the FMU's stepper
    # (models.qzs_stepper, what the FMU runs) counts, at 10 ms communication steps
    from types import SimpleNamespace

    from rockiso.models.qzs_stepper import IsolatorStepper
    from rockiso.fmu_src.traits import traits

    rocking = Harmonic(math.radians(3.0), 3.0)
    for c_t in (1e4, 1e5):
        model = make_model("full", IsolatorParameters(c_t=c_t))
        stepper = IsolatorStepper(model)
        stepper.start(0.0, 0.0, 0.0)
        n, H = 20, 0.01
        for i in range(n):
            assert stepper.step(i * H, H, rocking(i * H)[0]), stepper.failure
        counted = stepper.nfev / (n * H)  # per second of run
        predicted = traits("QzsIsolator").cost({"c_t": c_t}).evaluations_per_second
        assert 0.5 * predicted < counted < 2.0 * predicted, (c_t, counted, predicted)  # measured 0.94, 1.05


def _never(*args, **kwargs):
    raise AssertionError("the co-simulation started although its cost was known to be past the limit")


def test_a_run_too_stiff_for_the_fmu_is_refused_before_it_starts(tmp_path, capsys, fmu_env, monkeypatch):
    # c_t = 1e6 over paper-T3-A3's 60 s: about 14 minutes of the FMU's explicit integrator (131 ms a
    # 10 ms step measured); it ran them. Now refused with the figures, nothing instantiated, nothing written.
    from rockiso.cli import main
    from rockiso.engines import ENGINES

    for engine in ENGINES.values():
        monkeypatch.setattr(type(engine), "run", _never)
    for argv in (["run", "paper-T3-A3", "--set", "isolator.c_t=1e6", "--out", str(tmp_path / "o")],
                 ["sweep", "paper-T3-A3", "--param", "isolator.c_t=1,1e6", "--out", str(tmp_path / "s")]):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, err
        line = err[0]
        assert "component 'isolator': its damping makes the equations of motion stiff (damping rate " \
               "|d phi''/d phi'| = 1.56e+06 /s)" in line, line
        assert "about 4.1e+08 evaluations for the 60 s of the run" in line and "limit of 6e+07" in line, line
        assert "shorten the run to at most 8.74 s" in line, line
    assert "the case isolator.c_t=1e6: " in line
    assert list(tmp_path.iterdir()) == []


def test_a_short_heavily_damped_run_runs(tmp_path, fmu_env):
    # within the limit the co-simulated platform follows the deck, as the monolithic one does
    from rockiso.cli import main

    out = tmp_path / "o"
    assert main(["run", "paper-T3-A3", "--set", "isolator.c_t=1e5", "--stop-time", "1", "--out", str(out)]) == 0
    import csv

    rows = list(csv.DictReader((out / "results.csv").open()))
    psi = [abs(float(r["isolator.phi"]) - float(r["wave.theta"])) for r in rows]
    assert max(psi) < 1e-5, max(psi)  # quasi-static: (I_eff + ...) theta' / c_t, about 1e-6 rad here


def test_frf_refuses_a_damper_too_stiff_for_its_sweep_before_it_starts(capsys, fmu_env, monkeypatch):
    # frf steps the FMU through a session of its own, not a run: its least simulated time is known
    # from the frequencies (the settling test's three measurement windows of 10 periods each)
    import rockiso.analysis.frf as frf
    from rockiso.cli import main

    monkeypatch.setattr(frf, "_run_jobs", _never)
    try:
        code = main(["frf", "--amplitude", "3", "--points", "4", "--set", "isolator.c_t=1e5"])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    # 30 periods at each of 0.05, 0.108, 0.232, 0.5 Hz (4 log-spaced, the defaults 0.05-0.5 Hz): 1068 s
    assert "about 7.3e+08 evaluations for the 1068 s that a direction of the sweep simulates at least" in err[0]
    assert "so that a direction simulates at most 87.4 s" in err[0], err[0]


def test_a_sweep_case_refused_up_front_is_named_as_the_case_given(tmp_path, capsys, fmu_env):
    """A case's value out of range was said as a --set the user never wrote (--set 'isolator.k=-1')."""
    from rockiso.cli import main

    code = main(["sweep", "paper-T3-A3", "--param", "isolator.k=-1,1", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0] == ("rockiso sweep: error: the case isolator.k=-1: k = -1.0 N/m is out of range: valid is "
                      "0 N/m <= k <= 1e+08 N/m (QzsIsolator.fmu, component 'isolator')"), err
