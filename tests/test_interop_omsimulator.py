"""Exported scenarios open in OMSimulator as written: identifier names, OMSimulator's simulation
annotation beside the OSP one, and the scenario's own names kept for rockiso.

What OMSimulator needs, from its source (github OpenModelica/OMSimulator, src/OMSimulatorLib):
model, system and component names that match ``ComRef.cpp``'s ``re_ident`` (a letter, then letters,
digits, ``_``; older releases refuse ``-`` too: ``[NewModel] "sea-state-5" is not a valid ident``,
then an abort), and, on the system, an ``org.openmodelica`` annotation whose
``oms:SimulationInformation`` names the master (``Model::getSystemType`` reads the *first*
``ssc:Annotation`` of the system; without it ``[NewSystem] internal error``) and the step
(``SystemWC::importFromSSD_SimulationInformation``: ``oms:FixedStepMaster stepSize``).

OMSimulator itself is not on PyPI in a form that installs here: ``pip download --no-deps
OMSimulator`` gives an 8.9 kB sdist (3.0.0.post198) whose build downloads the binaries from
build.openmodelica.org, which does not resolve from this machine; building it from source takes
about 45 minutes. So the run in OMSimulator uses an ``OMSimulator`` executable the test finds
(``$ROCKISO_OMSIMULATOR`` or the first on PATH) and is skipped, saying so, where there is none.
The checks of the file itself always run.
"""
from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest
import xmlschema
from lxml import etree

from cosim_helpers import SCENARIOS, fmu_env, read_exported, rockiso_run, scenario_fmus  # noqa: F401
from rockiso.scenario import NS, read_scenario, scenarios_dir

OMS_IDENT = re.compile(r"[a-zA-Z][a-zA-Z0-9_]*\Z")  # ComRef.cpp's re_ident, without the "-" newer ones take
STOP = 3.0
TOL, TOL_EXTRAPOLATED = 1e-9, 5e-9  # isolator.phi_ddot: OMSimulator steps on t += h (measured 2.6e-9 on 60 s)


def _export(name: str, tmp_path: Path) -> tuple[Path, Path]:
    from rockiso.cli import main

    archive = tmp_path / f"{name}.ssp"
    assert main(["export", name, "--stop-time", repr(STOP), "--out", str(archive)]) == 0
    import zipfile
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(archive) as z:
        z.extractall(folder)
    return archive, folder


@pytest.mark.parametrize("name", SCENARIOS)
def test_export_has_identifier_names_and_omsimulators_annotation(name, fmu_env, tmp_path):  # noqa: F811
    archive, folder = _export(name, tmp_path)
    ssd = folder / "SystemStructure.ssd"
    xmlschema.XMLSchema(str(Path(fmpy.__file__).parent / "ssp" / "schema" /
                            "SystemStructureDescription.xsd")).validate(str(ssd))
    root = etree.parse(str(ssd)).getroot()
    system = root.find("ssd:System", NS)
    names = [root.get("name"), system.get("name")] + [c.get("name") for c in system.find("ssd:Elements", NS)]
    assert all(OMS_IDENT.match(n) for n in names), names
    assert root.get("name") == system.get("name") == name.replace("-", "_")
    # the first annotation of the system is OMSimulator's, with OMSimulator's own prefixes
    first = system.find("ssd:Annotations", NS)[0]
    assert first.tag == f"{{{NS['ssc']}}}Annotation" and first.get("type") == "org.openmodelica"
    master = first.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
    assert master is not None and master.prefix == "oms" and master.get("description") == "oms-ma"
    # ... and its step is the OSP annotation's, the scenario's
    osp = root.find(".//osp:FixedStepAlgorithm", NS)
    assert float(master.get("stepSize")) == float(osp.get("baseStepSize")) == read_exported(folder)["step"]
    assert float(master.get("stepSize")) == read_scenario(scenarios_dir() / name).step_size
    # read back by rockiso: the scenario's own name, components and values
    back, own = read_scenario(archive), read_scenario(scenarios_dir() / name)
    assert back.name == name
    assert [c.name for c in back.components] == [c.name for c in own.components]
    assert [str(c) for c in back.connections] == [str(c) for c in own.connections]
    assert {c.name: c.parameters for c in back.components} == {c.name: c.parameters for c in own.components}


