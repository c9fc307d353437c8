"""Every isolator parameter has a physical range, enforced in one place (its spec in
``IsolatorParameters``) that the pure model, the FMU (its modelDescription's min/max and its
fmi2SetReal) and ``rockiso run --set`` (and so sweeps' ``--param``, which bind the same way) all use.

A walker over every field of the dataclass (so a field added later is walked too) feeds each nan,
+-inf, +-1e300 and a value just outside each end of its range: each must be refused with one line
naming the field, the value and the range; the values at the (closed) ends are accepted.
"""
from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401
from fmu_harness import FmuInstance
from rockiso.cli import main
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.validation import DerivedValueError, ParameterError, describe_range, parameter_fields

FMI_ERROR = 3

FIELDS = [f for f in parameter_fields(IsolatorParameters) if f.metadata["kind"] in ("real", "integer")]
IDS = [f.name for f in FIELDS]


def _range(f) -> str:
    m = f.metadata
    return describe_range(f.name, m["lo"], m["hi"], m["lo_open"], m["hi_open"], m["unit"],
                          m["kind"] == "integer")


def _outside(f) -> list[float]:
    """Values just outside each end of the field's range."""
    m = f.metadata
    if m["kind"] == "integer":
        return [m["lo"] - 1, m["hi"] + 1]
    lo = m["lo"] if m["lo_open"] else math.nextafter(m["lo"], -math.inf)
    hi = m["hi"] if m["hi_open"] else math.nextafter(m["hi"], math.inf)
    return [lo, hi]


def _bad(f) -> list[float]:
    return [math.nan, math.inf, -math.inf, 1e300, -1e300, *_outside(f)]


def _at_bounds(f) -> list[float]:
    m = f.metadata
    return [v for v, is_open in ((m["lo"], m["lo_open"]), (m["hi"], m["hi_open"])) if not is_open]


def test_every_field_has_a_range_with_both_ends():
    # the walker's premise: no field is bounded on one side only (g, r_b, the inertias were)
    assert len(FIELDS) >= 45
    for f in FIELDS:
        m = f.metadata
        assert m["lo"] is not None and m["hi"] is not None, f.name
        assert math.isfinite(m["lo"]) and math.isfinite(m["hi"]) and m["lo"] < m["hi"], f.name
        default = IsolatorParameters().__getattribute__(f.name)
        assert m["lo"] <= default <= m["hi"], (f.name, default)  # derived defaults too


@pytest.mark.parametrize("field", FIELDS, ids=IDS)
def test_the_pure_model_refuses_values_outside_the_range(field):
    for value in _bad(field):
        with pytest.raises(ParameterError) as exc:
            IsolatorParameters(**{field.name: value})
        text = str(exc.value)
        assert not isinstance(exc.value, DerivedValueError) and exc.value.name == field.name, text
        assert text.startswith(f"{field.name} = {value!r}") and text.endswith(f"valid is {_range(field)}"), text
        assert "\n" not in text
    for value in _at_bounds(field):
        try:
            IsolatorParameters(**{field.name: value})
        except ParameterError as exc:
            # an extreme geometry may leave a derived quantity (h, I_phi, ...) undefined or out of its
            # own range, named as derived; the field itself passed its range check
            assert exc.name != field.name or isinstance(exc, DerivedValueError), str(exc)


@pytest.fixture(scope="module")
def isolator_fmu(scenario_fmus):
    fmu = FmuInstance(scenario_fmus["QzsIsolator"], "bounds")
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    yield fmu
    # every refused value left the instance as it was: it initializes with the defaults it was given back
    fmu.slave.exitInitializationMode()
    fmu.free()


@pytest.mark.parametrize("field", FIELDS, ids=IDS)
def test_the_fmu_refuses_values_outside_the_range(field, isolator_fmu):
    fmu = isolator_fmu
    v = fmu.vars[field.name]
    m = field.metadata
    # the modelDescription carries the same range
    assert float(v.min) == m["lo"] and float(v.max) == m["hi"], (v.min, v.max)
    for value in _bad(field):
        if v.type == "Integer" and not math.isfinite(value):
            continue  # an fmi2Integer cannot be nan or infinite
        if v.type == "Integer" and abs(value) > 2**31 - 1:
            continue
        fmu.messages.clear()
        with pytest.raises(FMICallException) as err:
            fmu.set(**{field.name: value})
        assert err.value.status == FMI_ERROR, (field.name, value)
        lines = [text for _, text in fmu.messages]
        assert len(lines) == 1, lines
        shown = repr(float(value)) if v.type == "Real" else repr(int(value))
        assert f"{field.name} = {shown}" in lines[0] and f"valid is {_range(field)}" in lines[0], lines
    for value in _at_bounds(field):
        fmu.messages.clear()
        fmu.set(**{field.name: value})  # fmi2OK, or fmpy raises
    # put the default back, so that the instance stays usable for the next field
    fmu.set(**{field.name: getattr(IsolatorParameters(), field.name)})


def _xs_double(value: float) -> str:
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "INF" if value > 0 else "-INF"
    return repr(float(value))


@pytest.mark.parametrize("field", FIELDS, ids=IDS)
def test_run_set_refuses_values_outside_the_range_in_one_line(field, tmp_path, capsys, fmu_env):
    out = tmp_path / "out"
    for value in _bad(field):
        text = _xs_double(value) if field.metadata["kind"] == "real" else str(int(value)) \
            if math.isfinite(value) else _xs_double(value)
        try:
            code = main(["run", "paper-T3-A3", "--stop-time", "0.05", "--set", f"isolator.{field.name}={text}",
                         "--out", str(out)])
        except SystemExit as exc:
            code = exc.code
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, (field.name, text, code, err[-5:])
        line = err[0]
        assert f"isolator.{field.name}={text}" in line, line
        if math.isfinite(value) and abs(value) < 1e300 and (field.metadata["kind"] == "real" or value == int(value)):
            # the value and the range; nan and inf are refused as no finite number before any range
            assert f"{field.name} = " in line and "is out of range: valid is" in line, line
        assert not out.exists()


@pytest.mark.parametrize("field", FIELDS, ids=IDS)
def test_run_set_takes_the_values_at_the_bounds(field, scenario_fmus):
    from rockiso.run import prepare

    for value in _at_bounds(field):
        text = repr(float(value)) if field.metadata["kind"] == "real" else str(int(value))
        bound = prepare("paper-T3-A3", stop_time=0.05, sets=[f"isolator.{field.name}={text}"], fmus=scenario_fmus)
        assert bound is not None
