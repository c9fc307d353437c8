"""Numbers are read as XML Schema says (xs:double, xs:int), in .ssv files, ``--set``,
sweep ``--param`` values and every numeric option alike.

Python's float() and int() take ``1_000``, Arabic-Indic digits (``٢٠٠``), full-width digits and
surrounding Unicode spaces; XML Schema and SSP do not (digits are [0-9], whitespace is XML's four).
The reference is the lexical space of XML Schema 1.0 part 2, 3.2.5 (double) and 3.3.17 (int).
"""
from __future__ import annotations

import subprocess
import sys

import pytest

from rockiso.errors import RockisoError
from rockiso.scenario.values import parse_value

NOT_DOUBLES = ["1_000", "1_50", "٢٠٠", "１２", "1e", "e3", "+-1", "0x10", "1.2.3", ".", "", " ",
               "1,5", "infinity", "INF", "-INF", "NaN", "nan", "1e999", "\u00a012", "12\u2003",
               "1 000", "--1", "1d3"]
DOUBLES = {"12": 12.0, "-0": -0.0, "+1.5": 1.5, ".5": 0.5, "5.": 5.0, "1E3": 1000.0, "1e-3": 1e-3,
           "-1.25e+2": -125.0, " 7 ": 7.0, "\t8\n": 8.0, "0001.0": 1.0}
NOT_INTS = ["1_000", "٢", "１", "1.0", "1e3", "", "+", "0x1", "2147483648", "-2147483649", "\u00a01"]
INTS = {"0": 0, "+5": 5, "-0": 0, " 42 ": 42, "2147483647": 2 ** 31 - 1, "-2147483648": -2 ** 31,
        "007": 7}


@pytest.mark.parametrize("text", NOT_DOUBLES)
def test_what_xs_double_refuses_is_refused(text):
    with pytest.raises(ValueError):
        parse_value("Real", text)


@pytest.mark.parametrize("text, value", DOUBLES.items())
def test_what_xs_double_reads_is_read(text, value):
    got = parse_value("Real", text)
    assert got == value and str(got) == str(value)  # -0.0 stays -0.0


@pytest.mark.parametrize("text", NOT_INTS)
def test_what_xs_int_refuses_is_refused(text):
    with pytest.raises(ValueError):
        parse_value("Integer", text)


@pytest.mark.parametrize("text, value", INTS.items())
def test_what_xs_int_reads_is_read(text, value):
    assert parse_value("Integer", text) == value


def rockiso(*args, **kw):
    return subprocess.run([sys.executable, "-m", "rockiso", *args], capture_output=True, text=True,
                          timeout=300, **kw)


@pytest.mark.parametrize("args, name", [
    (["run", "paper-T3-A3", "--set", "isolator.k=1_50", "--stop-time", "0.1"], "isolator.k"),
    (["run", "paper-T3-A3", "--set", "isolator.k=٢٠٠", "--stop-time", "0.1"], "isolator.k"),
    (["statics", "--k", "1_000"], "--k"),
    (["statics", "--phi", "٠.١"], "--phi"),
    (["simulate", "--period", "1_2", "--amplitude", "3"], "--period"),
    (["paper", "--periods", "4_0"], "--periods"),
    (["frf", "--amplitude", "3", "--points", "1_0"], "--points"),
])
def test_the_command_line_refuses_them_in_one_line(args, name, tmp_path):
    r = rockiso(*args, "--out", str(tmp_path / "o")) if args[0] in ("run", "paper", "frf") else rockiso(*args)
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) <= 3 and name in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def test_an_ssv_value_with_an_underscore_or_foreign_digits_is_refused(tmp_path):
    import re
    import shutil
    from pathlib import Path

    from rockiso.scenario import read_scenario

    scenarios_dir = Path(__file__).parent.parent / "scenarios"

    for bad in ("1_000", "٢٠٠"):
        folder = tmp_path / bad.encode("unicode_escape").decode().replace("\\", "u")
        shutil.copytree(scenarios_dir / "paper-T3-A3", folder)
        ssv = folder / "resources" / "isolator.ssv"
        text = ssv.read_text()
        new, n = re.subn(r'(<ssv:Real value=")[^"]+(")', lambda m: m.group(1) + bad + m.group(2), text, count=1)
        assert n == 1
        ssv.write_text(new, encoding="utf-8")
        with pytest.raises(RockisoError, match="k.*(not a finite number|xs:double)"):
            read_scenario(folder)


