"""The SSP scenarios: schema validity, consistency with their generator, structure, the .ssp export and
located errors for malformed scenarios, integers within 32 bits, units written back."""
from __future__ import annotations

import os
import shutil
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest
import xmlschema

from cosim_helpers import INT32_OUTSIDE, SCENARIOS, copy_scenario, declare_conversions, scenario_fmus  # noqa: F401
from rockiso.binding import bind
from rockiso.run import DEFAULT_SCENARIO, prepare
from rockiso.errors import RockisoError
from rockiso.export import write_ssp
from rockiso.scenario import SSD_NAME, list_scenarios, read_scenario, scenarios_dir

SCHEMA_DIR = Path(fmpy.__file__).parent / "ssp" / "schema"


@pytest.fixture(scope="module")
def schemas():
    return (xmlschema.XMLSchema(str(SCHEMA_DIR / "SystemStructureDescription.xsd")),
            xmlschema.XMLSchema(str(SCHEMA_DIR / "SystemStructureParameterValues.xsd")))


def test_the_scenario_set_is_complete():
    names = {p.name for p in list_scenarios()}
    assert set(SCENARIOS) <= names
    assert DEFAULT_SCENARIO in names


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_validates_against_the_ssp_1_0_schema(name, schemas):
    ssd, ssv = schemas
    folder = scenarios_dir() / name
    ssd.validate(str(folder / SSD_NAME))
    files = sorted((folder / "resources").glob("*.ssv"))
    assert [f.stem for f in files] == ["isolator", "sensor", "wave"]
    for f in files:
        ssv.validate(str(f))


def test_committed_scenarios_equal_the_generator_output():
    import importlib.util
    spec = importlib.util.spec_from_file_location("rockiso_scenarios_generate", scenarios_dir() / "generate.py")
    generate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generate)
    expected = generate.generate(scenarios_dir())
    for path, data in expected.items():
        assert path.read_bytes() == data, f"{path} differs from scenarios/generate.py: re-run it"
    on_disk = {p for p in scenarios_dir().glob("*/**/*") if p.is_file() and p.suffix in (".ssd", ".ssv")}
    assert on_disk == set(expected), "stray scenario files not produced by generate.py"


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_structure(name):
    scn = read_scenario(scenarios_dir() / name)
    assert [c.name for c in scn.components] == ["wave", "isolator", "sensor"]
    assert [c.source for c in scn.components] == ["resources/SeaWave.fmu", "resources/QzsIsolator.fmu",
                                                  "resources/TiltSensor.fmu"]
    links = {str(c) for c in scn.connections}
    assert links == {f"wave.{v} -> isolator.{v}" for v in ("theta", "theta_dot", "theta_ddot")} | \
                    {f"isolator.{v} -> sensor.{v}" for v in ("phi", "phi_dot", "phi_ddot")}
    iso = scn.component("isolator").parameters
    assert iso["use_rate_inputs"].value is True  # the rates are connected
    assert scn.step_size == 0.01 and scn.start_time == 0.0
    wave = scn.component("wave").parameters
    if name.startswith("paper"):
        assert iso["k"].value == 200.0 and iso["c"].value == 10.0
        assert wave["mode"].value == 1
        assert wave["ramp_time"].value == pytest.approx(3 * wave["period"].value)
    if name.startswith("sea-state"):
        assert wave["mode"].value == 3 and wave["ramp_time"].value > 0
    if name == "chirp":
        assert wave["mode"].value == 2


@pytest.mark.parametrize("name", SCENARIOS)
def test_read_then_write_reproduces_the_files(name, tmp_path):
    from rockiso.scenario import write_scenario
    folder = scenarios_dir() / name
    write_scenario(read_scenario(folder), tmp_path)
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert written == sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())
    for rel in written:
        assert (tmp_path / rel).read_bytes() == (folder / rel).read_bytes(), rel


