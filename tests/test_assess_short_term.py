"""assess's short-term statistics of deck and payload against larger truths: the deck's against the
pure sea model over 3 h x 4 seeds (Rice's period and the synthesis' own variance), the streamed
figures of one assessment against the same seeds' full results (rockiso run's rows, counted by
numpy), and the payload rigidly mounted against the deck it then moves with."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from rockiso.analysis.assess import Ensemble, assess, layout
from rockiso.analysis.short_term_figures import SIGNALS, ShortTermFigures, csv_columns, signal_columns, stats_of_row
from rockiso.models.sea_wave import make_excitation
from rockiso.models.short_term import ShortTerm, count_upcrossings, pooled
from rockiso.run import prepare, run_bound
from rockiso.sweep import BatchOptions

DURATION = 300.0  # s
STEP = 0.05
DEG = 180 / math.pi


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


@pytest.fixture(scope="module")
def assessed(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("assess_st") / "a"
    return assess(prepare("sea-state-5", fmu_dir=fmu_dir), ensemble=Ensemble(DURATION, 2, STEP),
                  options=BatchOptions(workers=2, out=out)), out


def test_the_deck_of_the_sea_model_against_rice_over_3_hours():
    # the deck roll of sea-state-5 (JONSWAP 3.25 m, 9.7 s through an 8 s roll filter), pure model:
    # the counted period and rms of 4 seeds x 3 h against the synthesis' own moments
    dt = 0.25  # 32 samples a cycle
    t = np.arange(0, 10800 + dt / 2, dt)
    stats = []
    m0 = m2 = m4 = 0.0
    for seed in range(4):
        sea = make_excitation(3, Hs=3.25, Tp=9.7, roll_period=8.0, roll_damping=0.1, ramp_time=0.0, seed=seed)
        theta, _, theta_ddot = sea(t)
        acc = ShortTerm()
        acc.update(t, theta)
        stats.append(acc.result(10800.0))
        a2 = sea.amplitude ** 2 / 2
        m0 += a2.sum() / 4
        m2 += (a2 * sea.omega ** 2).sum() / 4
        m4 += (a2 * sea.omega ** 4).sum() / 4
    p = pooled(stats)
    assert p.rms == pytest.approx(math.sqrt(m0), rel=0.02)
    # about 5,400 cycles: within 2.5 % of Rice's 2 pi sqrt(m0/m2)
    assert p.tz == pytest.approx(2 * math.pi * math.sqrt(m0 / m2), rel=0.025)
    assert p.mpm == pytest.approx(math.sqrt(m0) * math.sqrt(2 * math.log(10800 * math.sqrt(m2 / m0) / (2 * math.pi))),
                                  rel=0.03)


def _reference(fmu_dir, seed: int) -> dict:
    """One seed's run in memory (as assess runs it: same duration, step, seed), the short-term figures
    counted by numpy on its second half."""
    bound = prepare("sea-state-5", stop_time=DURATION, step=STEP, sets=[f"wave.seed={seed}"], fmu_dir=fmu_dir)
    res = run_bound(bound)
    t = res.time
    st = t >= 0.5 * DURATION - 1e-9
    cols = {"theta": "wave.theta", "phi": "isolator.phi", "psi": "isolator.psi", "phi_ddot": "isolator.phi_ddot",
            "theta_ddot": "wave.theta_ddot"}
    out = {}
    for s, c in cols.items():
        x = res[c][st]
        out[s] = {"rms": math.sqrt(np.mean(x ** 2)), "up": count_upcrossings(x), "max": np.abs(x).max(),
                  "window": t[st][-1] - t[st][0]}
    return out


def test_streamed_figures_equal_the_runs_counted_by_numpy(assessed, fmu_dir):
    a, _ = assessed
    assert not a.failed
    for seed, row in zip(a.seeds, a.rows):
        ref = _reference(fmu_dir, seed)
        st = stats_of_row(row, DURATION)
        for s in SIGNALS:
            assert st[s].rms == pytest.approx(ref[s]["rms"], rel=1e-9), s
            assert st[s].upcrossings == ref[s]["up"], s
            assert st[s].max_abs == pytest.approx(ref[s]["max"], rel=1e-12), s
            assert st[s].window == pytest.approx(ref[s]["window"], rel=1e-12)
            assert st[s].tz == pytest.approx(ref[s]["window"] / ref[s]["up"])
            assert st[s].mpm == pytest.approx(st[s].sigma * math.sqrt(2 * math.log(DURATION / st[s].tz)))


def test_json_has_theta_and_phi_ddot_and_the_rigid_payload(assessed):
    a, out = assessed
    s = json.loads((out / "assess.json").read_text())["short_term"]
    assert s["seeds"] == 2 and s["duration_s"] == DURATION
    theta = s["signals"]["theta"]["pooled"]
    for k in ("rms", "significant", "mpm", "tz_s"):
        assert math.isfinite(theta[k]) and theta[k] > 0
    assert theta["significant"] == pytest.approx(2 * theta["sigma"])
    # the deck of sea-state-5: about 8 deg rms, a zero-up-crossing period near its 8 s roll period
    assert 5 < theta["rms"] < 11 and 6 < theta["tz_s"] < 10
    assert s["phi_ddot_mpm"] == s["signals"]["phi_ddot"]["pooled"]["mpm"] > 0
    # rigidly mounted, the payload is the deck: phi = theta, phi_ddot = theta_ddot
    assert s["rigid"]["phi"] == theta
    assert s["rigid"]["phi_ddot"] == s["signals"]["theta_ddot"]["pooled"]
    assert s["rigid_phi_mpm_deg"] == theta["mpm"]
    # the isolator attenuates: phi's and phi_ddot's maxima well below the rigid payload's
    r = s["isolated_over_rigid"]
    assert r["phi_mpm"] == pytest.approx(s["phi_mpm_deg"] / theta["mpm"])
    assert 0.2 < r["phi_mpm"] < 0.6 and 0.2 < r["phi_ddot_mpm"] < 0.7
    # the rms ratio is rockiso's reduction over the same window
    assert 1 - r["phi_rms"] == pytest.approx(np.median([row["isolator.phi:reduction"] for row in a.rows]), abs=0.02)


def test_markdown_and_csv_carry_them(assessed):
    a, out = assessed
    md = (out / "assess.md").read_text()
    assert "| deck theta |" in md and "payload phi_ddot (rigid = theta_ddot)" in md
    assert "most probable maximum x" in md
    with (out / "assess.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    for c in csv_columns():
        assert c in rows[0]
    st = stats_of_row(a.rows[0], DURATION)
    assert float(rows[0]["theta_mpm_deg"]) == pytest.approx(st["theta"].mpm * DEG)
    assert float(rows[0]["phi_ddot_mpm_rad_s2"]) == pytest.approx(st["phi_ddot"].mpm)


def test_accelerations_the_run_lacks_are_second_differences(fmu_dir):
    # a payload's acceleration from phi's second difference agrees with the isolator's phi_ddot output
    bound = prepare("sea-state-5", stop_time=120.0, step=STEP, fmu_dir=fmu_dir)
    lay = layout(bound)
    columns, derive = signal_columns(bound, lay)
    assert columns["theta_ddot"] == "wave.theta_ddot" and columns["phi_ddot"] == "isolator.phi_ddot"
    res = run_bound(bound)
    both = {}
    for name, cols in (("output", columns), ("derived", {**columns, "phi_ddot": None, "theta_ddot": None})):
        f = ShortTermFigures(0.0, 120.0, cols, derive)
        f.begin(res.columns)
        data = res.matrix()
        for i in range(0, len(data), 333):
            f.write(data[i:i + 333])
        both[name] = stats_of_row(f.figures(), 120.0)
    for s in ("phi_ddot", "theta_ddot"):
        assert both["derived"][s].rms == pytest.approx(both["output"][s].rms, rel=0.01), s
        assert both["derived"][s].upcrossings == pytest.approx(both["output"][s].upcrossings, abs=1), s