# ----------------------------------------------------------------------------- sweep --param
@pytest.mark.parametrize("text", ["isolator.k=1,,2", "isolator.k=1,2,", "isolator.k=,1", "isolator.k=1, ,2",
                                  "isolator.k=1:2:1_0", "isolator.k=1:2:٣", "isolator.k=1_0:2:3"])
def test_a_sweep_axis_with_an_empty_or_non_standard_value_is_an_error(text):
    from rockiso.sweep import parse_axis

    with pytest.raises(RockisoError, match="--param"):
        parse_axis(text)


def test_a_sweep_of_unbounded_size_is_refused_up_front_with_the_count_and_the_limit():
    from rockiso.sweep import MAX_CASES, make_cases, parse_axis

    with pytest.raises(RockisoError, match=r"1000000000 .*at most %d" % MAX_CASES):
        parse_axis("isolator.k=1:2:1000000000")
    axes = [parse_axis("isolator.k=1:2:1000"), parse_axis("isolator.c=1:2:1000")]
    with pytest.raises(RockisoError, match=r"1000000 cases.*at most %d" % MAX_CASES):
        make_cases(axes)
    assert len(make_cases([parse_axis("isolator.k=1:2:10"), parse_axis("isolator.c=1:2:10")])) == 100


# ----------------------------------------------------------------------------- one reader everywhere
def test_the_scenario_package_reads_numbers_with_the_models_reader():
    """One xs:double/xs:int reader: the .ssv values, --set and the options use the very functions
    the models (and so the FMUs and the RAO tables) use."""
    from rockiso.models import xsd_numbers
    from rockiso.scenario import values

    assert values.parse_double is xsd_numbers.parse_double
    assert values.parse_int is xsd_numbers.parse_int


@pytest.mark.parametrize("text", ["9" * 5000, "1" + "0" * 2000 + "e-1990"])
def test_a_number_thousands_of_digits_long_is_refused_before_it_is_converted(text):
    from rockiso.models.xsd_numbers import parse_double, parse_int

    with pytest.raises(ValueError):
        parse_double(text)
    with pytest.raises(ValueError):
        parse_int(text)


def _every_option_action():
    import argparse

    from rockiso.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command, p in sub.choices.items():
        for action in p._actions:
            yield command, action


def test_no_option_reads_its_number_with_pythons_int_or_float():
    """int("٣") is 3 and float("９０") is 90.0: an option typed int or float takes what no SSP tool
    reads as a number. Every numeric option goes through the xs reader (cli.params)."""
    bare = [(c, a.option_strings[-1]) for c, a in _every_option_action() if a.type in (int, float, complex)]
    assert bare == []


@pytest.mark.parametrize("command", ["run", "export", "build"])
@pytest.mark.parametrize("value", ["٣", "３", "3_0", "\u00a03"])
def test_fmi_with_foreign_digits_is_refused(command, value, tmp_path):
    args = {"run": ["paper-T3-A3", "--stop-time", "0.1", "--out", str(tmp_path / "o")],
            "export": ["paper-T3-A3", "--out", str(tmp_path / "o.ssp")],
            "build": ["--out", str(tmp_path / "o")]}[command]
    from rockiso.cli import main

    with pytest.raises(SystemExit) as exc:
        main([command, *args, "--fmi", value])
    assert exc.value.code == 2
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("text", ["٣h", "３h", "1_0h", "\u00a03h", "3h\u2003", "1e999s", "nan", "inf h"])
def test_a_duration_with_non_standard_digits_is_refused(text):
    from rockiso.analysis.assess import parse_duration

    with pytest.raises(RockisoError, match="--duration"):
        parse_duration(text)
    assert parse_duration(" 3h\n") == 10800.0 and parse_duration("1.5e1min") == 900.0


