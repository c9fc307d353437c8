"""Fixtures and helpers shared by the scenario, engine and ``rockiso run`` tests.

The FMUs come from the session fixture ``built_fmus`` (tests/conftest.py): real pythonfmu builds of
``fmu_src/``, run by fmpy and libcosim. Import the fixtures into a test module with
``from cosim_helpers import scenario_fmus, fmu_env  # noqa: F401``.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rockiso.scenario import SSD_NAME, scenarios_dir

MODELS = ("SeaWave", "QzsIsolator", "TiltSensor")
SCENARIOS = ("paper-T12-A15", "paper-T12-A3", "paper-T3-A15", "paper-T3-A3", "paper-fig12",
             "sea-state-3", "sea-state-4", "sea-state-5", "sea-state-5-bare", "sea-state-6", "sea-state-7", "chirp",
             "sea-state-5-barge")


@pytest.fixture(scope="session")
def scenario_fmus(built_fmus):
    """{modelIdentifier: path} with the three FMUs every scenario uses."""
    missing = [m for m in MODELS if m not in built_fmus]
    if missing:
        pytest.fail(f"fmu_src/ does not build {', '.join(missing)} yet: the scenarios need them")
    return {m: Path(built_fmus[m]) for m in MODELS}


@pytest.fixture
def fmu_env(scenario_fmus, monkeypatch):
    """Point ``rockiso run``'s FMU lookup at the session's build (no rebuild in the CLI tests)."""
    folder = Path(next(iter(scenario_fmus.values()))).parent
    monkeypatch.setenv("ROCKISO_FMU_DIR", str(folder))
    return folder


def copy_scenario(name: str, dest: Path) -> Path:
    """A writable copy of a committed scenario folder (for the malformed-scenario tests)."""
    target = dest / name
    shutil.copytree(scenarios_dir() / name, target)
    assert (target / SSD_NAME).is_file()
    return target


# ------------------------------------------------------------------ exported scenarios (SSP)
SSD_NS = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV_NS = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
OSP_STEP = ".//{http://opensimulationplatform.com/SSP/OSPAnnotations}FixedStepAlgorithm"
SSV_VALUE = {"Real": float, "Integer": int, "Boolean": lambda v: v == "true", "String": str}


def export_scenario(name: str, dest: Path) -> tuple[Path, Path]:
    """``rockiso export NAME`` (the FMUs of ``fmu_env``) into ``dest``: (the .ssp, its unpacked
    folder)."""
    import zipfile

    from rockiso.cli import main

    archive = dest / f"{name}.ssp"
    assert main(["export", name, "--out", str(archive)]) == 0
    folder = dest / f"{name}-ssp"
    with zipfile.ZipFile(archive) as z:
        z.extractall(folder)
    return archive, folder


def read_exported(folder: Path) -> dict:
    """What another tool takes from an unpacked SSP, read with nothing but the standard:

    ``components``  {name: FMU path}, in the SSD's order (the dependency order of the scenarios)
    ``parameters``  {name: [(parameter, SSP type "Real"|"Integer"|"Boolean", value)]}, from the .ssv
    ``connections`` [(start element, start connector, end element, end connector)]
    ``outputs``     ["component.output"], every output connector
    ``step``        the OSP fixed-step annotation's base step [s]
    """
    from xml.etree import ElementTree

    root = ElementTree.parse(folder / "SystemStructure.ssd").getroot()
    system = root.find(f"{SSD_NS}System")
    out = {"components": {}, "parameters": {}, "outputs": [],
           "step": float(root.find(OSP_STEP).get("baseStepSize"))}
    for comp in system.find(f"{SSD_NS}Elements"):
        name = comp.get("name")
        out["components"][name] = folder / comp.get("source")
        params = out["parameters"][name] = []
        for binding in comp.iter(f"{SSD_NS}ParameterBinding"):
            ssv = ElementTree.parse(folder / binding.get("source")).getroot()
            for p in ssv.iter(f"{SSV_NS}Parameter"):
                kind = p[0].tag.split("}")[1]
                params.append((p.get("name"), kind, SSV_VALUE[kind](p[0].get("value"))))
        out["outputs"] += [f"{name}.{c.get('name')}" for c in comp.iter(f"{SSD_NS}Connector")
                           if c.get("kind") == "output"]
    out["connections"] = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                           c.get("endConnector")) for c in system.find(f"{SSD_NS}Connections")]
    return out


def rockiso_run(scenario: str, out: Path, algorithm: str, stop: float,
                overrides: dict | None = None) -> tuple[list[str], "np.ndarray"]:
    """``rockiso run`` (the FMUs of ``fmu_env``): the results' column names and rows."""
    import csv

    import numpy as np

    from rockiso.cli import main

    sets = [a for k, v in (overrides or {}).items() for a in ("--set", f"{k}={v}")]
    assert main(["run", scenario, "--stop-time", repr(stop), f"--{algorithm}", "--out", str(out),
                 *sets]) == 0
    with open(out / "results.csv", newline="") as f:
        names = next(csv.reader(f))
    return names, np.loadtxt(out / "results.csv", delimiter=",", skiprows=1, ndmin=2)


# ------------------------------------------------------------------ scenarios edited to be wrong
# (the binding, scenario, engine and run tests share them)

def edit_text(path, old, new):
    """Replace the first ``old`` in the file ``path`` by ``new`` (which must be there)."""
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))


