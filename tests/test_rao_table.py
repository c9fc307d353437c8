"""SeaWave's roll RAO table (rockiso.models.rao_table): the roll filter sampled as a table reproduces
the filter's roll within the interpolation error the components predict; the interpolation's choice
(amplitude and unwrapped phase, not real and imaginary parts) measured; hostile tables refused in one
line before anything runs; the FMU carries the scenario's table in its resources; the reference
barge's table against its hydrostatics and against a fresh Capytaine computation."""
from __future__ import annotations

import importlib.util
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from rockiso.models.rao_table import (MAX_TABLE_BYTES, RaoTable, RaoTableError, format_rao_csv,
                                      load_rao, read_rao_csv, resolve_table_path)
from rockiso.models.sea_wave import IrregularSea, SeaWaveParameters, roll_rao
from rockiso.models.validation import ParameterError
from rockiso.scenario import scenarios_dir

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401

BARGE_CSV = scenarios_dir() / "sea-state-5-barge" / "resources" / "roll_rao.csv"


def _filter_table(dw: float, headings=(90.0,), zeta: float = 0.1, period: float = 8.0) -> RaoTable:
    w = np.round(np.arange(0.1, 3.5 + dw / 2, dw), 9)
    return RaoTable.from_complex(w, headings, np.tile(roll_rao(w, period, zeta), (len(headings), 1)))


def _predicted_error(sea: IrregularSea, exact: np.ndarray, interpolated: np.ndarray) -> float:
    """The relative rms error of the roll that the components' RAO errors give: with the same
    frequencies and random phases, theta_table - theta_filter = sum_i |dH_i| sqrt(2 S_i dw) cos(...),
    whose mean square is sum |dH_i|^2 S_i dw (against sum |H_i|^2 S_i dw)."""
    s = (sea.amplitude / np.abs(exact)) ** 2  # 2 S_i dw
    return math.sqrt(np.sum(np.abs(interpolated - exact) ** 2 * s) / np.sum(np.abs(exact) ** 2 * s))


@pytest.mark.parametrize("dw, bound", [(0.02, 0.005), (0.05, 0.025)])
def test_the_filter_sampled_as_a_table_reproduces_the_filter_roll(dw, bound):
    table = _filter_table(dw)
    filt = IrregularSea()  # sea state 5 defaults, roll filter 8 s, 0.1
    tab = IrregularSea(roll_model=2, rao=table, heading=90.0)
    assert np.array_equal(filt.omega, tab.omega)  # same components, only the RAO differs
    exact = roll_rao(filt.omega, 8.0, 0.1)
    predicted = _predicted_error(filt, exact, table.at(filt.omega, 90.0))
    t = np.arange(0.0, 1800.0, 0.2)
    a, b = filt(t), tab(t)
    measured = np.std(b[0] - a[0]) / np.std(a[0])
    print(f"dw = {dw}: predicted {predicted:.4%}, measured {measured:.4%} of the roll rms")
    assert predicted <= bound  # the stated interpolation error at this table spacing
    assert abs(measured - predicted) <= 0.05 * predicted  # the time series shows exactly that error
    assert np.std(b[1] - a[1]) / np.std(a[1]) <= 1.5 * bound  # the rate too


def test_amplitude_and_phase_beat_real_and_imaginary_parts_at_resonance():
    """Why the table is interpolated in amplitude and unwrapped phase: a lightly damped resonance
    sampled 0.02 rad/s apart, samples straddling the peak."""
    zeta, period = 0.05, 8.0
    wn = 2 * math.pi / period
    w = np.round(wn - 0.01 + 0.02 * np.arange(-40, 41), 9)
    h = roll_rao(w, period, zeta)
    fine = np.linspace(w[0], w[-1], 20001)
    exact = roll_rao(fine, period, zeta)
    table = RaoTable.from_complex(w, [90.0], h)
    amp_phase = table.at(fine, 90.0)
    re_im = np.interp(fine, w, h.real) + 1j * np.interp(fine, w, h.imag)
    peak = np.max(np.abs(exact))
    err_ap = np.max(np.abs(np.abs(amp_phase) - np.abs(exact))) / peak
    err_ri = np.max(np.abs(np.abs(re_im) - np.abs(exact))) / peak
    print(f"peak amplitude error: amplitude/phase {err_ap:.2%}, real/imaginary {err_ri:.2%}")
    assert err_ap < 0.6 * err_ri  # measured: 3.1 % against 6.1 %


