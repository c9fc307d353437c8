"""OSP interface specification: each FMU's ``<Model>_OspModelDescription.xml`` validates against
the OSP-IS schema (osp-validator's OspModelDescription-1.0.1.xsd, vendored in tests/data/osp with
its licence) and groups its angles and rates by meaning; ``rockiso export --format osp`` writes an
``OspSystemStructure.xml`` folder (valid against libcosim's OspSystemStructure.xsd) that libcosim
runs (libcosimpy's ``CosimExecution.from_osp_config_file``, connecting the variable groups) with
the results of ``rockiso run`` (Jacobi, libcosim's algorithm) to 1e-12."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xmlschema
from fmpy import read_model_description
from lxml import etree

from cosim_helpers import fmu_env, rockiso_run, scenario_fmus  # noqa: F401
from rockiso.errors import RockisoError
from rockiso.osp import MD_NS, SYSTEM_NS, model_description_bytes, system_structure_bytes

SCHEMAS = Path(__file__).resolve().parent / "data" / "osp"
SCENARIO, STOP = "paper-T3-A15", 3.0
GROUPS = {  # what each FMU's description must say: variable -> (group, causality)
    "QzsIsolator": {"theta": ("AngularDisplacement", "input"), "theta_dot": ("AngularVelocity", "input"),
                    "theta_ddot": ("AngularAcceleration", "input"), "phi": ("AngularDisplacement", "output"),
                    "phi_dot": ("AngularVelocity", "output"), "phi_ddot": ("AngularAcceleration", "output"),
                    "psi": ("AngularDisplacement", "output")},
    "SeaWave": {"theta": ("AngularDisplacement", "output"), "theta_dot": ("AngularVelocity", "output"),
                "theta_ddot": ("AngularAcceleration", "output")},
    "TiltSensor": {"phi": ("AngularDisplacement", "input"), "phi_dot": ("AngularVelocity", "input"),
                   "phi_ddot": ("AngularAcceleration", "input"), "phi_measured": ("AngularDisplacement", "output")},
}
UNIT = {"AngularDisplacement": "rad", "AngularVelocity": "rad/s", "AngularAcceleration": "rad/s2"}


@pytest.mark.parametrize("name", sorted(GROUPS))
def test_each_fmus_osp_model_description_is_valid_and_groups_by_meaning(name, scenario_fmus, tmp_path):  # noqa: F811
    from rockiso.cli import main

    assert main(["build", "--out", str(tmp_path), name]) == 0
    path = tmp_path / f"{name}_OspModelDescription.xml"  # beside the FMU, where libcosim looks
    md = read_model_description(str(tmp_path / f"{name}.fmu"))
    assert path.read_bytes() == model_description_bytes(md)
    xmlschema.XMLSchema(str(SCHEMAS / "OspModelDescription-1.0.1.xsd")).validate(str(path))
    root = etree.parse(str(path)).getroot()
    got = {}
    causality = {v.name: v.causality for v in md.modelVariables}
    for group in root.find(f"{{{MD_NS}}}VariableGroups"):
        (var,) = group
        kind = etree.QName(group).localname
        assert var.get("unit") == UNIT[kind] and group.get("name") == var.get("ref")
        got[var.get("ref")] = (kind, causality[var.get("ref")])
    assert got == GROUPS[name]
    defined = {u.get("name"): dict(u[0].attrib) for u in root.find(f"{{{MD_NS}}}UnitDefinitions")}
    assert defined == {"rad": {"rad": "1"}, "rad/s": {"s": "-1", "rad": "1"}, "rad/s2": {"s": "-2", "rad": "1"}}


def test_osp_export_runs_in_libcosim_like_rockiso_run(fmu_env, tmp_path):  # noqa: F811
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    from rockiso.cli import main

    out = tmp_path / "osp export"
    assert main(["export", SCENARIO, "--format", "osp", "--stop-time", repr(STOP), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["OspSystemStructure.xml"] + [f"{m}{s}" for m in GROUPS for s in (".fmu", "_OspModelDescription.xml")])
    xmlschema.XMLSchema(str(SCHEMAS / "OspSystemStructure.xsd")).validate(str(out / "OspSystemStructure.xml"))
    root = etree.parse(str(out / "OspSystemStructure.xml")).getroot()
    grouped = root.findall(f"{{{SYSTEM_NS}}}Connections/{{{SYSTEM_NS}}}VariableGroupConnection")
    assert len(grouped) == 6  # every link of the scenario is a connection of two groups of one kind

    execution = CosimExecution.from_osp_config_file(str(out))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    names_ref, ref = rockiso_run(SCENARIO, tmp_path / "run", "jacobi", STOP)
    outputs = [n for n in names_ref[1:] if n.split(".")[0] in ("wave", "isolator", "sensor")]
    refs = {}
    for comp in ("wave", "isolator", "sensor"):
        idx = execution.slave_index_from_instance_name(comp)
        for v in execution.slave_variables(idx):
            refs[f"{comp}.{v.name.decode()}"] = (idx, v.reference)
    rows = []
    n = int(round(STOP / 0.01))
    for _ in range(n):
        assert execution.step(1)
        rows.append([observer.last_real_values(refs[o][0], [refs[o][1]])[0] for o in outputs])
    got = np.array(rows)
    want = ref[1:, [names_ref.index(o) for o in outputs]]
    err = np.abs(got - want).max(axis=0)
    assert (err <= 1e-12).all(), dict(zip(outputs, err))
    assert np.ptp(want[:, outputs.index("isolator.phi")]) > 1e-3  # it moved


def test_a_converting_connection_is_refused_for_osp(scenario_fmus):  # noqa: F811
    from dataclasses import replace

    from rockiso.run import prepare

    bound = prepare(SCENARIO, fmus=scenario_fmus)
    bound.scenario.connections = [replace(c, factor=2.0, transformed=True) if c.end_connector == "theta" else c
                                  for c in bound.scenario.connections]
    with pytest.raises(RockisoError, match=r"--format osp: connection wave.theta -> isolator.theta converts"):
        system_structure_bytes(bound)


# ------------------------------------------------------------------ names that become paths, folders not ours
def _fmu_with_model_name(src: Path, dest: Path, model_name: str) -> Path:
    """A copy of the FMU ``src`` whose modelDescription names its model ``model_name``."""
    import re
    import zipfile

    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dest, "w") as zo:
        for info in zi.infolist():
            data = zi.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'modelName="[^"]*"', b'modelName="' + model_name.encode() + b'"', data, count=1)
            zo.writestr(info, data)
    return dest


def _scenario_with_own_fmu(tmp_path: Path, scenario_fmus, model_name: str, as_ssp: bool) -> Path:
    """paper-T3-A3 whose wave is the user's own FMU file (a SeaWave whose modelName is
    ``model_name``), as a folder or as an .ssp carrying that FMU."""
    import shutil
    import zipfile

    from cosim_helpers import copy_scenario, edit_text
    from rockiso.scenario import SSD_NAME

    folder = copy_scenario("paper-T3-A3", tmp_path / "scen")
    edit_text(folder / SSD_NAME, 'source="resources/SeaWave.fmu"', 'source="resources/Own.fmu"')
    _fmu_with_model_name(scenario_fmus["SeaWave"], folder / "resources" / "Own.fmu", model_name)
    if not as_ssp:
        return folder
    archive = tmp_path / "own.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(folder).as_posix())
    with zipfile.ZipFile(archive, "a") as z:  # an archive carries every FMU it names
        for name in ("QzsIsolator", "TiltSensor"):
            z.write(scenario_fmus[name], f"resources/{name}.fmu")
    shutil.rmtree(folder)
    return archive


@pytest.mark.parametrize("as_ssp", [False, True], ids=["folder", "ssp"])
@pytest.mark.parametrize("model_name", ["../../../x/ESCAPED", "{tmp}/abs/ESCAPED", "a/b", ".."])
def test_an_fmus_model_name_never_leads_the_osp_export_outside_its_folder(model_name, as_ssp, fmu_env, scenario_fmus,  # noqa: F811
                                                                        tmp_path, capsys):
    from rockiso.cli import main

    model_name = model_name.replace("{tmp}", str(tmp_path))  # an absolute name
    scenario = _scenario_with_own_fmu(tmp_path, scenario_fmus, model_name, as_ssp)
    work = tmp_path / "a" / "b" / "c"
    work.mkdir(parents=True)
    (tmp_path / "a" / "x").mkdir()  # where ../../../x/ leads from the export's staging folder
    (tmp_path / "abs").mkdir()
    before = sorted(p for p in tmp_path.rglob("*"))
    code = main(["export", str(scenario), "--format", "osp", "--out", str(work / "d")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert repr(model_name) in err[0] and "not a file name" in err[0], err
    assert sorted(p for p in tmp_path.rglob("*")) == before  # nothing written anywhere, no leftovers


def test_an_fmu_whose_model_name_is_a_file_name_still_exports(fmu_env, scenario_fmus, tmp_path, capsys):  # noqa: F811
    from rockiso.cli import main

    scenario = _scenario_with_own_fmu(tmp_path, scenario_fmus, "My.Wave-2", as_ssp=True)
    assert main(["export", str(scenario), "--format", "osp", "--out", str(tmp_path / "d")]) == 0
    assert (tmp_path / "d" / "My.Wave-2_OspModelDescription.xml").is_file()


@pytest.mark.parametrize("files", [
    {"OspSystemStructure.xml": "<OspSystemStructure/>", "Other.fmu": "theirs"},  # another tool's export
    {"OspSystemStructure.xml": "<OspSystemStructure/>"},
    {"notes.txt": "keep me"},
])
def test_the_osp_export_replaces_only_a_folder_it_wrote(files, fmu_env, tmp_path, capsys):  # noqa: F811
    from rockiso.cli import main

    out = tmp_path / "osp"
    out.mkdir()
    for name, text in files.items():
        (out / name).write_text(text)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code = main(["export", SCENARIO, "--format", "osp", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and f"--out {out}" in err[0] and "rockiso replaces only its own" in err[0], err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["osp"]  # no staging folder left


def test_the_osp_export_replaces_its_own_folder_but_not_a_file_added_to_it(fmu_env, tmp_path, capsys):  # noqa: F811
    from rockiso.cli import main

    out = tmp_path / "osp"
    assert main(["export", SCENARIO, "--format", "osp", "--out", str(out)]) == 0
    assert main(["export", SCENARIO, "--format", "osp", "--out", str(out), "--stop-time", "2"]) == 0
    assert b"<EndTime>2.0</EndTime>" in (out / "OspSystemStructure.xml").read_bytes()
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["export", SCENARIO, "--format", "osp", "--out", str(out)]) == 2
    assert "holds other files than an OSP export (notes.txt)" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"
