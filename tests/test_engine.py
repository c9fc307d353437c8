"""The co-simulation engines on the real FMUs: fmpy master vs libcosim, Jacobi vs Gauss-Seidel,
the master vs a monolithic solve_ivp of the isolator, the time grid, cleanup, the non-finite check and declared unit conversions in every engine."""
from __future__ import annotations

import math

import numpy as np
import pytest

import rockiso.engines.fmpy_instance as fmpy_instance
from rockiso.engines import ENGINES
from rockiso.engines.fmpy_master import dependency_order
from cosim_helpers import (SCENARIOS, copy_scenario, declare_conversions, degree_fmus, edit_text,  # noqa: F401
                           probe_fmu, scenario_fmus, with_probe)
from rockiso.run import prepare, run_bound, run_scenario
from rockiso.errors import RockisoError

SHORT = 3.0  # s: 300 macro steps per scenario and engine


@pytest.mark.parametrize("name", SCENARIOS)
def test_fmpy_master_and_libcosim_agree(name, scenario_fmus):
    bound = prepare(name, stop_time=SHORT, fmus=scenario_fmus)
    a = run_bound(bound, engine="fmpy")
    b = run_bound(bound, engine="libcosim")
    assert a.columns == b.columns
    assert len(a.array) == round(SHORT / 0.01) + 1
    diff = np.max(np.abs(a.matrix() - b.matrix()))
    print(f"{name}: max |fmpy - libcosim| = {diff:.3g}")
    assert diff <= 1e-12
    # not trivially equal: the isolator moved
    assert np.max(np.abs(a["isolator.phi"])) > 1e-6


def test_time_grid_is_n_times_h(scenario_fmus):
    res = run_scenario("paper-T3-A3", stop_time=SHORT, fmus=scenario_fmus)
    n = np.arange(len(res.time))
    assert np.array_equal(res.time, n * 10_000_000 / 1e9)  # integer counter, never accumulated
    assert res.time[-1] == SHORT


def _sensor_without_rates(bound):
    """Feed the sensor the angle only (its rate inputs stay 0) and switch its errors off: its sample
    at t_{n+1} is then exactly the phi input it holds during the step t_n -> t_{n+1}."""
    scn = bound.scenario
    scn.connections = [c for c in scn.connections if not (c.end_element == "sensor" and c.end_connector != "phi")]
    sensor = scn.component("sensor")
    sensor.connectors = [c for c in sensor.connectors if c.name not in ("phi_dot", "phi_ddot")]
    return bound


ERRORS_OFF = ["sensor.noise_density=0", "sensor.bandwidth=0", "sensor.bias=0", "sensor.bias_instability=0",
              "sensor.random_walk=0", "sensor.resolution=0", "sensor.lever_arm=0", "sensor.sample_rate=100"]


def test_jacobi_delays_each_link_by_one_step_gauss_seidel_does_not(scenario_fmus):
    bound = _sensor_without_rates(prepare("paper-T3-A15", stop_time=SHORT, sets=ERRORS_OFF, fmus=scenario_fmus))
    jac = run_bound(bound, algorithm="jacobi")
    gs = run_bound(bound, algorithm="gauss-seidel")
    assert np.array_equal(jac.time, gs.time)
    phi_j, meas_j = jac["isolator.phi"], jac["sensor.phi_measured"]
    phi_g, meas_g = gs["isolator.phi"], gs["sensor.phi_measured"]
    # the source does not care
    for c in ("wave.theta", "wave.theta_dot", "wave.theta_ddot"):
        assert np.array_equal(jac[c], gs[c])
    # Jacobi: the sensor's sample at t_{n+1} is the isolator's phi at t_n (one macro step late)
    assert np.array_equal(meas_j[1:], phi_j[:-1])
    # Gauss-Seidel: the sensor steps after the isolator and sees its phi at t_{n+1}
    assert np.array_equal(meas_g[1:], phi_g[1:])
    # the isolator under Gauss-Seidel gets the base motion one step early: a change of the order of
    # the base motion in one step, not more
    d = np.max(np.abs(phi_g - phi_j))
    one_step = np.max(np.abs(np.diff(jac["wave.theta"])))
    print(f"max |phi_GS - phi_Jacobi| = {d:.3g} rad over {SHORT} s (theta moves {one_step:.3g} rad per step)")
    assert 0 < d < 2 * one_step