def read_scenario_named(name):
    """A committed scenario by name, as ``rockiso run NAME`` finds it."""
    from rockiso.run import load

    return load(name)


def seawave_in_degrees(src, dest):
    """SeaWave.fmu whose modelDescription says its outputs are in deg, deg/s, deg/s2: a third-party
    FMU in other units (the binary is unchanged; only what it declares)."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                for old, new in (('description="deck rocking angle" causality="output" variability="continuous" '
                                  'initial="calculated">\n\t\t\t<Real unit="rad"/>',
                                  'description="deck rocking angle" causality="output" variability="continuous" '
                                  'initial="calculated">\n\t\t\t<Real unit="deg"/>'),
                                 ('<Real unit="rad/s"/>', '<Real unit="deg/s"/>'),
                                 ('<Real unit="rad/s2"/>', '<Real unit="deg/s2"/>'),
                                 ("<UnitDefinitions>", '<UnitDefinitions>\n\t\t<Unit name="deg">\n\t\t\t'
                                  '<BaseUnit rad="1" factor="0.017453292519943295"/>\n\t\t</Unit>\n\t\t'
                                  '<Unit name="deg/s">\n\t\t\t<BaseUnit s="-1" rad="1" '
                                  'factor="0.017453292519943295"/>\n\t\t</Unit>\n\t\t<Unit name="deg/s2">'
                                  '\n\t\t\t<BaseUnit s="-2" rad="1" factor="0.017453292519943295"/>\n\t\t'
                                  '</Unit>')):
                    assert old in text, old
                    text = text.replace(old, new, 1)
                data = text.encode()
            zout.writestr(item, data)
    return dest


#: integers a C int cannot hold
INT32_OUTSIDE = ["4294967297", "2147483648", "-2147483649", "99999999999999999999"]


@pytest.fixture
def degree_fmus(scenario_fmus, tmp_path):
    return {**scenario_fmus, "SeaWave": seawave_in_degrees(scenario_fmus["SeaWave"], tmp_path / "SeaWave.fmu")}


WAVE_LINKS = [("theta", "deg", "rad"), ("theta_dot", "deg/s", "rad/s"), ("theta_ddot", "deg/s2", "rad/s2")]


def declare_conversions(folder, factor="0.017453292519943295", suppress=True):
    """The wave -> isolator connections of ``folder`` with a declared deg -> rad LinearTransformation."""
    for name, _, _ in WAVE_LINKS:
        edit_text(folder / SSD_NAME, f'<ssd:Connection startElement="wave" startConnector="{name}" '
                                 f'endElement="isolator" endConnector="{name}"/>',
              f'<ssd:Connection startElement="wave" startConnector="{name}" endElement="isolator" '
              f'endConnector="{name}"{" suppressUnitConversion=" + chr(34) + "true" + chr(34) if suppress else ""}>'
              f'<ssc:LinearTransformation factor="{factor}" offset="0"/></ssd:Connection>')


PROBE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class RockisoTestProbe(Fmi2Slave):
    """A third-party FMU without rockiso's guard: y = 0.01 until t_bad, then NaN, with status OK."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.01
        self.t_bad = 0.05
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("t_bad", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))

    def do_step(self, t, h):
        self.y = float("nan") if t + h > self.t_bad + 1e-12 else 0.01
        return True
'''


@pytest.fixture(scope="module")
def probe_fmu(tmp_path_factory):
    import subprocess
    import sys

    folder = tmp_path_factory.mktemp("probe")
    script = folder / "rockiso_test_probe.py"
    script.write_text(PROBE)
    # in a child process, as rockiso.build does: in this one, 'pythonfmu' may be the copy an FMU's
    # resources put on sys.path, which has no binaries to package
    subprocess.run([sys.executable, "-c", "import sys; from pythonfmu.builder import FmuBuilder; "
                    "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])", str(script), str(folder)],
                   check=True, capture_output=True)
    return folder / "RockisoTestProbe.fmu"


def with_probe(tmp_path, connected: bool):
    """paper-T3-A3 with the probe FMU beside it (``connected``: the probe's y feeds the sensor's phi)."""
    folder = copy_scenario("paper-T3-A3", tmp_path)
    edit_text(folder / SSD_NAME, "</ssd:Elements>",
          '<ssd:Component name="probe" type="application/x-fmu-sharedlibrary" '
          'source="resources/RockisoTestProbe.fmu"><ssd:Connectors><ssd:Connector name="y" kind="output">'
          '<ssc:Real/></ssd:Connector></ssd:Connectors></ssd:Component></ssd:Elements>')
    if connected:
        edit_text(folder / SSD_NAME, 'startElement="isolator" startConnector="phi" endElement="sensor"',
              'startElement="probe" startConnector="y" endElement="sensor"')
    return folder


def sweep(scenario, axes, *, mode="grid", metric=None, stop_time=None, step=None, sets=(), fmu_dir=None,
          on_event=None, **batch):
    """rockiso.sweep.run_sweep of ``scenario`` prepared with the experiment, the sets and the FMUs
    given; the other keywords are its BatchOptions (``on_event``: the events callback)."""
    from rockiso.run import prepare
    from rockiso.sweep import BatchOptions, run_sweep

    bound = prepare(scenario, stop_time=stop_time, step=step, sets=list(sets), fmu_dir=fmu_dir)
    return run_sweep(bound, axes, mode=mode, metric=metric, options=BatchOptions(events=on_event, **batch))