def test_component_names_that_are_not_identifiers_round_trip(tmp_path, scenario_fmus):  # noqa: F811
    """A scenario of one's own with names OMSimulator refuses: the export renames them (distinct,
    connections and parameter files following), and rockiso reads the own names back."""
    from rockiso.binding import bind
    from rockiso.export import write_ssp
    from rockiso.scenario import write_scenario

    scn = read_scenario(scenarios_dir() / "paper-T3-A15").copy()
    scn.name = "3 d-test é"
    new = {"wave": "sea-wave", "isolator": "iso lator", "sensor": "sea_wave"}  # "sea_wave" is taken
    for comp in scn.components:
        comp.parameter_file = None
        comp.name = new[comp.name]
    from dataclasses import replace
    scn.connections = [replace(c, start_element=new[c.start_element], end_element=new[c.end_element])
                       for c in scn.connections]
    folder = write_scenario(scn, tmp_path / "own")
    bound = bind(read_scenario(folder), fmus=scenario_fmus)
    out = write_ssp(bound, tmp_path / "own.ssp")
    import zipfile
    with zipfile.ZipFile(out) as z:
        z.extractall(tmp_path / "x")
    root = etree.parse(str(tmp_path / "x" / "SystemStructure.ssd")).getroot()
    system = root.find("ssd:System", NS)
    exported = [c.get("name") for c in system.find("ssd:Elements", NS)]
    assert all(OMS_IDENT.match(n) for n in exported + [root.get("name")]), exported
    assert len({n.lower() for n in exported}) == 3 and "sea_wave" in exported
    assert root.get("name") == "x3_d_test__"
    ends = {c.get(k) for c in system.iterfind("ssd:Connections/ssd:Connection", NS)
            for k in ("startElement", "endElement")}
    assert ends == set(exported)
    back = read_scenario(out)
    assert back.name == "3 d-test é"
    assert [c.name for c in back.components] == ["sea-wave", "iso lator", "sea_wave"]
    assert {str(c) for c in back.connections} == {str(c) for c in scn.connections}
    assert back.component("iso lator").parameters == read_scenario(scenarios_dir() / "paper-T3-A15").component("isolator").parameters


# ------------------------------------------------------------------ OMSimulator itself, where present
def _omsimulator() -> str | None:
    given = os.environ.get("ROCKISO_OMSIMULATOR")
    if given:
        if not (Path(given).is_file() and os.access(given, os.X_OK)):
            pytest.fail(f"ROCKISO_OMSIMULATOR={given}: not an executable file")
        return given
    return shutil.which("OMSimulator")


@pytest.mark.parametrize("name", SCENARIOS)
def test_omsimulator_runs_the_export_as_written(name, fmu_env, tmp_path):  # noqa: F811
    tool = _omsimulator()
    if tool is None:
        pytest.skip("no OMSimulator here (set ROCKISO_OMSIMULATOR or put OMSimulator on PATH): its PyPI "
                    "package downloads binaries from build.openmodelica.org at install, unreachable here")
    archive, folder = _export(name, tmp_path)
    result = tmp_path / "oms.csv"
    proc = subprocess.run([tool, f"--resultFile={result}", f"--stopTime={STOP!r}", str(archive)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0 and result.is_file(), (proc.stdout + proc.stderr)[-3000:]
    with open(result, newline="") as f:
        header = next(csv.reader(f))
    rows = np.loadtxt(result, delimiter=",", skiprows=1, ndmin=2)
    outputs = read_exported(folder)["outputs"]
    names_ref, ref = rockiso_run(name, tmp_path / "run", "jacobi", STOP)
    # OMSimulator names a signal model.system.component.variable; it may repeat a time (events)
    cols = [next(i for i, h in enumerate(header) if h.endswith("." + e)) for e in outputs]
    picked = [np.flatnonzero(np.abs(rows[:, 0] - t) < 1e-9)[-1] for t in ref[:, 0]]
    got = rows[picked][:, cols]
    want = ref[:, [names_ref.index(e) for e in outputs]]
    tol = np.array([TOL_EXTRAPOLATED if e == "isolator.phi_ddot" else TOL for e in outputs])
    err = np.abs(got - want).max(axis=0)
    assert (err <= tol).all(), dict(zip(outputs, err))
    assert np.ptp(want[:, outputs.index("isolator.phi")]) > 1e-4  # it moved