def test_gauss_seidel_order_follows_the_connections_not_the_file(scenario_fmus):
    bound = prepare("paper-T3-A3", stop_time=1.0, fmus=scenario_fmus)
    assert [bound.components[i].name for i in dependency_order(bound)] == ["wave", "isolator", "sensor"]
    ref = run_bound(bound, algorithm="gauss-seidel")
    bound.components.reverse()
    bound.scenario.components.reverse()
    assert [bound.components[i].name for i in dependency_order(bound)] == ["wave", "isolator", "sensor"]
    rev = run_bound(bound, algorithm="gauss-seidel")
    for c in ref.columns:
        assert np.array_equal(ref[c], rev[c]), c


@pytest.mark.parametrize("rates", [True, False])
def test_master_matches_a_monolithic_solve_ivp_of_the_isolator(rates, scenario_fmus):
    from rockiso.models.excitation import Harmonic
    from rockiso.models.qzs_dynamics import make_model, simulate
    from rockiso.models.qzs_params import IsolatorParameters

    res = run_scenario("paper-T12-A15", stop_time=120.0, sets=[f"isolator.use_rate_inputs={str(rates).lower()}"],
                       fmus=scenario_fmus)
    ex = Harmonic(math.radians(15.0), 12.0, ramp_time=36.0)
    ref = simulate(make_model("full", IsolatorParameters(k=200.0, c=10.0)), ex, 120.0, t_eval=res.time,
                   rtol=1e-11, atol=1e-13)
    theta_err = np.max(np.abs(res["wave.theta"] - ref.theta))
    err = np.max(np.abs(res["isolator.phi"] - ref.phi))
    print(f"use_rate_inputs={rates}: max |theta - exact| = {theta_err:.3g}, max |phi - solve_ivp| = {err:.3g} rad")
    assert theta_err < 1e-14
    assert err <= 1e-6
    assert np.max(np.abs(ref.phi)) > 0.05  # the comparison is not between two zeros


def test_parameters_are_set_before_setup_experiment(scenario_fmus, monkeypatch):
    """Each FMU gets every .ssv parameter (with the --set overrides) after fmi2Instantiate and before
    fmi2SetupExperiment, then enters and leaves initialization mode; a run on instances kept from an
    earlier run (reset, rockiso.engines.reuse) sets them all again in the same order."""
    from rockiso.engines.reuse import POOL

    POOL.clear()  # new instances, made through the recording FMU2Slave below
    calls = []
    real = fmpy_instance.FMU2Slave

    def recording(**kw):
        fmu = real(**kw)
        name = kw["instanceName"]

        def wrap(method, what):
            original = getattr(fmu, method)

            def call(*args, **kwargs):
                calls.append((name, what) + (tuple(zip(*args[:2])) if what == "set" else ()))
                return original(*args, **kwargs)
            setattr(fmu, method, call)  # on the instance: fmpy binds its C functions by class

        for method in ("setReal", "setInteger", "setBoolean", "setString"):
            wrap(method, "set")
        wrap("setupExperiment", "setupExperiment")
        wrap("enterInitializationMode", "enter")
        wrap("exitInitializationMode", "exit")
        return fmu

    monkeypatch.setattr(fmpy_instance, "FMU2Slave", recording)
    bound = prepare("paper-fig12", stop_time=0.1, sets=["isolator.k=150", "sensor.seed=7"], fmus=scenario_fmus)
    for run in range(2):
        del calls[:]
        run_bound(bound)
        for bc in bound.components:
            mine = [c[1:] for c in calls if c[0] == bc.name]
            kinds = [c[0] for c in mine]
            assert kinds[-3:] == ["setupExperiment", "enter", "exit"], (run, bc.name, kinds)
            assert set(kinds[:-3]) == {"set"}, (bc.name, kinds)
            given = {pair for c in mine[:-3] for pair in c[1:]}
            expected = {(bc.variables[p.name].valueReference, p.value)
                        for p in bc.component.parameters.values()}
            assert given == expected, bc.name
    iso = bound.component("isolator")
    assert (iso.variables["k"].valueReference, 150.0) in {pair for c in calls if c[0] == "isolator" for pair in c[2:]}


