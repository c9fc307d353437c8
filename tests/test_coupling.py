"""Coupling-error estimates (rockiso.engines.coupling): known answers first (an input its
extrapolation reproduces exactly gives zero; a sine gives the closed-form error of the polynomial
used), then real runs: both engines report the same figures, and the c_t = 10 sea state at a long
step is flagged with a step that, taken, brings phi within 1e-3 rad of a 10 ms reference."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rockiso.engines import ENGINES
from rockiso.engines.coupling import (CouplingMonitor, CouplingSpec, MonitoredSink, nice_step_below,
                                      suggested_step)
from rockiso.engines.common import ArraySink, CHUNK_ROWS
from rockiso.results import coupling_warning, format_summary
from rockiso.run import prepare, run_bound

KINDS_WITH_RATES = ("taylor2", "hermite5")


def rows_of(t, y, yd, ydd):
    return np.column_stack([t, y, yd, ydd])


def report(kind, rows, derivative=0, chunk=CHUNK_ROWS, others=()):
    cols = (1, 2, 3) if kind in KINDS_WITH_RATES else (1,)
    mon = CouplingMonitor([CouplingSpec("src.y -> dst.u", "src.y", kind, cols, derivative)] +
                          [CouplingSpec(f"src.y -> {o}.u", "src.y", o, (1,)) for o in others])
    for i in range(0, len(rows), chunk):
        mon.add(rows[i:i + chunk])
    return mon.report()["connections"]["src.y -> dst.u"]


@pytest.mark.parametrize("kind", ["taylor2", "hermite5", "newton5"])
def test_a_linear_input_extrapolated_exactly_gives_zero(kind):
    t = np.arange(0, 2001) * 0.01
    rows = rows_of(t, 0.3 - 0.7 * t, np.full_like(t, -0.7), np.zeros_like(t))
    r = report(kind, rows)
    assert r["max"] <= 1e-13 and r["rms"] <= 1e-13
    assert not r["flagged"]


def test_a_held_input_is_exact_for_a_constant_only():
    t = np.arange(0, 101) * 0.1
    assert report("hold", rows_of(t, np.full_like(t, 2.0), 0 * t, 0 * t))["max"] == 0.0
    r = report("hold", rows_of(t, 0.5 * t, 0 * t, 0 * t))
    assert r["max"] == pytest.approx(0.05, rel=1e-12)


def hermite5_factor(theta: float) -> complex:
    """e^{i theta} minus the quintic Hermite interpolant of e^{ix} (value, first and second derivative
    at x = -theta and 0) evaluated at theta: solved as a 6x6 linear system, not the closed-form
    coefficients the monitor uses."""
    rows, rhs = [], []
    for x in (-theta, 0.0):
        f = np.exp(1j * x)
        rows += [[x ** j for j in range(6)],
                 [j * x ** (j - 1) if j >= 1 else 0.0 for j in range(6)],
                 [j * (j - 1) * x ** (j - 2) if j >= 2 else 0.0 for j in range(6)]]
        rhs += [f, 1j * f, -f]
    c = np.linalg.solve(np.array(rows, dtype=complex), np.array(rhs))
    return np.exp(1j * theta) - sum(c[j] * theta ** j for j in range(6))


#: kind -> e^{i theta} - (its extrapolation of e^{ix} from samples at spacing theta, to theta):
#: the error of a sine A sin(w t) sampled at H is A |K(w H)| at its largest, A |K| / sqrt(2) rms.
CLOSED_FORM = {
    "hold": lambda q: abs(2 * math.sin(q / 2)),
    "taylor2": lambda q: abs(np.exp(1j * q) - (1 + 1j * q - q * q / 2)),
    "newton5": lambda q: (2 * math.sin(q / 2)) ** 6,  # e^{iq} (1 - e^{-iq})^6: a 6th difference
    "hermite5": lambda q: abs(hermite5_factor(q)),
}


@pytest.mark.parametrize("kind", sorted(CLOSED_FORM))
@pytest.mark.parametrize("H", [0.05, 0.2, 0.5])
def test_a_sine_gives_the_closed_form_error_of_the_polynomial(kind, H):
    A, w = 0.2, 2 * math.pi / 7.3  # incommensurate with H: the phases fill the circle
    t = np.arange(0, round(2000 / H) + 1) * H
    rows = rows_of(t, A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t))
    r = report(kind, rows)
    K = CLOSED_FORM[kind](w * H)
    assert r["max"] == pytest.approx(A * K, rel=1e-3)
    assert r["rms"] == pytest.approx(A * K / math.sqrt(2), rel=2e-3)
    assert r["signal_rms"] == pytest.approx(A / math.sqrt(2), rel=1e-3)


def test_hermite5_factor_is_the_remainder_formula_for_small_steps():
    # f - p = f^(6)(xi)/6! (x + H)^3 x^3, at x = H: 8 H^6 / 720 for |f^(6)| = 1
    for q in (1e-2, 3e-2):
        assert abs(hermite5_factor(q)) == pytest.approx(8 * q ** 6 / 720, rel=2 * q)


def test_the_chunking_does_not_change_the_figures():
    t = np.arange(0, 3001) * 0.1
    rows = rows_of(t, np.sin(t), np.cos(t), -np.sin(t))
    for kind in CLOSED_FORM:
        whole = report(kind, rows, chunk=len(rows))
        numbers = {k: v for k, v in whole.items() if isinstance(v, float)}
        for chunk in (1, 2, 7, 500):
            # with connections that keep more history (newton5: 6 rows) beside it
            part = report(kind, rows, chunk=chunk, others=("newton5", "hold"))
            assert {k: part[k] for k in numbers} == pytest.approx(numbers, rel=1e-12)
            assert part["flagged"] == whole["flagged"]


def test_the_rate_connections_use_the_derivatives_of_the_polynomial():
    # a cubic y = t^3: the Taylor quadratic's rate y' + y'' s misses 3 s^2, its value misses s^3
    t = np.arange(0, 11) * 0.5
    rows = rows_of(t, t ** 3, 3 * t ** 2, 6 * t)
    assert report("taylor2", rows, 0)["max"] == pytest.approx(0.125, rel=1e-12)
    assert report("taylor2", rows, 1)["max"] == pytest.approx(0.75, rel=1e-12)
    assert report("taylor2", rows, 2)["max"] == pytest.approx(3.0, rel=1e-12)
    # the quintic Hermite reproduces a cubic exactly
    for d in (0, 1, 2):
        assert report("hermite5", rows, d)["max"] <= 1e-9


def test_threshold_flag_and_suggested_step():
    H, A, w = 0.5, 1.0, 2 * math.pi / 5
    t = np.arange(0, 2001) * H
    rows = rows_of(t, A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t))
    r = report("taylor2", rows)
    assert r["flagged"] and r["relative"] > 1e-3
    # taken, the suggested step brings the error below the threshold (e ~ H^3)
    h2 = r["suggested_step"]
    t2 = np.arange(0, round(1000 / h2) + 1) * h2
    rows2 = rows_of(t2, A * np.sin(w * t2), A * w * np.cos(w * t2), -A * w * w * np.sin(w * t2))
    r2 = report("taylor2", rows2)
    assert not r2["flagged"] and r2["relative"] < 1e-3
    assert suggested_step(1.0, 2e-3, 1e-3, 1) == 0.25  # 0.8 x 1e-3 / 2e-3 = 0.4 -> 0.25
    assert [nice_step_below(x) for x in (0.0123, 0.3, 0.26, 1.0, 7.0)] == [0.01, 0.25, 0.25, 1.0, 5.0]


def test_monitored_sink_decimates_and_sees_every_row():
    t = np.arange(0, 101) * 0.1
    rows = rows_of(t, t, 0 * t + 1, 0 * t)
    kept = ArraySink()
    sink = MonitoredSink(kept, lambda cols: [CouplingSpec("a -> b", "a", "hold", (1,))], every=10)
    sink.begin(["time", "a", "ad", "add"], len(rows))
    for i in range(0, len(rows), 7):
        sink.write(rows[i:i + 7])
    sink.end()
    np.testing.assert_array_equal(kept.data, rows[::10])
    assert sink.report()["connections"]["a -> b"]["max"] == pytest.approx(0.1)


# ---------------------------------------------------------------------------------- real runs

def test_both_engines_report_the_same_coupling_figures():
    if ENGINES["libcosim"].available():
        pytest.skip(ENGINES["libcosim"].available())
    bound = prepare("sea-state-5", stop_time=60.0, step=0.25)
    a = run_bound(bound, engine="fmpy").summary()["coupling"]
    b = run_bound(bound, engine="libcosim").summary()["coupling"]
    assert a["connections"].keys() == b["connections"].keys() and len(a["connections"]) == 6
    for name, ea in a["connections"].items():
        eb = b["connections"][name]
        for key in ("max", "rms", "signal_rms", "relative"):
            assert eb[key] == pytest.approx(ea[key], rel=1e-6, abs=1e-15), (name, key)
        assert ea["t_max"] == eb["t_max"] and ea["flagged"] == eb["flagged"]
    assert a["suggested_step"] == b["suggested_step"]


def test_gauss_seidel_makes_no_estimate():
    bound = prepare("paper-T3-A3", stop_time=3.0, step=0.05)
    assert run_bound(bound, algorithm="gauss-seidel").summary()["coupling"] is None


@pytest.mark.slow
def test_the_stiff_damper_case_is_flagged_and_its_suggested_step_is_accurate():
    """A silent coupling error: sea state 5 with c_t = 10 at H = 1 s. The run says so, and
    at the step it suggests phi is within 1e-3 rad of a 10 ms reference."""
    sets = ["isolator.c_t=10"]
    ref = run_bound(prepare("sea-state-5", stop_time=300.0, step=0.01, sets=sets))
    coarse = run_bound(prepare("sea-state-5", stop_time=300.0, step=1.0, sets=sets))
    s = coarse.summary()
    theta = s["coupling"]["connections"]["wave.theta -> isolator.theta"]
    assert theta["flagged"] and s["coupling"]["suggested_step"] is not None
    line = coupling_warning(s)
    assert line.startswith("warning: coupling error of ") and "--step" in line and "\n" not in line
    assert line in format_summary(s)
    t_ref, phi_ref = ref.time, ref["isolator.phi"]
    # the coarse run was wrong: its phi is far from the reference at its own points
    err_coarse = np.max(np.abs(np.interp(coarse.time, t_ref, phi_ref) - coarse["isolator.phi"]))
    h = s["coupling"]["suggested_step"]
    taken = run_bound(prepare("sea-state-5", stop_time=300.0, step=h, sets=sets))
    err = np.max(np.abs(np.interp(taken.time, t_ref, phi_ref) - taken["isolator.phi"]))
    assert err <= 1e-3 < err_coarse, (h, err, err_coarse)
    assert taken.summary()["coupling"]["connections"]["wave.theta -> isolator.theta"]["flagged"] is False