def test_heading_interpolation_takes_the_phase_the_short_way_round():
    w = np.array([0.5, 1.0])
    h = np.array([[1.0 * np.exp(1j * math.radians(179.0))] * 2, [3.0 * np.exp(1j * math.radians(-179.0))] * 2])
    table = RaoTable.from_complex(w, [90.0, 120.0], h)
    mid = table.at(np.array([0.75]), 105.0)[0]
    assert abs(abs(mid) - 2.0) < 1e-12
    assert abs(abs(math.degrees(np.angle(mid))) - 180.0) < 1e-9


def test_csv_round_trip(tmp_path):
    table = _filter_table(0.05, headings=(90.0, 135.0))
    path = tmp_path / "t.csv"
    path.write_text(format_rao_csv(table, ["a comment"], digits=17))
    back = read_rao_csv(path)
    assert np.array_equal(back.omega, table.omega) and np.array_equal(back.heading, table.heading)
    w = np.linspace(0.2, 3.0, 777)
    assert np.max(np.abs(back.at(w, 100.0) - table.at(w, 100.0))) <= 1e-14


# ------------------------------------------------------------------ hostile tables
HEADER = "omega_rad_s,heading_deg,roll_amplitude_rad_per_m,roll_phase_deg\n"


def _rows(w, headings=(90.0,), amp=None, phase=-10.0):
    """Rows of a table; amplitudes (None) of the 8 s roll filter, a plausible hull's."""
    def a(x):
        return abs(roll_rao(x, 8.0, 0.1)) if amp is None else amp
    return "".join(f"{x:g},{hd:g},{a(x):.10g},{phase:g}\n" for hd in headings for x in w)


GRID = np.round(np.arange(0.1, 3.5001, 0.05), 6)
HOSTILE = {
    # case: (file text or None for the 100 MB file, heading, fragments of the one-line message)
    "descending": (HEADER + _rows(GRID[:10]) + _rows(GRID[[11, 10]]) + _rows(GRID[12:]), 90.0,
                   ["line 13", "omega_rad_s = 0.6 after 0.65", "not strictly ascending"]),
    "nan": (HEADER + _rows(GRID[:5]) + "0.35,90,nan,0\n" + _rows(GRID[6:]), 90.0,
            ["line 7", "roll_amplitude_rad_per_m = nan is not finite"]),
    "gap-over-peak": (HEADER + _rows(GRID[(GRID < 0.5) | (GRID > 0.9)]), 90.0,
                      ["no frequency between 0.45 and 0.95 rad/s", "gap of 0.5 rad/s",
                       "all but 0.0001 of its energy", "at most 0.1 wp = 0.0648 rad/s"]),
    "heading-outside": (HEADER + _rows(GRID, headings=(90.0, 180.0)), 45.0,
                        ["heading = 45.0 deg", "90 deg <= heading <= 180 deg"]),
    "too-big": (None, 90.0, ["100.0 MiB", f"at most {MAX_TABLE_BYTES // 2 ** 20} MiB"]),
    "narrow": (HEADER + _rows(GRID[(GRID > 0.5) & (GRID < 2.0)]), 90.0,
               ["frequencies 0.55 to 1.95 rad/s do not cover the band 0.3", "to 3 rad/s"]),
    "header": ("omega,heading,amp,phase\n" + _rows(GRID), 90.0, ["line 1: the header is"]),
    "long-field": (HEADER + "1" * 200000 + ",90,0.1,0\n", 90.0, ["line 2: not a CSV line", "field larger"]),
}


def _write_hostile(folder: Path, case: str) -> Path:
    text = HOSTILE[case][0]
    path = folder / "roll_rao.csv"
    if text is None:
        with open(path, "wb") as f:  # sparse: 100 MB that take no disk
            f.truncate(100 * 2 ** 20)
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_tables_give_one_clear_line(case, tmp_path):
    _write_hostile(tmp_path, case)
    params = SeaWaveParameters(roll_model=2, heading=HOSTILE[case][1])
    with pytest.raises(ParameterError) as info:
        params.excitation(tmp_path)
    text = str(info.value)
    print(text)
    assert "\n" not in text
    assert ("rao_file = 'roll_rao.csv'" in text) or text.startswith("heading = ")
    for fragment in HOSTILE[case][2]:
        assert fragment in text


@pytest.mark.parametrize("value, why", [
    ("/etc/passwd", "leads outside the resources folder"), ("../secret.csv", "leads outside"),
    ("a/../../x.csv", "leads outside"), ("", "no table named"), ("missing.csv", "no such file"),
    ("link.csv", "through a link")])
def test_table_paths_stay_inside_the_resources_folder(value, why, tmp_path):
    inside = tmp_path / "resources"
    inside.mkdir()
    outside = tmp_path / "outside.csv"
    outside.write_text(HEADER + _rows(GRID))
    os.symlink(outside, inside / "link.csv")
    with pytest.raises(RaoTableError, match=re.escape(why)):
        resolve_table_path(value, inside)