def test_paper_scenarios_amplitude_and_period():
    import math
    for name, (period, amp) in {"paper-T12-A15": (12, 15), "paper-T12-A3": (12, 3), "paper-T3-A15": (3, 15),
                                "paper-T3-A3": (3, 3), "paper-fig12": (12, 8)}.items():
        wave = read_scenario(scenarios_dir() / name).component("wave").parameters
        assert wave["period"].value == period
        assert wave["amplitude"].value == pytest.approx(math.radians(amp), rel=1e-15)


def test_sea_states_increase():
    hs = [read_scenario(scenarios_dir() / f"sea-state-{k}").component("wave").parameters["Hs"].value
          for k in range(3, 8)]
    assert hs == sorted(hs) and len(set(hs)) == 5


def test_export_is_self_contained_and_valid(tmp_path, scenario_fmus, schemas):
    bound = prepare("paper-fig12", sets=["isolator.k=150"], stop_time=12.0, fmus=scenario_fmus)
    out = write_ssp(bound, tmp_path / "fig12.ssp")
    with zipfile.ZipFile(out) as z:
        names = set(z.namelist())
        assert {SSD_NAME, "resources/wave.ssv", "resources/isolator.ssv", "resources/sensor.ssv",
                "resources/SeaWave.fmu", "resources/QzsIsolator.fmu", "resources/TiltSensor.fmu"} == names
        z.extractall(tmp_path / "x")
    ssd, ssv = schemas
    ssd.validate(str(tmp_path / "x" / SSD_NAME))
    # libcosim runs pythonfmu FMUs on the calling thread only with this (8x faster than worker threads)
    assert 'numWorkerThreads="0"' in (tmp_path / "x" / SSD_NAME).read_text()
    for f in (tmp_path / "x" / "resources").glob("*.ssv"):
        ssv.validate(str(f))
    # another SSP reader (fmpy's) opens it too
    from fmpy.ssp.ssd import read_ssd
    other = read_ssd(str(out))
    assert [(c.name, c.source) for c in other.system.elements] == [
        ("wave", "resources/SeaWave.fmu"), ("isolator", "resources/QzsIsolator.fmu"),
        ("sensor", "resources/TiltSensor.fmu")]
    assert len(other.system.connections) == 6
    back = read_scenario(out)  # the archive reads back with the overrides and the experiment applied
    assert back.stop_time == 12.0
    assert back.component("isolator").parameters["k"].value == 150.0
    rebound = bind(back)  # FMUs from inside the archive, no build needed
    assert {c.fmu.parent for c in rebound.components} == {back.root / "resources"}


# ------------------------------------------------------------------------------- malformed scenarios

def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))


