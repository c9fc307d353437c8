"""Every result set records what produced it (rockiso.provenance): the command line, the scenario
(name, the template it was copied from, path, content hashes), every effective parameter of every
component after --set (against the FMUs' own modelDescriptions), what the isolator derives, the
seeds, the version and each FMU's GUID; in run's summary.json and in the sweep and assess JSON."""
from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from fmpy import read_model_description

from rockiso import __version__
from rockiso.cli import main
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.scenario import parse_value, scenarios_dir

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401

BARGE = scenarios_dir() / "sea-state-5-barge" / "resources" / "roll_rao.csv"


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_summary_json_lists_every_effective_parameter(tmp_path, monkeypatch, fmu_env):
    case = tmp_path / "my-ship"
    shutil.copytree(scenarios_dir() / "sea-state-5", case)
    shutil.copy(BARGE, tmp_path / "ship_rao.csv")
    monkeypatch.chdir(tmp_path)
    argv = ["run", "my-ship", "--stop-time", "2", "--rao", "ship_rao.csv", "--set", "isolator.m0=200",
            "--set", "isolator.Iz0=2.1", "--out", "out"]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["scenario"] == "my-ship"  # the case, not the template
    prov = summary["provenance"]
    assert prov["command_line"] == ["rockiso", *argv]
    assert prov["rockiso"] == __version__ and prov["working_folder"] == str(tmp_path)
    scn = prov["scenario"]
    assert scn["name"] == "my-ship" and scn["template"] == "sea-state-5" and scn["path"] == "my-ship"
    for rel in ("SystemStructure.ssd", "resources/isolator.ssv", "resources/wave.ssv"):
        assert scn["files"][rel] == _sha(case / rel)
    assert scn["files"]["resources/ship_rao.csv"] == _sha(BARGE)
    assert scn["data"]["ship_rao.csv"]["file"] == "ship_rao.csv"
    assert scn["data"]["ship_rao.csv"]["sha256"] == _sha(BARGE)
    assert prov["sets"] == ["isolator.m0=200", "isolator.Iz0=2.1"]
    assert prov["seeds"] == {"wave.seed": 5, "sensor.seed": 1}
    assert prov["experiment"] == {"start_time": 0.0, "stop_time": 2.0, "step_size": 0.01}
    for name, comp in prov["components"].items():
        md = read_model_description(comp["fmu"])
        assert comp["guid"] == md.guid and comp["fmu_sha256"] == _sha(comp["fmu"])
        params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
        assert set(comp["parameters"]) == set(params), name  # every parameter the FMU has
        for pname, v in params.items():
            if pname not in comp["set_by"]:  # the FMU's own start value
                assert comp["parameters"][pname] == parse_value(v.type, str(v.start)), (name, pname)
    iso = prov["components"]["isolator"]
    assert iso["parameters"]["m0"] == 200.0 and iso["set_by"]["m0"] == "--set isolator.m0=200"
    assert iso["parameters"]["dh"] == 1e-4 and "isolator.ssv" in iso["set_by"]["dh"]
    ref = IsolatorParameters(m0=200.0, Iz0=2.1, dh=1e-4, c_t=iso["parameters"]["c_t"])
    assert iso["derived"]["h"] == ref.h and iso["derived"]["I_phi"] == ref.I_phi
    assert iso["derived"]["h_c"] == pytest.approx(ref.h - 1e-4, abs=1e-15)
    wave = prov["components"]["wave"]
    assert wave["parameters"]["rao_file"] == "ship_rao.csv" and wave["parameters"]["roll_model"] == 2
    assert wave["set_by"]["rao_file"] == "--rao ship_rao.csv"


def test_the_content_hash_follows_the_files(tmp_path, fmu_env):
    case = tmp_path / "c"
    shutil.copytree(scenarios_dir() / "sea-state-5", case)
    assert main(["run", str(case), "--stop-time", "1", "--out", str(tmp_path / "a")]) == 0
    ssv = case / "resources" / "isolator.ssv"
    ssv.write_text(ssv.read_text().replace('value="0.003"', 'value="0.004"'))
    assert main(["run", str(case), "--stop-time", "1", "--out", str(tmp_path / "b")]) == 0
    a, b = (json.loads((tmp_path / x / "summary.json").read_text())["provenance"]["scenario"] for x in "ab")
    assert a["sha256"] != b["sha256"] and a["files"]["SystemStructure.ssd"] == b["files"]["SystemStructure.ssd"]


def test_sweep_and_assess_json_carry_it(tmp_path, fmu_env):
    assert main(["sweep", "sea-state-5", "--param", "isolator.k=190,200", "--stop-time", "2",
                 "--workers", "2", "--out", str(tmp_path / "s")]) == 0
    prov = json.loads((tmp_path / "s" / "sweep.json").read_text())["provenance"]
    assert prov["command_line"][:2] == ["rockiso", "sweep"] and "isolator" in prov["components"]
    assert main(["assess", "sea-state-5", "--duration", "20", "--seeds", "2", "--workers", "2",
                 "--set", "isolator.c_t=0.01", "--out", str(tmp_path / "a")]) == 0
    prov = json.loads((tmp_path / "a" / "assess.json").read_text())["provenance"]
    assert prov["seeds"] == [5, 6] and prov["sets"] == ["isolator.c_t=0.01"]
    assert prov["components"]["isolator"]["parameters"]["c_t"] == 0.01
    assert prov["experiment"]["stop_time"] == 20.0 and prov["experiment"]["step_size"] == 0.1
