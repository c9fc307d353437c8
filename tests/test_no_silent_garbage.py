"""issue 11, "no silent garbage": values that used to run as something else (a wrapped integer, a
connection between different units, a non-finite output with status OK, Infinity in a JSON file, an
internal error text) are refused or stopped with a message naming what, where and why."""
from __future__ import annotations

import pytest

from cosim_helpers import copy_scenario, fmu_env, scenario_fmus  # noqa: F401
from rockiso.binding import bind
from rockiso.errors import RockisoError
from rockiso.scenario import SSD_NAME, read_scenario


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))


# ------------------------------------------------------------------------ 32-bit integers

INT32_OUTSIDE = ["4294967297", "2147483648", "-2147483649", "99999999999999999999"]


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


@pytest.mark.parametrize("text", INT32_OUTSIDE)
def test_an_integer_outside_32_bits_in_a_set_is_refused(text, scenario_fmus):
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario_named("sea-state-5"), [f"sensor.seed={text}"], fmus=scenario_fmus)
    msg = str(exc.value)
    assert f"--set 'sensor.seed={text}'" in msg and "-2147483648..2147483647" in msg


def test_an_integer_outside_32_bits_in_a_sweep_is_refused_before_any_case_runs(scenario_fmus, fmu_env):
    from rockiso.sweep import parse_axis, run_sweep

    with pytest.raises(RockisoError, match=r"sensor\.seed=4294967297.*-2147483648\.\.2147483647"):
        run_sweep("sea-state-5", [parse_axis("sensor.seed=1,4294967297")], stop_time=0.1,
                  fmu_dir=fmu_env)


def test_an_integer_given_through_the_api_is_checked_too(scenario_fmus):
    from dataclasses import replace

    scn = read_scenario_named("sea-state-5")
    sensor = scn.component("sensor")
    sensor.parameters["seed"] = replace(sensor.parameters["seed"], value=2 ** 32 + 1)
    with pytest.raises(RockisoError, match=r"seed = 4294967297 is out of range.*-2147483648"):
        bind(scn, fmus=scenario_fmus)


def test_the_edges_of_32_bits_pass():
    from rockiso.scenario import parse_value

    assert parse_value("Integer", "2147483647") == 2 ** 31 - 1
    assert parse_value("Integer", "-2147483648") == -2 ** 31


def read_scenario_named(name):
    from rockiso.run import load

    return load(name)