@pytest.mark.parametrize("reuse", [False, True])
def test_every_fmu_is_freed_on_success_and_on_error(scenario_fmus, monkeypatch, tmp_path, reuse):
    """Without reuse every instance is freed after a run and its unzipped folder deleted; with it
    (the default, rockiso.engines.reuse) a completed run's instances are reset and kept, one per
    component, and a failed run's are freed, never kept."""
    from rockiso.engines.reuse import POOL

    freed = []
    original = fmpy_instance.FmpyInstance.free

    def counting_free(self):
        freed.append(self.name)
        original(self)

    POOL.clear()
    monkeypatch.setattr(fmpy_instance.FmpyInstance, "free", counting_free)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "1" if reuse else "0")
    monkeypatch.setenv("ROCKISO_CACHE", str(tmp_path / "cache"))
    run_scenario("paper-T3-A3", stop_time=0.1, fmus=scenario_fmus)
    assert sorted(freed) == ([] if reuse else ["isolator", "sensor", "wave"])
    assert POOL.idle_count() == (3 if reuse else 0)
    freed.clear()
    with pytest.raises(RockisoError) as exc:
        # Iz4 = 0 passes the modelDescription's min (0) but not the FMU's Iz4 > 0: rejected in the FMU
        run_scenario("paper-T3-A3", stop_time=0.1, sets=["isolator.Iz4=0"], fmus=scenario_fmus)
    msg = str(exc.value)
    assert "isolator" in msg and "Iz4 = 0.0" in msg
    assert sorted(freed) == ["isolator", "sensor", "wave"]  # the kept ones were used, then freed
    assert POOL.idle_count() == 0
    assert list((tmp_path / "tmp").iterdir()) == []  # no unzipped FMU left behind
    unpacked = sorted(p.name.split("-")[0] for p in (tmp_path / "cache" / "unpacked").iterdir()) \
        if reuse else []
    assert unpacked == (["QzsIsolator", "SeaWave", "TiltSensor"] if reuse else [])
    # and the libraries really were released: the same FMUs run again in this process
    res = run_scenario("paper-T3-A3", stop_time=0.1, fmus=scenario_fmus)
    assert np.all(np.isfinite(res.matrix()))
    POOL.clear()


def test_step_failure_names_the_component_and_time(scenario_fmus, tmp_path):
    # a torsional damper far too stiff for the sub-step makes the isolator's fixed-step RK4 diverge:
    # it discards the step; the error-controlled default integrator would shorten its steps
    with pytest.raises(RockisoError) as exc:
        run_scenario("paper-T3-A15", stop_time=5.0, sets=["isolator.c_t=1e4", "isolator.integrator=2",
                                                          "isolator.max_substep=0.01"],
                     fmus=scenario_fmus)
    msg = str(exc.value)
    print(msg)
    assert "component 'isolator'" in msg and "fmi2DoStep from t = " in msg


@pytest.mark.parametrize("engine_name", sorted(ENGINES))  # every engine in the registry
def test_runs_from_a_temporary_folder_with_any_characters(scenario_fmus, tmp_path, monkeypatch,
                                                         engine_name):
    """Both engines unpack the FMUs into the temporary folder and pass its name in the resource URI,
    percent-encoded (libcosim escapes all but letters, digits, / . _ ~ - and space; our master uses
    Path.as_uri()). pythonfmu crashed on any escape but %20; the FMUs' native loader decodes them,
    so a run from such a folder gives the same results as from a plain one."""
    bound = prepare("paper-T3-A3", stop_time=0.2, fmus=scenario_fmus)
    plain = run_bound(bound, engine=engine_name)
    weird = tmp_path / "run#1 + ü %41%20"
    weird.mkdir()
    monkeypatch.setenv("TMPDIR", str(weird))
    monkeypatch.setattr("tempfile.tempdir", None)  # re-read TMPDIR
    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "0")  # the fmpy engine: a temporary folder per run
    again = run_bound(bound, engine=engine_name)
    np.testing.assert_array_equal(again.matrix(), plain.matrix())
    assert list(weird.iterdir()) == []  # cleaned up
    if engine_name == "fmpy":  # reused: unpacked once into the cache, which may be such a folder too
        from rockiso.engines.reuse import POOL

        monkeypatch.setenv("ROCKISO_REUSE_FMUS", "1")
        monkeypatch.setenv("ROCKISO_CACHE", str(weird / "cache"))
        POOL.clear()
        for _ in range(2):
            np.testing.assert_array_equal(run_bound(bound).matrix(), plain.matrix())
        assert len(list((weird / "cache" / "unpacked").iterdir())) == 3
        POOL.clear()


def test_runs_leave_sys_path_as_they_found_it(scenario_fmus):
    # pythonfmu adds each instance's resources folder to sys.path; a sweep worker runs many cases
    import sys

    run_scenario("paper-T3-A3", stop_time=0.1, fmus=scenario_fmus)
    before = list(sys.path)
    for _ in range(3):
        run_scenario("paper-T3-A3", stop_time=0.1, fmus=scenario_fmus)
    assert sys.path == before