@pytest.mark.parametrize("attribute, bad", [('stopTime="60.0"', 'stopTime="6_0"'),
                                            ('stopTime="60.0"', 'stopTime="٦٠"'),
                                            ('baseStepSize="0.01"', 'baseStepSize="0.0１"')])
def test_an_ssd_attribute_with_non_standard_digits_is_refused(attribute, bad, tmp_path):
    import shutil

    from rockiso.scenario import read_scenario, scenarios_dir

    folder = tmp_path / "s"
    shutil.copytree(scenarios_dir() / "paper-T3-A3", folder)
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    assert attribute in text
    ssd.write_text(text.replace(attribute, bad, 1), encoding="utf-8")
    with pytest.raises(RockisoError, match="xs:double"):
        read_scenario(folder)


def test_a_unit_exponent_with_foreign_digits_is_refused(tmp_path):
    import re
    import shutil

    from rockiso.scenario import BASE_UNITS, read_scenario, scenarios_dir

    folder = tmp_path / "s"
    shutil.copytree(scenarios_dir() / "paper-T3-A3", folder)
    ssd = folder / "SystemStructure.ssd"
    text, n = re.subn(r"(</ssd:System>)", r'\1<ssd:Units><ssc:Unit name="rad/s"><ssc:BaseUnit s="-١"/>'
                      r"</ssc:Unit></ssd:Units>", ssd.read_text(), count=1)
    assert n == 1
    ssd.write_text(text, encoding="utf-8")
    ok = text.replace('s="-١"', 's="-1"')
    with pytest.raises(RockisoError, match="not an integer exponent"):
        read_scenario(folder)
    ssd.write_text(ok, encoding="utf-8")
    assert read_scenario(folder).units["rad/s"].exponents[BASE_UNITS.index("s")] == -1


@pytest.mark.parametrize("value", ["١G", "１G", "1_000", "\u0661\u0660k"])
def test_the_unpacked_bytes_limit_takes_ascii_digits_only(value, monkeypatch):
    from rockiso.scenario.archive import MAX_UNPACKED_ENV, max_unpacked_bytes

    monkeypatch.setenv(MAX_UNPACKED_ENV, value)
    with pytest.raises(RockisoError, match=MAX_UNPACKED_ENV):
        max_unpacked_bytes()
    monkeypatch.setenv(MAX_UNPACKED_ENV, "1G")
    assert max_unpacked_bytes() == 2 ** 30


@pytest.mark.parametrize("value", ["1_0e-4", "١e-4", "１e-4"])
def test_a_design_axis_value_with_non_standard_digits_is_refused_before_any_work(value, tmp_path, capsys):
    from rockiso.cli import main

    out = tmp_path / "d"
    code = main(["design", "--vary", f"isolator.dh=0,{value}", "--duration", "20", "--seeds", "1",
                 "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--vary" in err[0] and "xs:double" in err[0], err
    assert not out.exists()


def test_a_zipped_sweep_is_bounded_like_a_grid():
    """--zip had no case limit: two axes of 100,001 listed values each were 100,001 cases."""
    from rockiso.sweep import MAX_CASES, make_cases, parse_axis

    values = ",".join(str(i) for i in range(MAX_CASES + 1))
    axes = [parse_axis(f"isolator.k={values}"), parse_axis(f"isolator.c={values}")]
    with pytest.raises(RockisoError, match=r"--zip: %d cases .*at most %d" % (MAX_CASES + 1, MAX_CASES)):
        make_cases(axes, "zip")
    assert len(make_cases([parse_axis("isolator.k=1,2,3"), parse_axis("isolator.c=4,5,6")], "zip")) == 3
