"""Parameter construction: defaults, derived fields and the errors for non-physical values."""
import dataclasses
import math

import pytest

from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.validation import ParameterError


def test_table1_defaults_in_si():
    p = IsolatorParameters()
    assert (p.l1, p.l4, p.R, p.H, p.d1, p.d2) == (0.2, 0.28202, 0.362, 0.11, 0.14101, 0.1597)
    assert (p.m0, p.m2, p.m4, p.Iz0) == (30.0, 2.45, 1.5, 0.3215)
    assert p.d3 == pytest.approx(p.l3 / 20, rel=1e-12)
    assert (p.k, p.c, p.c_t, p.mu) == (200.0, 10.0, 0.0, 0.0)


def test_derived_fields_follow_replace():
    p = IsolatorParameters()
    q = p.replace(k=1000.0)
    assert q.lambda1 == pytest.approx(5 * p.lambda1, rel=1e-12)
    # an explicitly given value is kept
    r = IsolatorParameters(lambda1=0.5).replace(k=1000.0)
    assert r.lambda1 == 0.5 and r.lambda2 == pytest.approx(q.lambda2, rel=1e-12)
    # h follows the masses
    assert p.replace(m0=40.0).h == pytest.approx(p.h * 30 / 40, rel=1e-12)
    assert p.replace(h=-0.02).h == -0.02
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.k = 3.0


@pytest.mark.parametrize("field, value, fragment", [
    ("m0", 0.0, "m0 = 0.0 kg is out of range: valid is 0.001 kg <= m0 <= 100000 kg"),
    ("m3", -1.0, "m3 = -1.0 kg is out of range: valid is 0.001 kg <= m3 <= 100000 kg"),
    ("l1", -0.2, "l1 = -0.2 m is out of range: valid is 0.001 m <= l1 <= 10 m"),
    ("Iz4", 0.0, "Iz4 = 0.0 kg.m2 is out of range: valid is 0 kg.m2 < Iz4 <= 1e+07 kg.m2"),
    ("k", -5.0, "k = -5.0 N/m is out of range: valid is 0 N/m <= k <= 1e+08 N/m"),
    ("c", -1.0, "c = -1.0 N.s/m is out of range: valid is 0 N.s/m <= c <= 1e+06 N.s/m"),
    ("c", 2e6, "c = 2000000.0 N.s/m is out of range: valid is 0 N.s/m <= c <= 1e+06 N.s/m"),
    ("c_t", -0.1, "c_t = -0.1 N.m.s/rad is out of range: valid is 0 N.m.s/rad <= c_t <= 1e+06 N.m.s/rad"),
    ("k", math.inf, "k = inf N/m is out of range"),
    ("m0", math.nan, "m0 = nan kg is out of range"),
    ("mu", 2.0, "mu = 2.0 is out of range: valid is 0 <= mu <= 1"),
    ("h", 3.0, "h = 3.0 m is out of range: valid is -0.5 m <= h <= 0.5 m"),
    ("k", "stiff", "k = 'stiff' N/m is out of range: valid is a number"),
])
def test_non_physical_values_are_rejected(field, value, fragment):
    with pytest.raises(ParameterError) as info:
        IsolatorParameters(**{field: value})
    assert fragment in str(info.value)
    assert info.value.name == field


def test_a_derived_value_out_of_range_says_where_it_came_from():
    with pytest.raises(ParameterError) as info:
        IsolatorParameters(m0=0.03)  # h_c = -36.87 m: far outside the platform
    msg = str(info.value)
    assert msg.startswith("h = ") and "valid is -0.5 m <= h <= 0.5 m" in msg
    assert "h was derived from the masses m0..m7" in msg and "give h explicitly" in msg
    IsolatorParameters(m0=0.03, h=0.0)  # given explicitly: fine


def test_every_field_has_unit_and_description():
    for f in dataclasses.fields(IsolatorParameters):
        if f.init:
            assert f.metadata["unit"] and f.metadata["description"], f.name