@pytest.mark.parametrize("engine_name", sorted(ENGINES))  # every engine in the registry
def test_initialization_propagates_outputs_that_depend_on_inputs(scenario_fmus, engine_name):
    # The FMUs recompute their outputs when read in initialization mode, so the engines' propagation
    # makes row 0 consistent: psi(0) = phi0 - theta(0) and the sensor reads phi0, not 0.
    sets = ["wave.ramp_time=0", "wave.phase=0.5", "isolator.phi0=0.02", "sensor.noise_density=0",
            "sensor.resolution=0", "sensor.bias=0"]
    res = run_scenario("paper-T12-A15", stop_time=0.05, sets=sets, fmus=scenario_fmus, engine=engine_name)
    theta0 = math.radians(15) * math.sin(0.5)
    assert res["wave.theta"][0] == pytest.approx(theta0, rel=1e-12)
    assert res["isolator.phi"][0] == 0.02
    assert res["isolator.psi"][0] == pytest.approx(0.02 - theta0, rel=1e-12)
    assert res["sensor.phi_measured"][0] == pytest.approx(0.02, rel=1e-9)


def test_a_third_engine_is_one_registry_entry(scenario_fmus, monkeypatch):
    """The engine interface: a new engine registered by name runs through run_bound, and the
    algorithm check comes from the interface, not from if/else in run_bound."""
    from rockiso import engines
    from rockiso.engines.fmpy_master import FmpyEngine

    class ReversedJacobi(FmpyEngine):
        """The fmpy master with its components listed in reverse: Jacobi does not care."""
        name = "reversed"
        algorithms = ("jacobi",)

        def run(self, bound, algorithm="jacobi", progress=None):
            bound.components.reverse()
            try:
                out = super().run(bound, algorithm, progress)
            finally:
                bound.components.reverse()
            return out

    monkeypatch.setitem(engines.ENGINES, "reversed", ReversedJacobi())
    bound = prepare("paper-T3-A15", stop_time=1.0, fmus=scenario_fmus)
    ref = run_bound(bound, engine="fmpy")
    other = run_bound(bound, engine="reversed")
    assert other.engine == "reversed"
    for c in ref.columns:
        assert np.array_equal(ref[c], other[c]), c
    with pytest.raises(RockisoError, match="the reversed engine's fixed-step algorithm is Jacobi only: "
                                           "--gauss-seidel needs --engine fmpy"):
        run_bound(bound, engine="reversed", algorithm="gauss-seidel")
    with pytest.raises(RockisoError, match="unknown engine 'nope': choose fmpy or libcosim or reversed"):
        run_bound(bound, engine="nope")


@pytest.mark.parametrize("engine", sorted(ENGINES))  # every engine in the registry
def test_a_declared_conversion_runs_as_the_same_motion_in_radians(engine, tmp_path, degree_fmus, scenario_fmus):
    import math

    import numpy as np

    from rockiso.run import prepare, run_bound

    folder = copy_scenario("paper-T3-A3", tmp_path)
    declare_conversions(folder)
    # 1.5 "deg": the FMU's amplitude is still declared in rad, with |amplitude| <= pi/2
    edit_text(folder / "resources/wave.ssv", f'<ssv:Real value="{math.radians(3.0)!r}"/>', '<ssv:Real value="1.5"/>')
    deg = run_bound(prepare(folder, stop_time=3.0, fmus=degree_fmus), engine=engine)
    rad = run_bound(prepare("paper-T3-A3", stop_time=3.0, sets=[f"wave.amplitude={math.radians(1.5)!r}"],
                            fmus=scenario_fmus), engine=engine)
    assert np.max(np.abs(deg["wave.theta"] - np.degrees(rad["wave.theta"]))) < 1e-12  # deg in the results
    for name in ("isolator.phi", "isolator.psi", "sensor.phi_measured"):
        assert np.max(np.abs(deg[name] - rad[name])) <= 1e-12 * max(1.0, np.max(np.abs(rad[name]))), name
    assert np.max(np.abs(rad["isolator.phi"])) > 1e-4