MALFORMED = {
    # case: (file, old, new, expected fragments of the message)
    "not-xml": (SSD_NAME, "</ssd:System>", "</ssd:Sys>", ["SystemStructure.ssd", "not well-formed"]),
    "unknown-component": (SSD_NAME, 'startElement="wave" startConnector="theta"',
                          'startElement="waves" startConnector="theta"',
                          ["SystemStructure.ssd", "line", "<ssd:Connection", "unknown component 'waves'"]),
    "undeclared-connector": (SSD_NAME, 'startConnector="theta_dot"', 'startConnector="theta_dotx"',
                             ["SystemStructure.ssd", "<ssd:Connection", "no connector 'theta_dotx'"]),
    "reversed-connection": (SSD_NAME, 'startElement="isolator" startConnector="phi" endElement="sensor" '
                            'endConnector="phi"', 'startElement="sensor" startConnector="phi" '
                            'endElement="isolator" endConnector="phi"',
                            ["SystemStructure.ssd", "sensor.phi", "kind=\"input\""]),
    "no-step": (SSD_NAME, 'baseStepSize="0.01"', 'baseStepSizeX="0.01"',
                ["SystemStructure.ssd", "step is missing"]),
    "bad-stop": (SSD_NAME, 'stopTime="156.0"', 'stopTime="soon"', ["SystemStructure.ssd", "stopTime", "soon"]),
    "missing-ssv": (SSD_NAME, 'source="resources/sensor.ssv"', 'source="resources/sensr.ssv"',
                    ["SystemStructure.ssd", "<ssd:ParameterBinding", "sensr.ssv does not exist"]),
    "bad-ssv-value": ("resources/isolator.ssv", '<ssv:Real value="200.0"/>', '<ssv:Real value="stiff"/>',
                      ["isolator.ssv", "<ssv:Parameter name=\"k\">", "stiff"]),
    "ssv-without-connector": ("resources/isolator.ssv", '<ssv:Parameter name="k">', '<ssv:Parameter name="kk">',
                              ["isolator.ssv", "'kk'", "kind=\"parameter\""]),
    "off-grid-stop": (SSD_NAME, 'stopTime="156.0"', 'stopTime="156.005"',
                      ["SystemStructure.ssd", "<ssd:DefaultExperiment>", "156.005", "whole number of steps"]),
    # fmpy.ssp crashes on an unconnected input connector
    "unconnected-input": (SSD_NAME, '<ssd:Connection startElement="wave" startConnector="theta_ddot" '
                          'endElement="isolator" endConnector="theta_ddot"/>', '',
                          ["SystemStructure.ssd", "component 'isolator'", "'theta_ddot' is not connected"]),
    "connection-type-mismatch": (SSD_NAME, '<ssd:Connector name="phi" kind="input">\n            <ssc:Real/>',
                                 '<ssd:Connector name="phi" kind="input">\n            <ssc:Integer/>',
                                 ["SystemStructure.ssd", "<ssd:Connection", "endConnector=\"phi\"",
                                  "connects Real isolator.phi to Integer sensor.phi"]),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_scenario_is_rejected_with_a_located_message(case, tmp_path):
    rel, old, new, fragments = MALFORMED[case]
    folder = copy_scenario("paper-fig12", tmp_path)
    _edit(folder / rel, old, new)
    with pytest.raises(RockisoError) as exc:
        read_scenario(folder)
    msg = str(exc.value)
    assert "\n" not in msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"


def test_bad_ssp_archive(tmp_path):
    bad = tmp_path / "x.ssp"
    bad.write_bytes(b"not a zip")
    with pytest.raises(RockisoError, match="not a valid .ssp"):
        read_scenario(bad)
    empty = tmp_path / "y.ssp"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "x")
    with pytest.raises(RockisoError, match="no SystemStructure.ssd"):
        read_scenario(empty)


def test_scenarios_dir_override(tmp_path, monkeypatch):
    monkeypatch.setenv("ROCKISO_SCENARIOS", str(tmp_path))
    assert scenarios_dir() == tmp_path
    monkeypatch.delenv("ROCKISO_SCENARIOS")
    assert (scenarios_dir() / DEFAULT_SCENARIO / SSD_NAME).is_file()
    assert os.path.isabs(scenarios_dir())


def test_scenarios_ship_with_a_non_editable_install(tmp_path):
    """setuptools' build_py (what a wheel holds) puts the scenarios inside the package, and
    scenarios_dir() finds them there when there is no repository checkout around."""
    import subprocess
    import warnings

    from setuptools.config.pyprojecttoml import apply_configuration
    from setuptools.dist import Distribution

    repo = Path(__file__).resolve().parent.parent
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(repo / "pyproject.toml", src)
    (src / "README.md").write_text("x")
    for d in ("rockiso", "models", "fmu_src", "scenarios"):
        shutil.copytree(repo / d, src / d, ignore=shutil.ignore_patterns("__pycache__"))
    lib = tmp_path / "lib"
    cwd = os.getcwd()
    try:
        os.chdir(src)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dist = Distribution()
            apply_configuration(dist, "pyproject.toml")
            dist.script_name = "setup.py"
            cmd = dist.get_command_obj("build_py")
            cmd.build_lib = str(lib)
            dist.run_command("build_py")
    finally:
        os.chdir(cwd)
    assert (lib / "rockiso" / "scenarios" / DEFAULT_SCENARIO / "resources" / "wave.ssv").is_file()
    code = ("import rockiso, rockiso.scenario as s; print(rockiso.__file__); "
            "print(s.scenarios_dir()); print(len(s.list_scenarios()))")
    env = {k: v for k, v in os.environ.items() if k != "ROCKISO_SCENARIOS"}
    env["PYTHONPATH"] = str(lib)
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          check=True)
    where, folder, count = proc.stdout.split()
    assert where.startswith(str(lib))
    assert Path(folder) == lib / "rockiso" / "scenarios"
    assert int(count) == len(list_scenarios())


