"""The binding of a scenario to its FMUs (rockiso.binding): a scenario checked against the FMUs'
modelDescriptions, --set overrides, integers within 32 bits, connector units and declared unit
conversions; every refusal one message naming the thing, the value and what is valid."""
from __future__ import annotations

import pytest

from cosim_helpers import (INT32_OUTSIDE, copy_scenario, declare_conversions, degree_fmus,  # noqa: F401
                           edit_text, read_scenario_named, scenario_fmus)
from rockiso.binding import bind
from rockiso.errors import RockisoError
from rockiso.scenario import SSD_NAME, read_scenario


@pytest.mark.parametrize("text", INT32_OUTSIDE)
def test_an_integer_outside_32_bits_in_a_set_is_refused(text, scenario_fmus):
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario_named("sea-state-5"), [f"sensor.seed={text}"], fmus=scenario_fmus)
    msg = str(exc.value)
    assert f"--set 'sensor.seed={text}'" in msg and "-2147483648..2147483647" in msg


def test_an_integer_given_through_the_api_is_checked_too(scenario_fmus):
    from dataclasses import replace

    scn = read_scenario_named("sea-state-5")
    sensor = scn.component("sensor")
    sensor.parameters["seed"] = replace(sensor.parameters["seed"], value=2 ** 32 + 1)
    with pytest.raises(RockisoError, match=r"seed = 4294967297 is out of range.*-2147483648"):
        bind(scn, fmus=scenario_fmus)


def test_a_connector_unit_other_than_its_variables_is_refused_with_the_factor(tmp_path, scenario_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    edit_text(folder / SSD_NAME, '<ssd:Connector name="theta" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="theta" kind="input">\n            <ssc:Real unit="deg"/>')
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(folder), fmus=scenario_fmus)
    msg = str(exc.value)
    assert '<ssd:Connector name="theta"> of component \'isolator\': unit="deg"' in msg
    assert "QzsIsolator.fmu's theta is in rad (1 deg = 0.0174533 rad)" in msg


def test_a_connector_declaring_its_variables_own_unit_passes(tmp_path, scenario_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    edit_text(folder / SSD_NAME, '<ssd:Connector name="theta" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="theta" kind="input">\n            <ssc:Real unit="rad"/>')
    scn = read_scenario(folder)
    assert scn.component("isolator").connector("theta").unit == "rad"
    bind(scn, fmus=scenario_fmus)


def test_a_rate_output_into_an_angle_input_is_refused(tmp_path, scenario_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    edit_text(folder / SSD_NAME, 'startElement="isolator" startConnector="phi" endElement="sensor" endConnector="phi"',
          'startElement="isolator" startConnector="phi_dot_" endElement="sensor" endConnector="phi"')
    edit_text(folder / SSD_NAME, 'startElement="isolator" startConnector="phi_dot" endElement="sensor" '
                             'endConnector="phi_dot"',
          'startElement="isolator" startConnector="phi" endElement="sensor" endConnector="phi_dot"')
    edit_text(folder / SSD_NAME, 'startConnector="phi_dot_"', 'startConnector="phi_dot"')
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(folder), fmus=scenario_fmus)
    msg = str(exc.value)
    assert "isolator.phi_dot [rad/s] -> sensor.phi [rad]" in msg
    assert "different quantities (rad/s is not convertible to rad)" in msg


def test_convertible_units_are_refused_unless_the_conversion_is_declared(tmp_path, degree_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(folder), fmus=degree_fmus)
    msg = str(exc.value)
    assert "wave.theta [deg] -> isolator.theta [rad]" in msg and "1 deg = 0.0174533 rad" in msg
    assert ('suppressUnitConversion="true" with <ssc:LinearTransformation factor="0.017453292519943295" '
            'offset="0.0"/>') in msg
    # a LinearTransformation without suppressUnitConversion would, in SSP, come on top of an automatic
    # conversion that neither engine makes: refused too
    nosup = copy_scenario("paper-T3-A3", tmp_path / "nosup")
    declare_conversions(nosup, suppress=False)
    with pytest.raises(RockisoError, match="do not convert units by themselves"):
        bind(read_scenario(nosup), fmus=degree_fmus)
    wrong = copy_scenario("paper-T3-A3", tmp_path / "wrong")
    declare_conversions(wrong, factor="0.01745")
    with pytest.raises(RockisoError, match=r'the declared conversion factor="0.01745" offset="0.0" is not '
                                           r'1 deg = 0.0174533 rad'):
        bind(read_scenario(wrong), fmus=degree_fmus)


BINDING = {
    # the scenario is well-formed SSP but does not fit the FMUs
    "unknown-variable": (SSD_NAME, '<ssd:Connector name="phi_measured" kind="output">',
                         '<ssd:Connector name="phi_measure" kind="output">',
                         ["SystemStructure.ssd", "<ssd:Component name=\"sensor\">", "'phi_measure'",
                          "its outputs are phi_measured"]),
    "unknown-parameter": (None, None, None, ["isolator.ssv", "no parameter 'stiffness'"]),
    "missing-fmu": (SSD_NAME, 'source="resources/TiltSensor.fmu"', 'source="resources/TiltSensr.fmu"',
                    ["SystemStructure.ssd", "<ssd:Component name=\"sensor\"", "missing FMU", "TiltSensr"]),
}


@pytest.mark.parametrize("case", sorted(BINDING))
def test_scenario_that_does_not_fit_the_fmus_is_rejected(case, tmp_path, scenario_fmus):
    rel, old, new, fragments = BINDING[case]
    folder = copy_scenario("paper-fig12", tmp_path)
    if case == "unknown-parameter":
        edit_text(folder / "resources/isolator.ssv", '<ssv:Parameter name="k">', '<ssv:Parameter name="stiffness">')
        edit_text(folder / SSD_NAME, '<ssd:Connector name="k" kind="parameter">',
              '<ssd:Connector name="stiffness" kind="parameter">')
    else:
        edit_text(folder / rel, old, new)
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(folder), fmus=scenario_fmus)
    msg = str(exc.value)
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
