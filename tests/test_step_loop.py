"""The fmpy engine's step loop in C (rockiso.engines.step_loop) against the same loop in Python:
the same FMI calls in the same order, so the same results bit for bit, the same errors, the same
Ctrl-C and progress behaviour; without a compiler, the Python loop and a reason."""
from __future__ import annotations

import numpy as np
import pytest

from cosim_helpers import scenario_fmus  # noqa: F401
from rockiso.engines import step_loop
from rockiso.errors import RockisoError
from rockiso.run import prepare, run_bound


def _run(bound, monkeypatch, loop: str, **kw):
    monkeypatch.setenv("ROCKISO_STEP_LOOP", loop)
    return run_bound(bound, **kw)


@pytest.mark.parametrize("name, stop, step", [("sea-state-5", 30.0, None), ("paper-T3-A15", 20.0, 0.05),
                                              ("chirp", 10.0, None)])
def test_compiled_loop_gives_the_python_loops_results_bit_for_bit(scenario_fmus, monkeypatch, name, stop,
                                                                   step):
    from rockiso.engines import fmpy_master

    bound = prepare(name, stop_time=stop, step=step, fmus=scenario_fmus)
    python = _run(bound, monkeypatch, "python")
    assert step_loop.why_not() == "ROCKISO_STEP_LOOP=python"
    calls = []
    compiled_loop = fmpy_master._run_jacobi_compiled
    monkeypatch.setattr(fmpy_master, "_run_jacobi_compiled", lambda *a: calls.append(1) or compiled_loop(*a))
    compiled = _run(bound, monkeypatch, "")
    assert calls == [1]  # the run went through the C loop
    assert step_loop.why_not() is None, step_loop.why_not()  # this machine has a C compiler
    assert step_loop.library() is not None
    # more steps than one slice and than one chunk of the row buffer: the seams are exercised
    assert bound.scenario.n_steps > step_loop.SLICE_STEPS
    np.testing.assert_array_equal(compiled.matrix(), python.matrix())


def test_a_failed_step_gives_the_same_error_from_both_loops(scenario_fmus, monkeypatch):
    # the fixed-step RK4 with a far too stiff damper diverges and the isolator discards the step
    bound = prepare("paper-T3-A15", stop_time=5.0, sets=["isolator.c_t=1e4", "isolator.integrator=2",
                                                         "isolator.max_substep=0.01"], fmus=scenario_fmus)
    messages = []
    for loop in ("python", ""):
        with pytest.raises(RockisoError) as exc:
            _run(bound, monkeypatch, loop)
        messages.append(str(exc.value))
    assert "component 'isolator'" in messages[1] and "fmi2DoStep from t = " in messages[1]
    assert messages[0] == messages[1], messages


def test_progress_reaches_the_last_step_and_ctrl_c_stops_between_slices(scenario_fmus, monkeypatch):
    from rockiso.engines import fmpy_master

    bound = prepare("sea-state-5", stop_time=12.0, fmus=scenario_fmus)  # 1200 steps of 10 ms
    seen: list[int] = []
    _run(bound, monkeypatch, "", progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == bound.scenario.n_steps

    # the deferred Ctrl-C flag, raised by the progress callback as a signal handler would
    flag = {}

    class Interrupt(fmpy_master.DeferredInterrupt):
        def start(self):
            super().start()
            flag["flag"] = self.flag
            return self

    monkeypatch.setattr(fmpy_master, "DeferredInterrupt", Interrupt)
    calls: list[int] = []

    def progress(n):
        calls.append(n)
        flag["flag"][0] = True

    with pytest.raises(KeyboardInterrupt):
        _run(bound, monkeypatch, "", progress=progress)
    assert calls == [step_loop.SLICE_STEPS]  # stopped after the slice that followed the flag
    monkeypatch.undo()
    again = run_bound(bound)  # the instances released by the interrupted run still work
    assert again.matrix().shape[0] == bound.scenario.n_steps + 1


def test_without_a_compiler_runs_take_the_python_loop_and_say_why(scenario_fmus, monkeypatch, tmp_path):
    bound = prepare("sea-state-5", stop_time=3.0, fmus=scenario_fmus)
    reference = _run(bound, monkeypatch, "python")
    monkeypatch.setenv("ROCKISO_STEP_LOOP", "")
    monkeypatch.setenv("ROCKISO_CACHE", str(tmp_path / "cache"))  # nothing compiled there yet
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setattr(step_loop, "_state", {})
    assert step_loop.library() is None
    assert "no C compiler" in step_loop.why_not() or "no-such-compiler" in step_loop.why_not()
    np.testing.assert_array_equal(run_bound(bound).matrix(), reference.matrix())
    assert not (tmp_path / "cache" / "step-loop").exists() or \
        not any((tmp_path / "cache" / "step-loop").iterdir())  # no half-written library left