@pytest.mark.parametrize("engine", sorted(ENGINES))  # every engine in the registry
@pytest.mark.parametrize("connected", [False, True])
def test_a_run_whose_output_becomes_nan_stops_naming_the_component_variable_and_time(
        engine, connected, tmp_path, scenario_fmus, probe_fmu):
    # An output that became NaN ran on (or was blamed on the FMU it was fed to:
    # wave.Tp=1e-300 was reported as the sensor's "cannot convert float NaN to integer")
    from rockiso.run import prepare, run_bound

    bound = prepare(with_probe(tmp_path, connected), stop_time=2.0,
                    fmus={**scenario_fmus, "RockisoTestProbe": probe_fmu})
    with pytest.raises(RockisoError) as exc:
        run_bound(bound, engine=engine)
    msg = str(exc.value)
    assert msg.startswith("component 'probe': output y became nan at t = 0.06 s; the run is stopped"), msg
    if connected and engine == "fmpy":  # the sensor refused the NaN it was fed: said after the cause
        assert "(then component 'sensor'" in msg and "phi = nan" in msg
    # (libcosim steps in chunks of 1 % of the run here: the NaN is found before the sensor's refusal)


@pytest.mark.parametrize("loop", ["compiled", "python"])
@pytest.mark.parametrize("restart", [False, True])
def test_a_session_steps_as_the_fmpy_engine_runs(scenario_fmus, restart, loop, monkeypatch):
    # rockiso.engines.session: the fmpy master held open and stepped by its caller (the frequency
    # response's sweeps) gives the very rows of FmpyEngine.run on the same grid, in the compiled
    # step loop and in Python; restarting the stateless harmonic wave halfway (fmi2Reset, set up at
    # that time) changes none of them, so the other FMUs carried their state through the restart
    from rockiso.engines import step_loop
    from rockiso.engines.common import time_grid
    from rockiso.engines.session import FmpySession

    monkeypatch.setenv("ROCKISO_STEP_LOOP", "python" if loop == "python" else "")
    if loop == "compiled" and step_loop.library() is None:
        pytest.skip(f"no compiled step loop here: {step_loop.why_not()}")

    bound = prepare("paper-T3-A3", stop_time=1.0, fmus=scenario_fmus)
    ref = run_bound(bound, engine="fmpy")
    scn = bound.scenario
    times = time_grid(float(scn.start_time), float(scn.step_size), scn.n_steps)
    with FmpySession(bound, chunk=37) as s:  # blocks of 37 rows: the chunking changes nothing
        assert s.columns == ref.columns
        row0 = s.initialize(times[0], float(scn.stop_time)).copy()
        if restart:
            first = s.advance(times[:51])
            s.restart("wave", {}, times[50])
            rows = np.vstack([first, s.advance(times[50:])])
        else:
            rows = s.advance(times)
        assert (s._compiled() is not None) == (loop == "compiled")
        s.completed = True
    got = np.vstack([row0, rows])
    assert got.shape == ref.matrix().shape and np.array_equal(got, ref.matrix())
    assert np.ptp(ref["isolator.phi"]) > 0


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_a_failed_step_in_a_session_names_the_component_and_time(scenario_fmus, loop, monkeypatch):
    # as test_step_failure_names_the_component_and_time for a run: the isolator's fixed-step RK4
    # diverges with a far too stiff torsional damper and discards the step
    from rockiso.engines.common import time_grid
    from rockiso.engines.session import FmpySession

    monkeypatch.setenv("ROCKISO_STEP_LOOP", "python" if loop == "python" else "")
    bound = prepare("paper-T3-A15", stop_time=5.0, sets=["isolator.c_t=1e4", "isolator.integrator=2",
                                                         "isolator.max_substep=0.01"], fmus=scenario_fmus)
    scn = bound.scenario
    with FmpySession(bound) as s:
        s.initialize(float(scn.start_time), float(scn.stop_time))
        with pytest.raises(RockisoError) as exc:
            s.advance(time_grid(float(scn.start_time), float(scn.step_size), scn.n_steps))
    msg = str(exc.value)
    assert "component 'isolator'" in msg and "fmi2DoStep from t = " in msg, msg


def test_a_parameter_the_fmu_refuses_is_named_though_the_parameters_are_set_in_one_call(scenario_fmus):
    # The parameters go in one fmi2SetReal per type; when the FMU refuses that call, they
    # are set again one by one, so the message names the one refused (here past the binding's
    # range check, as a value a scenario's FMU could refuse for its own reasons)
    from dataclasses import replace

    bound = prepare("paper-T3-A15", stop_time=SHORT, fmus=scenario_fmus)
    iso = next(bc for bc in bound.components if bc.name == "isolator").component
    iso.parameters["k"] = replace(iso.parameters["k"], value=-5.0, origin="test")
    with pytest.raises(RockisoError, match=r"component 'isolator'.*setting parameter k = -5\.0 \(test\) failed"):
        run_bound(bound)
    ok = prepare("paper-T3-A15", stop_time=SHORT, fmus=scenario_fmus)  # the kept instances still run
    assert np.isfinite(run_bound(ok).matrix()).all()