def test_roll_model_2_without_a_table_is_refused():
    with pytest.raises(RaoTableError, match="roll_model = 2 needs a roll RAO table"):
        IrregularSea(roll_model=2)


# ------------------------------------------------------------------ the reference barge
def _barge_module():
    spec = importlib.util.spec_from_file_location("rockiso_scenarios_barge_rao", scenarios_dir() / "barge_rao.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _header_value(name: str) -> float:
    text = BARGE_CSV.read_text()
    m = re.search(rf"{name} = ([0-9.eE+-]+)", text)
    assert m, f"{BARGE_CSV} names no {name}"
    return float(m.group(1))


def test_barge_roll_peak_is_at_the_hydrostatic_natural_period():
    """The RAO's peak (beam seas) against T = 2 pi sqrt((I44 + A44) / (rho g V GM)), the closed-form
    hydrostatics of the box and Capytaine's added inertia at the natural frequency (in the table's
    header)."""
    barge = _barge_module()
    props = barge.hydrostatic_properties()
    a44 = _header_value("A44")
    t_hydro = 2 * math.pi * math.sqrt((props["i44"] + a44) / props["c44"])
    table = read_rao_csv(BARGE_CSV)
    w = np.linspace(table.omega[0], table.omega[-1], 200001)
    amp = np.abs(table.at(w, 90.0))
    t_peak = 2 * math.pi / w[np.argmax(amp)]
    print(f"barge: roll RAO peak at T = {t_peak:.3f} s, hydrostatic estimate {t_hydro:.3f} s "
          f"({t_peak / t_hydro - 1:+.2%}); peak {amp.max():.4f} rad/m")
    assert abs(t_peak / t_hydro - 1) <= 0.03
    # head seas roll much less than beam seas (a box in head seas has no roll excitation at all)
    assert np.max(np.abs(table.at(w, 180.0))) <= 0.01 * amp.max()


@pytest.mark.slow
def test_committed_barge_table_equals_a_fresh_capytaine_computation():
    pytest.importorskip("capytaine", reason="Capytaine is not installed (pip install -e '.[rao]')")
    barge = _barge_module()
    result = barge.compute(log=lambda *a: None)
    committed = read_rao_csv(BARGE_CSV)
    fresh = result["table"]
    assert np.array_equal(committed.heading, fresh.heading)
    assert np.allclose(committed.omega, fresh.omega, rtol=1e-9, atol=0)
    peak = np.max(committed.amplitude)
    for hd in committed.heading:
        diff = np.abs(committed.at(committed.omega, hd) - fresh.at(fresh.omega, hd))
        assert np.max(diff) <= 1e-6 * peak, f"heading {hd}: {np.max(diff) / peak:.3g} of the peak"
    assert abs(_header_value("A44") - result["a44_n"]) <= 1e-5 * result["a44_n"]


def test_load_rao_reads_the_barge_table_once():
    a = load_rao("roll_rao.csv", BARGE_CSV.parent)
    b = load_rao("roll_rao.csv", BARGE_CSV.parent)
    assert a is b and a.heading.tolist() == [90.0, 120.0, 150.0, 180.0]


# ------------------------------------------------------------------ through the FMU and the scenario
def test_the_scenario_runs_with_its_table_inside_the_fmu(tmp_path, scenario_fmus):
    """sea-state-5-barge names resources/roll_rao.csv: the SeaWave FMU it runs is a build carrying the
    file in its own resources/ (what any FMI host would be given), and its theta is the pure model's."""
    import zipfile

    from rockiso.run import prepare, run_bound

    bound = prepare("sea-state-5-barge", stop_time=20.0, fmus=scenario_fmus)
    wave = bound.component("wave")
    assert wave.fmu != scenario_fmus["SeaWave"]
    with zipfile.ZipFile(wave.fmu) as z:
        assert z.read("resources/roll_rao.csv") == BARGE_CSV.read_bytes()
    res = run_bound(bound)
    sea = SeaWaveParameters(**{p.name: p.value for p in wave.component.parameters.values()})
    theta = sea.excitation(BARGE_CSV.parent)(np.asarray(res.time))[0]
    assert np.max(np.abs(res["wave.theta"] - theta)) <= 1e-12
    assert np.std(theta[res.time > 10]) > 0.01  # it rolls


@pytest.mark.parametrize("case", ["nan", "gap-over-peak", "too-big"])
def test_a_scenario_with_a_hostile_table_fails_in_one_line_and_writes_nothing(case, tmp_path, capsys, fmu_env):
    import shutil

    from rockiso.cli import main

    scenario = tmp_path / "barge"
    shutil.copytree(scenarios_dir() / "sea-state-5-barge", scenario)
    _write_hostile(scenario / "resources", case)
    out = tmp_path / "out"
    code = main(["run", str(scenario), "--stop-time", "1", "--out", str(out)])
    _, stderr = capsys.readouterr()
    lines = stderr.strip().splitlines()
    print(lines)
    assert code != 0 and len(lines) == 1
    for fragment in HOSTILE[case][2]:
        assert fragment in lines[0]
    assert not out.exists()


def test_a_heading_outside_the_table_fails_in_one_line(tmp_path, capsys, fmu_env):
    from rockiso.cli import main

    out = tmp_path / "out"
    code = main(["run", "sea-state-5-barge", "--stop-time", "1", "--set", "wave.heading=45",
                 "--out", str(out)])
    lines = capsys.readouterr()[1].strip().splitlines()
    assert code != 0 and len(lines) == 1
    assert "heading = 45.0 deg" in lines[0] and "90 deg <= heading <= 180 deg" in lines[0]
    assert not out.exists()


@pytest.fixture(scope="module")
def barge_seawave(tmp_path_factory):
    from rockiso.build import build_fmu

    return build_fmu("SeaWave", tmp_path_factory.mktemp("barge"), data={"roll_rao.csv": BARGE_CSV})


def test_fmu_state_with_a_table_restores_bit_identically(barge_seawave):
    from fmu_harness import FmuInstance

    fmu = FmuInstance(barge_seawave, "wave").initialize(roll_model=2, heading=120.0, rao_file="roll_rao.csv")
    fmu.run_grid(["theta"], 0.5, 10.0)
    state = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(state)
    first = fmu.run_grid(["theta", "theta_dot"], 0.5, 20.0, t0=10.0)
    fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
    again = fmu.run_grid(["theta", "theta_dot"], 0.5, 20.0, t0=10.0)
    assert np.array_equal(first, again)
    pure = SeaWaveParameters(roll_model=2, heading=120.0).excitation(BARGE_CSV.parent)
    assert np.max(np.abs(first[:, 1] - pure(first[:, 0])[0])) <= 1e-12
    fmu.free()


@pytest.mark.parametrize("value, why", [("../roll_rao.csv", "leads outside the resources folder"),
                                        ("/etc/hostname", "leads outside the resources folder"),
                                        ("other.csv", "no such file in the resources folder")])
def test_fmu_refuses_a_table_outside_its_resources_and_stays_usable(barge_seawave, value, why):
    from fmpy.fmi1 import FMICallException

    from fmu_harness import FmuInstance

    fmu = FmuInstance(barge_seawave, "wave")
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    fmu.set(roll_model=2, rao_file=value)
    with pytest.raises(FMICallException):
        fmu.slave.exitInitializationMode()
    text = " ".join(m for _, m in fmu.messages)
    assert f"rao_file = {value!r}" in text and why in text
    fmu.set(rao_file="roll_rao.csv")  # the instance goes on: a good name now initialises
    fmu.slave.exitInitializationMode()
    fmu.free()


def test_set_names_another_table_of_the_scenario(tmp_path, scenario_fmus):
    import shutil

    from rockiso.run import prepare

    scenario = tmp_path / "barge"
    shutil.copytree(scenarios_dir() / "sea-state-5-barge", scenario)
    table = _filter_table(0.02)
    (scenario / "resources" / "filter.csv").write_text(format_rao_csv(table))
    bound = prepare(str(scenario), stop_time=1.0, fmus=scenario_fmus, sets=["wave.rao_file=filter.csv"])
    import zipfile

    with zipfile.ZipFile(bound.component("wave").fmu) as z:
        names = z.namelist()
    assert "resources/filter.csv" in names and "resources/roll_rao.csv" not in names


def test_the_exported_ssp_carries_the_table_inside_its_fmu(tmp_path, scenario_fmus):
    """rockiso export: the .ssp's SeaWave.fmu holds the table, and the archive runs as the folder does."""
    import zipfile

    from rockiso.export import write_ssp
    from rockiso.run import prepare, run_bound

    bound = prepare("sea-state-5-barge", stop_time=2.0, fmus=scenario_fmus)
    archive = write_ssp(bound, tmp_path / "barge.ssp")
    with zipfile.ZipFile(archive) as z:
        inner = z.read("resources/SeaWave.fmu")
    (tmp_path / "SeaWave.fmu").write_bytes(inner)
    with zipfile.ZipFile(tmp_path / "SeaWave.fmu") as z:
        assert z.read("resources/roll_rao.csv") == BARGE_CSV.read_bytes()
    a = run_bound(bound)
    b = run_bound(prepare(str(archive)))
    assert np.array_equal(a["wave.theta"], b["wave.theta"])
