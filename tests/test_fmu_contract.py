"""Every FMU of fmu_src/ keeps the one contract of tests/fmu_contract.py (units and ranges, start
values, state round trip, refused bad values, reset), checked on the real pythonfmu builds by fmpy."""
from __future__ import annotations

import pytest

from fmu_contract import CASES, CHECKS


def test_every_fmu_has_a_contract_case(built_fmus):
    assert set(built_fmus) == set(CASES)  # a new FMU adds its ContractCase


@pytest.mark.parametrize("check", CHECKS)
@pytest.mark.parametrize("model", sorted(CASES))
def test_the_fmu_keeps_the_contract(model, check, built_fmus):
    CHECKS[check](built_fmus[model], CASES[model])
