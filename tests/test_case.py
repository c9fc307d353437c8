"""The user's own case (rockiso.case): a ship's roll RAO from any folder (``--rao``) in the units its
header declares or as a Capytaine dataset, checked on the host in one line naming the user's file;
the case named by its own folder; ``run --stop-time`` durations; the travel limit's radians slip.

The references: the bundled barge scenario's deck roll (the same sea through the same table, named by
the scenario instead of --rao), the same table written in other units, the hydrostatic natural roll
period of the box and the RAO solved by hand from the dataset's own coefficients."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from rockiso.case import read_rao, with_rao
from rockiso.cli import main
from rockiso.models.rao_table import RaoTableError, read_rao_csv
from rockiso.run import load, prepare
from rockiso.scenario import scenarios_dir, write_scenario

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401

BARGE = scenarios_dir() / "sea-state-5-barge" / "resources" / "roll_rao.csv"
NETCDF = Path(__file__).resolve().parent / "data" / "capytaine_barge.nc"


def _write(table, path: Path, freq: str = "omega_rad_s", amp: str = "roll_amplitude_rad_per_m",
           phase: str = "roll_phase_deg", descending: bool = False, columns=None) -> Path:
    """``table`` as a CSV in the units named (values converted with full precision)."""
    cols = columns or [freq, "heading_deg", amp, phase]
    lines = ["# the barge's table, in other units", ",".join(cols)]
    for j, hd in enumerate(table.heading):
        idx = range(len(table.omega))
        for i in (reversed(idx) if descending else idx):
            w = table.omega[i]
            value = {"omega_rad_s": w, "frequency_hz": w / (2 * math.pi), "period_s": 2 * math.pi / w,
                     "heading_deg": hd,
                     "roll_amplitude_rad_per_m": table.amplitude[j, i],
                     "roll_amplitude_deg_per_m": math.degrees(table.amplitude[j, i]),
                     "roll_phase_deg": math.degrees(table.phase[j, i]), "roll_phase_rad": table.phase[j, i]}
            lines.append(",".join(repr(float(value[c])) for c in cols))
    path.write_text("\n".join(lines) + "\n")
    return path


# ------------------------------------------------------------------ the table's units
@pytest.mark.parametrize("freq, amp, phase, descending", [
    ("omega_rad_s", "roll_amplitude_deg_per_m", "roll_phase_deg", False),
    ("frequency_hz", "roll_amplitude_rad_per_m", "roll_phase_rad", False),
    ("period_s", "roll_amplitude_deg_per_m", "roll_phase_rad", False),  # ascending in period
    ("omega_rad_s", "roll_amplitude_rad_per_m", "roll_phase_deg", True),
])
def test_a_table_in_other_units_reads_as_the_same_table(tmp_path, freq, amp, phase, descending):
    ref = read_rao_csv(BARGE)
    back = read_rao_csv(_write(ref, tmp_path / "t.csv", freq, amp, phase, descending))
    assert np.array_equal(back.heading, ref.heading)
    assert np.allclose(back.omega, ref.omega, rtol=1e-14, atol=0)
    w = np.linspace(0.2, 3.0, 501)
    for hd in ref.heading:
        assert np.max(np.abs(back.at(w, hd) - ref.at(w, hd))) <= 1e-13


def test_columns_in_any_order_and_heading_blocks_in_any_order(tmp_path):
    ref = read_rao_csv(BARGE)
    path = _write(ref, tmp_path / "t.csv", columns=["roll_phase_deg", "roll_amplitude_rad_per_m",
                                                    "heading_deg", "omega_rad_s"])
    lines = path.read_text().splitlines()
    n = len(ref.omega)
    body = lines[2:]
    blocks = [body[k * n:(k + 1) * n] for k in range(len(ref.heading))]
    path.write_text("\n".join(lines[:2] + sum(reversed(blocks), [])) + "\n")  # 180 deg first
    back = read_rao_csv(path)
    assert back.heading.tolist() == ref.heading.tolist()
    assert np.max(np.abs(back.at(ref.omega, 120.0) - ref.at(ref.omega, 120.0))) <= 1e-13


@pytest.mark.parametrize("header, fragment", [
    ("omega_rad_s,frequency_hz,heading_deg,roll_amplitude_rad_per_m,roll_phase_deg",
     "columns 'omega_rad_s' and 'frequency_hz' both give the frequency"),
    ("omega_rad_s,heading_deg,roll_amplitude_rad_per_m", "it has no phase column"),
    ("omega_rad_s,heading_deg,roll_amplitude_rad,roll_phase_deg", "column 'roll_amplitude_rad' is not one"),
])
def test_a_header_that_does_not_declare_its_units_is_refused(tmp_path, header, fragment):
    path = tmp_path / "t.csv"
    path.write_text(header + "\n0.5,90,0.01,0\n0.6,90,0.01,0\n")
    with pytest.raises(RaoTableError) as info:
        read_rao_csv(path)
    text = str(info.value)
    assert "\n" not in text and "line 1" in text and fragment in text
    assert "roll_amplitude_deg_per_m" in text  # what is valid


@pytest.mark.parametrize("field, why", [("9_0", "no underscores"), ("\u0669\u0660", "digits 0-9"),
                                        ("\uff19\uff10", "digits 0-9"), ("1e300", None)])
def test_table_numbers_are_xs_doubles_and_phases_bounded(tmp_path, field, why):
    path = tmp_path / "t.csv"
    path.write_text("omega_rad_s,heading_deg,roll_amplitude_rad_per_m,roll_phase_deg\n"
                    f"0.5,{field},0.01,0\n0.6,90,0.01,0\n" if why else
                    "omega_rad_s,heading_deg,roll_amplitude_rad_per_m,roll_phase_deg\n"
                    f"0.5,90,0.01,{field}\n0.6,90,0.01,0\n", encoding="utf-8")
    with pytest.raises(RaoTableError) as info:
        read_rao_csv(path)
    text = str(info.value)
    assert "line 2" in text and (why in text if why else "valid is a phase within +-1e+06 deg" in text)


def test_a_heading_given_twice_is_refused(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("omega_rad_s,heading_deg,roll_amplitude_rad_per_m,roll_phase_deg\n"
                    "0.5,90,0.01,0\n0.6,90,0.01,0\n0.5,120,0.01,0\n0.6,120,0.01,0\n0.5,90,0.01,0\n0.6,90,0.01,0\n")
    with pytest.raises(RaoTableError, match=r"line 6: heading_deg = 90 again \(its block began on line 2\)"):
        read_rao_csv(path)


# ------------------------------------------------------------------ plausibility
def test_degrees_declared_as_radians_are_beyond_any_hull(tmp_path):
    ref = read_rao_csv(BARGE)
    path = _write(ref, tmp_path / "t.csv", amp="roll_amplitude_deg_per_m")
    path.write_text(path.read_text().replace("roll_amplitude_deg_per_m", "roll_amplitude_rad_per_m"))
    with pytest.raises(RaoTableError) as info:
        read_rao_csv(path)
    text = str(info.value)
    print(text)
    assert "heading 90 deg: the roll per unit of wave slope" in text and "reaches 299 at 0.675 rad/s" in text
    assert "roll_amplitude_deg_per_m" in text


@pytest.mark.parametrize("written, declared, period", [("omega_rad_s", "frequency_hz", "1.48"),
                                                       ("omega_rad_s", "period_s", "0.675"),
                                                       ("period_s", "omega_rad_s", "0.675")])
def test_a_resonance_no_hull_has_names_the_unit_that_would_fit(tmp_path, written, declared, period):
    ref = read_rao_csv(BARGE)
    path = _write(ref, tmp_path / "t.csv", freq=written)
    path.write_text(path.read_text().replace(written, declared, 1))
    with pytest.raises(RaoTableError) as info:
        read_rao_csv(path)
    text = str(info.value)
    print(text)
    assert "\n" not in text and f"roll resonance" in text and f"period of {period} s" in text
    assert f"as {written} it would be at 9.31 s" in text  # the barge's resonance, read right


def test_the_barge_and_the_roll_filter_are_plausible():
    from rockiso.models.rao_table import RaoTable, check_plausible
    from rockiso.models.sea_wave import roll_rao

    read_rao_csv(BARGE)  # no error
    w = np.linspace(0.1, 3.5, 200)
    for zeta in (0.02, 0.1, 0.3):
        for period in (3.0, 8.0, 25.0):
            check_plausible(RaoTable.from_complex(w, [90.0], roll_rao(w, period, zeta)))


# ------------------------------------------------------------------ --rao through run
def _phi(out: Path, column: str = "isolator.phi") -> np.ndarray:
    """A column of results.csv."""
    path = out / "results.csv"
    import csv

    with path.open() as f:
        header = next(csv.reader(f))
    return np.loadtxt(path, delimiter=",", skiprows=1)[:, header.index(column)]


@pytest.fixture
def own_tables(tmp_path):
    """The barge's table from a folder of the user's, in rad/m and in deg/m by period (descending)."""
    folder = tmp_path / "my ship" / "hydro"
    folder.mkdir(parents=True)
    ref = read_rao_csv(BARGE)
    return (_write(ref, folder / "rao_rad.csv"),
            _write(ref, folder / "rao_deg.csv", "period_s", "roll_amplitude_deg_per_m", "roll_phase_rad"))


def test_run_rao_from_any_folder_gives_the_barge_scenarios_deck_and_the_same_phi_in_degrees(
        own_tables, tmp_path, monkeypatch, fmu_env):
    rad, deg = own_tables
    monkeypatch.chdir(rad.parent.parent)  # relative to the working folder
    assert main(["run", "sea-state-5", "--rao", "hydro/rao_rad.csv", "--stop-time", "60",
                 "--out", str(tmp_path / "rad")]) == 0
    assert main(["run", "sea-state-5", "--rao", str(deg), "--stop-time", "1min",  # absolute
                 "--out", str(tmp_path / "deg")]) == 0
    assert main(["run", "sea-state-5-barge", "--stop-time", "60", "--out", str(tmp_path / "barge")]) == 0
    theta = _phi(tmp_path / "rad", "wave.theta")
    assert np.std(theta[len(theta) // 2:]) > 0.01  # the barge rolls
    assert np.max(np.abs(theta - _phi(tmp_path / "barge", "wave.theta"))) <= 1e-12  # the barge's sea
    assert np.max(np.abs(_phi(tmp_path / "deg") - _phi(tmp_path / "rad"))) <= 1e-10
    summary = json.loads((tmp_path / "rad" / "summary.json").read_text())
    assert summary["outputs"]["isolator.phi"]["rms_reduction"] > 0.3


def test_run_rao_errors_name_the_users_file_in_one_line(tmp_path, capsys, monkeypatch, fmu_env):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    assert main(["run", "sea-state-5", "--rao", "nowhere.csv", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--rao nowhere.csv: no such file" in err[0] and str(tmp_path) in err[0]
    # a table that does not reach the sea's omega_max of 3 rad/s: the --set that fits it
    ref = read_rao_csv(BARGE)
    from rockiso.models.rao_table import RaoTable

    keep = ref.omega <= 2.0
    short = RaoTable(ref.omega[keep], ref.heading, ref.amplitude[:, keep], ref.phase[:, keep])
    _write(short, tmp_path / "short.csv")
    assert main(["run", "sea-state-5", "--rao", "short.csv", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    print(err)
    assert len(err) == 1 and "'short.csv'" in err[0] and "--set wave.omega_max=1.9866" in err[0]
    assert "cache" not in err[0] and not out.exists()
    assert main(["run", "sea-state-5", "--rao", "short.csv", "--set", "wave.omega_max=1.9866",
                 "--stop-time", "10", "--out", str(out)]) == 0
    # --rao on a sea that is not irregular
    assert main(["run", "paper-T12-A15", "--rao", "short.csv", "--out", str(out)]) == 2
    assert "not an irregular sea (wave.mode = 1)" in capsys.readouterr().err


def test_a_scenario_without_its_table_names_its_resources_folder(tmp_path, capsys, fmu_env):
    scenario = tmp_path / "barge"
    shutil.copytree(scenarios_dir() / "sea-state-5-barge", scenario)
    (scenario / "resources" / "roll_rao.csv").unlink()
    assert main(["run", str(scenario), "--stop-time", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f"no such file in the scenario's resources folder {scenario / 'resources'}" in err[0]
    assert "--rao FILE" in err[0] and "cache" not in err[0]


def test_export_and_a_written_scenario_carry_the_table(own_tables, tmp_path, fmu_env):
    import zipfile

    rad, _ = own_tables
    assert main(["export", "sea-state-5", "--rao", str(rad), "--out", str(tmp_path / "x.ssp")]) == 0
    with zipfile.ZipFile(tmp_path / "x.ssp") as z:
        wave = next(n for n in z.namelist() if n.endswith("SeaWave.fmu"))
        import io

        with zipfile.ZipFile(io.BytesIO(z.read(wave))) as fmu:
            assert fmu.read("resources/rao_rad.csv") == rad.read_bytes()
    # the case written out as a folder (what rockiso design's scenario/ is) runs on its own
    scn = with_rao(load("sea-state-5"), rad)
    write_scenario(scn, tmp_path / "case")
    assert (tmp_path / "case" / "resources" / "rao_rad.csv").read_bytes() == rad.read_bytes()
    bound = prepare(str(tmp_path / "case"), stop_time=1.0)
    assert bound.component("wave").component.parameters["rao_file"].value == "rao_rad.csv"


# ------------------------------------------------------------------ a Capytaine dataset
def test_a_capytaine_dataset_gives_the_rao_solved_from_its_own_coefficients():
    xr = pytest.importorskip("xarray")
    cpt = pytest.importorskip("capytaine")
    table = read_rao(NETCDF)
    ds = cpt.io.xarray.merge_complex_values(xr.open_dataset(NETCDF).load())
    dofs = list(ds["radiating_dof"].values)
    r = dofs.index("Roll")
    sel = dict(influenced_dof=dofs, radiating_dof=dofs)
    m, c, d = (ds[v].sel(**sel).values for v in ("inertia_matrix", "hydrostatic_stiffness", "dissipation"))
    a = ds["added_mass"].sel(**sel).transpose("omega", "influenced_dof", "radiating_dof").values
    b = ds["radiation_damping"].sel(**sel).transpose("omega", "influenced_dof", "radiating_dof").values
    f = ds["excitation_force"].sel(influenced_dof=dofs).transpose("omega", "wave_direction", "influenced_dof").values
    w = ds["omega"].values
    for j, hd in enumerate(np.degrees(ds["wave_direction"].values)):
        x = np.array([np.linalg.solve(-wi ** 2 * (m + a[i]) - 1j * wi * (b[i] + d) + c, f[i, j])[r]
                      for i, wi in enumerate(w)])
        got = table.at(w, hd)
        assert np.max(np.abs(got - np.conj(x))) <= 1e-9 * np.max(np.abs(x))  # phase = -arg X
    # and the physics: the beam-sea peak at the box's hydrostatic natural roll period
    wn = ds.attrs["rockiso_natural_roll_omega"]
    fine = np.linspace(0.3, 1.5, 120001)
    peak = fine[np.argmax(np.abs(table.at(fine, 90.0)) / fine ** 2)]
    print(f"Capytaine barge: peak roll per slope at {peak:.4f} rad/s, undamped natural {wn:.4f} rad/s")
    assert abs(peak / wn - 1) <= 0.05


def test_run_rao_takes_a_capytaine_dataset(tmp_path, fmu_env):
    pytest.importorskip("capytaine")
    out = tmp_path / "nc"
    assert main(["run", "sea-state-5", "--rao", str(NETCDF), "--stop-time", "30", "--out", str(out)]) == 0
    theta = _phi(out, "wave.theta")
    assert np.std(theta) > 0.005


@pytest.mark.slow
def test_the_committed_dataset_is_what_its_script_computes(tmp_path):
    pytest.importorskip("capytaine")
    import importlib.util

    spec = importlib.util.spec_from_file_location("capytaine_barge", NETCDF.with_suffix(".py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    import capytaine as cpt

    cpt.export_dataset(str(tmp_path / "fresh.nc"), mod.dataset())
    fresh, committed = read_rao(tmp_path / "fresh.nc"), read_rao(NETCDF)
    assert np.max(np.abs(fresh.at(committed.omega, 90.0) - committed.at(committed.omega, 90.0))) \
        <= 1e-6 * np.max(committed.amplitude)


# ------------------------------------------------------------------ the case's name, durations, limits
def test_a_copied_template_is_named_by_its_own_folder(tmp_path, monkeypatch, fmu_env):
    shutil.copytree(scenarios_dir() / "sea-state-5", tmp_path / "my-ship")
    monkeypatch.chdir(tmp_path)
    assert load(str(tmp_path / "my-ship")).name == "my-ship"
    assert load("sea-state-5").name == "sea-state-5"
    assert main(["run", str(tmp_path / "my-ship"), "--stop-time", "2"]) == 0
    summary = json.loads((tmp_path / "results" / "my-ship" / "summary.json").read_text())
    assert summary["scenario"] == "my-ship"


def test_run_stop_time_takes_durations(tmp_path, capsys, fmu_env):
    assert main(["run", "sea-state-5", "--stop-time", "0.05min", "--out", str(tmp_path / "a")]) == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["stop_time"] == pytest.approx(3.0)
    with pytest.raises(SystemExit) as info:
        main(["run", "sea-state-5", "--stop-time", "3x"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "argument --stop-time: '3x' is not a time" in err and "3h" in err


def test_a_travel_limit_below_one_degree_warns(capsys):
    code = main(["assess", "sea-state-5", "--travel-limit", "0.5", "--duration", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert "warning: --travel-limit 0.5: the limit is in degrees" in err[0] and "28.6 deg" in err[0]


# ------------------------------------------------------------------ the payload: dh
def test_another_payload_keeps_the_design(tmp_path, fmu_env):
    """sea-state-5 states its design as dh: a payload of 200 kg (h_c -5.53 mm where 30 kg's is
    -36.87 mm) keeps it, where the fixed h it had toppled the platform at 3.1 s."""
    out = tmp_path / "m200"
    assert main(["run", "sea-state-5", "--set", "isolator.m0=200", "--set", "isolator.Iz0=2.1",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    red = summary["outputs"]["isolator.phi"]["rms_reduction"]
    print(f"m0 = 200 kg, Iz0 = 2.1 kg m2: rms reduction {red:.1%}")
    assert red > 0.5
    derived = summary["provenance"]["components"]["isolator"]["derived"]
    from rockiso.models.qzs_params import IsolatorParameters

    assert derived["h"] == IsolatorParameters(m0=200.0, Iz0=2.1, dh=1e-4).h
    assert derived["h_c"] == pytest.approx(-5.53e-3, abs=5e-6)


def test_statics_takes_the_payload(capsys):
    from rockiso.models.qzs_params import IsolatorParameters

    assert main(["statics", "--m0", "200", "--Iz0", "2.1", "--dh", "1e-4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = IsolatorParameters(m0=200.0, Iz0=2.1)
    assert out["h_crit"] == ref.h and out["h"] == pytest.approx(ref.h + 1e-4, abs=1e-15)
    assert out["m0"] == 200.0 and out["dh"] == 1e-4
    assert main(["statics", "--m0", "200", "--h", "-0.03677", "--dh", "1e-4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "both place the load" in err[0]


def test_an_explicit_h_is_honoured_or_refused_through_set(tmp_path, capsys, fmu_env):
    from fmpy import read_model_description

    from rockiso.build import built_fmus

    md = read_model_description(str(built_fmus(names={"QzsIsolator"})["QzsIsolator"]))
    start = float(next(v.start for v in md.modelVariables if v.name == "h"))
    # sea-state-5 states dh = 0.1 mm: h at its start (h_c for dh = 0) contradicts it -> one line
    assert main(["run", "sea-state-5", "--stop-time", "1", "--set", f"isolator.h={start!r}",
                 "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    print(err)
    assert len(err) == 1 and "component 'isolator': h = " in err[0] and "is its start value" in err[0]
    assert "with the parameters given (dh = 0.0001 m)" in err[0] and "fmi2" not in err[0]  # up front
    # the bare design (no dh): h at its start value is h_c either way, and runs
    assert main(["run", "sea-state-5-bare", "--stop-time", "1", "--set", f"isolator.h={start!r}",
                 "--out", str(tmp_path / "b")]) == 0
    # with another payload, h at its start value is refused, naming what it would derive
    assert main(["run", "sea-state-5-bare", "--stop-time", "1", "--set", "isolator.m0=200",
                 "--set", f"isolator.h={start!r}", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "is its start value" in err and "set dh" in err


@pytest.mark.parametrize("given, words", [("a" * 300 + ".csv", ["--rao aaaa", "...: cannot be looked up (File name too long)"]),
                                          ("/dev/zero", ["--rao /dev/zero: is not a regular file"])])
def test_an_rao_path_the_os_refuses_or_that_is_no_file_names_the_option(given, words, tmp_path, capsys, fmu_env):
    """A 300-character --rao was 'File name too long: <path>' without the option; /dev/zero was 'no such file'."""
    code = main(["run", "sea-state-5", "--rao", given, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and len(err[0]) < 300, err
    for w in words:
        assert w in err[0], err
