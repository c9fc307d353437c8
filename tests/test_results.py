"""What a run means (rockiso.results): the summary figures of every output (rms, peak, steady
amplitude, the reduction against the reference angle), accumulated chunk by chunk as they would be
at once, the result files (results.csv round-tripping every double, summary.json, plot.png) and the
plot (an envelope and a Welch spectrum for a long run, the exact figure for a short one)."""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim_helpers import scenario_fmus  # noqa: F401
from rockiso.results import MAX_PLOT_POINTS, SPECTRUM_SEGMENT, Results, RunInfo, write_outputs
from rockiso.run import RunOptions, run_scenario


def test_summary_of_a_harmonic_run(scenario_fmus):
    res = run_scenario("paper-T12-A15", fmus=scenario_fmus)
    s = res.summary()
    theta = s["outputs"]["wave.theta"]
    assert s["reference"] == "wave.theta"
    assert theta["unit"] == "rad"
    assert theta["steady_amplitude"] == pytest.approx(math.radians(15.0), rel=1e-5)
    assert theta["peak"] == pytest.approx(math.radians(15.0), rel=1e-5)
    assert theta["rms"] < theta["steady_rms"]  # the ramp
    phi = s["outputs"]["isolator.phi"]
    assert phi["reduction"] == pytest.approx(1 - phi["steady_amplitude"] / theta["steady_amplitude"])
    ss = res.steady_mask()
    assert phi["steady_amplitude"] == pytest.approx(0.5 * np.ptp(res["isolator.phi"][ss]))
    assert "reduction" in s["outputs"]["sensor.phi_measured"]
    assert "reduction" not in s["outputs"]["isolator.psi"]


