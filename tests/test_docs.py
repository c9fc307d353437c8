"""Generated documentation stays current: the FMU readmes' variable tables, the CLI help's defaults."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from rockiso import docgen
from rockiso.models.qzs_params import IsolatorParameters

ROOT = Path(__file__).resolve().parents[1]


def test_every_readme_variable_table_is_current():
    assert docgen.stale_readmes() == []


@pytest.mark.parametrize("name", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_the_table_lists_every_variable_of_the_built_fmu(built_fmus, name):
    """The table is the FMU's own: every variable of the modelDescription, with its unit and min."""
    from fmpy import read_model_description

    md = read_model_description(str(built_fmus[name]))
    table = docgen.variable_table(name)
    rows = {line.split("|")[1].strip(): line for line in table.splitlines()[2:]}
    assert set(rows) == {v.name for v in md.modelVariables}
    for v in md.modelVariables:
        cells = [c.strip() for c in rows[v.name].split("|")[1:-1]]
        assert cells[1] == v.causality and cells[2] == v.type
        assert cells[3] == (v.unit or ""), v.name
        if v.min is not None:
            assert re.search(rf"{re.escape(format(float(v.min), 'g'))}", cells[5]), (v.name, cells[5])


def test_a_changed_default_makes_the_readme_stale(tmp_path, monkeypatch):
    """The check can fail: a copy of fmu_src/ whose slave declares another default is stale."""
    import shutil

    from rockiso import build

    src = tmp_path / "fmu_src"
    shutil.copytree(ROOT / "fmu_src", src, ignore=shutil.ignore_patterns("__pycache__"))
    slave = src / "TiltSensor" / "rockiso_tilt_sensor.py"
    text = slave.read_text()
    assert 'self.declare_input("phi", 0.0,' in text
    slave.write_text(text.replace('self.declare_input("phi", 0.0,', 'self.declare_input("phi", 0.25,'))
    monkeypatch.setattr(build, "fmu_src_dir", lambda: src)
    assert docgen.stale_readmes() == [src / "TiltSensor" / "readme.md"]
    assert "| phi | input | Real | rad | 0.25 (14.32 deg) |" in docgen.variable_table("TiltSensor")


def test_cli_help_states_the_dataclass_defaults(capsys):
    from rockiso.cli import main

    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    p = IsolatorParameters()
    assert f"(default {p.k:g})" in text and f"(default {p.c:g})" in text
    assert f"derived: {p.h:.6g}" in text
