"""T_z/T_p of the sea's spectra (models/sea_periods.py) against the closed form of Pierson-Moskowitz,
DNV-RP-C205's fit for JONSWAP, and the zero-up-crossings of a synthesised sea."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rockiso.models.sea_periods import tp_from_tz, tz_from_tp, tz_over_tp
from rockiso.models.sea_wave import JONSWAP, PIERSON_MOSKOWITZ, jonswap
from rockiso.models.short_term import count_upcrossings


def test_pierson_moskowitz_in_closed_form():
    # m_n of A w^-5 exp(-5/4 (wp/w)^4) is proportional to (5/4 wp^4)^((n-4)/4) Gamma((4-n)/4), so
    # T_z/T_p = (5 pi/4)^(-1/4)
    assert tz_over_tp(PIERSON_MOSKOWITZ) == pytest.approx((5 * math.pi / 4) ** -0.25, rel=1e-10)
    assert tz_over_tp(JONSWAP, 1.0) == pytest.approx(tz_over_tp(PIERSON_MOSKOWITZ), rel=1e-12)


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 5.0, 7.0])
def test_jonswap_against_dnv_rp_c205s_fit(gamma):
    fit = 0.6673 + 0.05037 * gamma - 0.006230 * gamma ** 2 + 0.0003341 * gamma ** 3
    assert tz_over_tp(JONSWAP, gamma) == pytest.approx(fit, rel=2.5e-3)


def test_conversions_invert_each_other():
    assert tp_from_tz(tz_from_tp(9.7, JONSWAP, 3.3), JONSWAP, 3.3) == pytest.approx(9.7, rel=1e-14)
    assert tz_from_tp(10.0, JONSWAP, 3.3) == pytest.approx(7.774, abs=1e-3)


def test_the_zero_upcrossings_of_a_synthesised_sea():
    # the wave elevation of a JONSWAP sea synthesised over 0.3-6 rad/s (1,200 components, 6 h)
    tp, gamma = 8.0, 3.3
    w = np.linspace(0.3, 6.0, 1200)
    a = np.sqrt(2 * jonswap(w, 2.0, tp, gamma) * (w[1] - w[0]))
    phase = np.random.default_rng(4).uniform(0, 2 * np.pi, len(w))
    t = np.arange(0, 6 * 3600, 0.25)
    x = np.zeros(len(t))
    for i in range(0, len(t), 4096):
        x[i:i + 4096] = np.cos(np.multiply.outer(t[i:i + 4096], w) + phase) @ a
    tz = (t[-1] - t[0]) / count_upcrossings(x)
    # the count is Rice's period of the components synthesised...
    m0, m2 = np.sum(a ** 2) / 2, np.sum(a ** 2 * w ** 2) / 2
    assert tz == pytest.approx(2 * np.pi * np.sqrt(m0 / m2), rel=0.02)
    # ...which the band's end at 7.6 wp lengthens against the whole spectrum's by under 1 % (m2's tail)
    assert 1.0 < 2 * np.pi * np.sqrt(m0 / m2) / tz_from_tp(tp, JONSWAP, gamma) < 1.01