def test_result_files_and_atomic_writes(scenario_fmus, tmp_path, monkeypatch):
    res = run_scenario("paper-T3-A3", stop_time=6.0, fmus=scenario_fmus)
    paths = write_outputs(res, tmp_path)
    back = read_csv(paths["results.csv"])
    assert list(back.dtype.names) == res.columns
    for c in res.columns:
        assert np.array_equal(back[c], res[c]), c  # %.17g round-trips exactly
    assert json.loads(paths["summary.json"].read_text())["outputs"].keys() == set(res.columns[1:])
    assert paths["plot.png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    mask = os.umask(0)
    os.umask(mask)
    for p in paths.values():  # the mode open() would give, not mkstemp's private 0600
        assert p.stat().st_mode & 0o777 == 0o666 & ~mask, p
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def broken_plot(self):
        raise OSError("disk full")

    monkeypatch.setattr(Results, "plot_png", broken_plot)
    other = run_scenario("paper-T3-A3", stop_time=3.0, fmus=scenario_fmus)
    with pytest.raises(OSError):
        write_outputs(other, tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # untouched, no .part files
    fresh = tmp_path / "fresh"
    with pytest.raises(OSError):
        write_outputs(other, fresh)
    assert not fresh.exists()  # the files are made before the folder: a failure leaves nothing


def test_results_plot_returns_a_figure_and_draws_into_a_given_axes(scenario_fmus):
    from matplotlib.figure import Figure

    res = run_scenario("paper-T3-A3", stop_time=2.0, fmus=scenario_fmus)
    fig = res.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    host = Figure()
    ax = host.subplots()
    assert res.plot(ax=ax) is host
    assert [line.get_label() for line in ax.lines] == ["wave.theta", "isolator.phi", "sensor.phi_measured"]
    # angles are drawn in degrees: the base amplitude is the scenario's 3 deg (after the ramp)
    assert max(abs(y) for y in ax.lines[0].get_ydata()) <= 3.0 + 1e-9
    assert res.plot_png().startswith(b"\x89PNG")


def _fake(n, dt=0.01, amp=0.1, f0=0.125):
    t = np.arange(n) * dt
    x = amp * np.sin(2 * np.pi * f0 * t)
    y = 1e3 * np.cos(2 * np.pi * 0.5 * t) + 7.0
    return Results.from_columns(["time", "wave.theta", "isolator.phi"], np.column_stack([t, x, y]),
                                units={"wave.theta": "rad", "isolator.phi": "rad"}, reference="wave.theta")


@pytest.mark.parametrize("n", [5, 2_000, MAX_PLOT_POINTS + 1, 2 * SPECTRUM_SEGMENT + 123, 300_001])
def test_the_accumulated_summary_equals_the_figures_computed_at_once(n):
    res = _fake(n)
    s = res.summary()["outputs"]
    m = res.matrix()
    ss = m[:, 0] >= m[0, 0] + 0.5 * (m[-1, 0] - m[0, 0])
    for j, name in enumerate(res.columns[1:], start=1):
        x = m[:, j]
        assert s[name]["rms"] == pytest.approx(math.sqrt(np.mean(x * x)), rel=1e-12)
        assert s[name]["peak"] == np.max(np.abs(x))
        assert s[name]["steady_amplitude"] == 0.5 * (x[ss].max() - x[ss].min())
        assert s[name]["steady_rms"] == pytest.approx(math.sqrt(np.mean(x[ss] ** 2)), rel=1e-12)


def test_the_rms_cannot_overflow_for_finite_values():
    # --set isolator.k=1e308 ran to phi = 4e303 rad and the rms (x * x) wrote Infinity
    t = np.arange(100) * 0.1
    res = Results.from_columns(["time", "isolator.phi"], np.column_stack([t, np.full(100, 4e303)]))
    s = res.summary()
    assert s["outputs"]["isolator.phi"]["rms"] == pytest.approx(4e303, rel=1e-12)
    assert b"Infinity" not in res.summary_json() and b"NaN" not in res.summary_json()


def test_a_long_run_is_plotted_as_its_envelope_and_a_welch_spectrum():
    n = 300_001  # beyond MAX_PLOT_POINTS rows and two SPECTRUM_SEGMENTs of steady state
    res = _fake(n)
    data = res.plot_data()
    assert data.envelope and len(data.t) <= MAX_PLOT_POINTS
    x = res["wave.theta"]
    # the envelope covers what a line through every row would: its min/max are the run's
    assert data.series["wave.theta"].max() == x.max() and data.series["wave.theta"].min() == x.min()
    assert data.segments == (n - n // 2) // SPECTRUM_SEGMENT and data.segments >= 2
    f, a = data.f, data.spectra["wave.theta"]
    k = int(np.argmax(a))
    assert f[k] == pytest.approx(0.125, abs=1.0 / (SPECTRUM_SEGMENT * 0.01))
    assert a[k] == pytest.approx(0.1, rel=0.2)  # Hann amplitude of a 0.1 rad sine, between two bins
    fig = res.plot()
    assert "min/max envelope" in fig.axes[0].get_title() and "Welch average of" in fig.axes[1].get_title()


def test_a_short_run_keeps_its_exact_figure():
    res = _fake(2_001)
    data = res.plot_data()
    assert not data.envelope and data.segments == 1
    assert np.array_equal(data.t, res.time) and np.array_equal(data.series["wave.theta"], res["wave.theta"])
    ss = res.steady_mask()
    x = res["wave.theta"][ss]
    w = np.hanning(len(x))
    ref = 2.0 * np.abs(np.fft.rfft((x - x.mean()) * w)) / w.sum()
    np.testing.assert_allclose(data.spectra["wave.theta"], ref[1:], rtol=1e-12, atol=1e-14 * ref.max())


# what XML's attributes carry and a CSV header must escape: a quote, a comma, markup, a dollar
ODD_NAME = "w\"a,v&<>'$e"


def _scenario_with_component_named(tmp_path, name):
    from xml.sax.saxutils import quoteattr

    from cosim_helpers import copy_scenario
    from rockiso.scenario import SSD_NAME

    folder = copy_scenario("paper-T3-A3", tmp_path)
    ssd = folder / SSD_NAME
    text = ssd.read_text()
    for attribute in ("name", "startElement", "endElement"):
        text = text.replace(f'{attribute}="wave"', f"{attribute}={quoteattr(name)}")
    ssd.write_text(text)
    return folder


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])
def test_results_csv_header_is_csv_for_any_component_name(engine, scenario_fmus, tmp_path):
    """The header was written by hand, each name in quotes: a quote in a component's name ended its
    field early, so csv readers (and fmpy's read_csv) split or mis-named the columns."""
    import csv

    from rockiso.run import run_to_folder, prepare

    bound = prepare(_scenario_with_component_named(tmp_path, ODD_NAME), stop_time=0.1, fmus=scenario_fmus)
    out = tmp_path / "out"
    run_to_folder(bound, out, engine=engine)
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[0] == "time" and f"{ODD_NAME}.theta" in header, header
    assert len({len(r) for r in rows}) == 1  # every row as wide as the header
    assert np.allclose(np.array(rows[1:], dtype=float)[:, 0], np.linspace(0.0, 0.1, 11), atol=1e-12)
    summary = json.loads((out / "summary.json").read_text())
    assert set(header[1:]) == set(summary["outputs"])


def test_run_options_as_keywords_or_as_one_object(scenario_fmus, tmp_path):
    """run_scenario's less common choices are RunOptions' fields, given as keywords (as before) or as
    one object; keywords given beside an object replace its fields; a misspelt one is refused before
    anything runs, naming it and the valid ones."""
    kw = dict(stop_time=0.5, sets=["isolator.k=250"])
    plain = run_scenario("paper-T3-A3", algorithm="gauss-seidel", output_interval=0.1, fmus=scenario_fmus, **kw)
    opts = RunOptions(algorithm="gauss-seidel", output_interval=0.1, fmus=scenario_fmus)
    boxed = run_scenario("paper-T3-A3", options=opts, **kw)
    assert plain.algorithm == boxed.algorithm == "gauss-seidel" and plain.output_interval == 0.1
    np.testing.assert_array_equal(plain.matrix(), boxed.matrix())
    jacobi = run_scenario("paper-T3-A3", options=opts, algorithm="jacobi", **kw)
    assert jacobi.algorithm == "jacobi" and opts.algorithm == "gauss-seidel"  # the object is not changed
    with pytest.raises(TypeError, match=r"'tolerence' \(valid: .*\btolerance\b"):
        run_scenario("no-such-scenario", tolerence=1e-5)


def test_a_streamed_run_in_memory_keeps_what_produced_it(scenario_fmus, tmp_path):
    streamed = run_scenario("paper-T3-A3", stop_time=0.5, out=tmp_path / "out", fmus=scenario_fmus)
    info = streamed.run_info()
    assert isinstance(info, RunInfo) and info.provenance and info.scenario == "paper-T3-A3"
    memory = streamed.in_memory()
    assert memory.run_info() == info and memory.units is not streamed.units
    np.testing.assert_array_equal(memory.matrix(), streamed.in_memory().matrix())