def test_errors_in_an_ssp_name_the_archive_not_its_unpacked_copy(tmp_path, scenario_fmus):
    import tempfile

    folder = copy_scenario("paper-fig12", tmp_path)
    _edit(folder / SSD_NAME, "</ssd:System>", "</ssd:Sys>")
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(broken, "w") as z:
        for p in folder.rglob("*"):
            z.write(p, p.relative_to(folder))
    with pytest.raises(RockisoError) as exc:
        read_scenario(broken)
    assert str(exc.value).startswith(f"{broken}{os.sep}{SSD_NAME}: not well-formed")
    # a binding error (after unpacking) too
    ssp = write_ssp(prepare("paper-fig12", stop_time=1.0, fmus=scenario_fmus), tmp_path / "good.ssp")
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(ssp), ["isolator.theta=1"])
    assert tempfile.gettempdir() not in str(exc.value).replace(str(tmp_path), "")
    ssp2 = tmp_path / "unknown-variable.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(ssp2, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == SSD_NAME:
                data = data.replace(b'name="phi_measured"', b'name="phi_measure"')
            dst.writestr(info, data)
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(ssp2))
    assert str(exc.value).startswith(f"{ssp2}{os.sep}{SSD_NAME}: <ssd:Component name=\"sensor\">"), str(exc.value)


@pytest.mark.parametrize("text", INT32_OUTSIDE)
def test_an_integer_outside_32_bits_in_an_ssv_is_refused(text, tmp_path):
    # sensor.seed = 4294967297 ran as seed 1 (fmi2SetInteger takes a C int)
    folder = copy_scenario("sea-state-5", tmp_path)
    _edit(folder / "resources/sensor.ssv", '<ssv:Integer value="1"/>', f'<ssv:Integer value="{text}"/>')
    with pytest.raises(RockisoError) as exc:
        read_scenario(folder)
    msg = str(exc.value)
    assert "sensor.ssv" in msg and '<ssv:Parameter name="seed">' in msg and text in msg
    assert "-2147483648..2147483647" in msg and "32-bit" in msg


def test_the_edges_of_32_bits_pass():
    from rockiso.scenario import parse_value

    assert parse_value("Integer", "2147483647") == 2 ** 31 - 1
    assert parse_value("Integer", "-2147483648") == -2 ** 31


def test_units_and_conversions_are_written_back_valid_and_unchanged(tmp_path):
    from pathlib import Path

    import fmpy
    import xmlschema

    from rockiso.scenario import Unit, scenario_files

    folder = copy_scenario("paper-T3-A3", tmp_path)
    declare_conversions(folder)
    _edit(folder / SSD_NAME, '<ssd:Connector name="phi" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="phi" kind="input">\n            <ssc:Real unit="rad"/>')
    scn = read_scenario(folder)
    scn.units = {"deg": Unit("deg", (0, 0, 0, 0, 0, 0, 0, 1), 0.017453292519943295),
                 "rad": Unit("rad", (0, 0, 0, 0, 0, 0, 0, 1))}
    files = scenario_files(scn)
    schema = xmlschema.XMLSchema(str(Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"))
    out = tmp_path / "written"
    out.mkdir()
    for rel, data in files.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_bytes(data)
    schema.validate(str(out / SSD_NAME))
    again = read_scenario(out)
    assert again.connections == scn.connections and again.units == scn.units
    assert again.component("sensor").connector("phi").unit == "rad"
    assert [c.factor for c in again.connections[:3]] == [0.017453292519943295] * 3
    assert all(c.suppress_unit_conversion for c in again.connections[:3])
