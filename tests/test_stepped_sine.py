"""Stepped-sine protocol, harmonic extraction, describing functions and the averaged response curve,
against closed forms, the polynomial averaging solver and python-control (no FMU)."""
import math

import numpy as np
import pytest

from rockiso.models.excitation import Harmonic
from rockiso.models.qzs_dynamics import ReducedModel
from rockiso.models.qzs_frequency import fixed_points, frequency_response
from rockiso.models.qzs_harmonic import (curve_jumps, equivalent_axial_damping,
                                         equivalent_friction_damping, equivalent_polynomial_stiffness,
                                         equivalent_spring_stiffness, fixed_points_on_curve,
                                         response_curve)
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.stepped_sine import (DirectPlant, SweepProtocol, find_jumps, first_harmonic,
                                         peak_phase, stepped_sine)
from rockiso.models.validation import ParameterError

SQ2 = math.sqrt(2.0)


def test_first_harmonic_is_an_exact_projection_over_whole_periods():
    N = 64
    n = np.arange(1, 3 * N + 1)
    w = 2 * math.pi * n / N
    x = 0.3 + 1.5 * np.cos(w - 0.4) + 0.7 * np.sin(3 * w) + 0.2 * np.cos(7 * w + 1.0)
    assert first_harmonic(x, N) == pytest.approx(1.5 * np.exp(-0.4j), abs=1e-12)
    with pytest.raises(ValueError, match="whole periods"):
        first_harmonic(x[:-1], N)


def test_peak_phase_puts_a_peak_at_the_switch_time():
    for period, t in ((1.7, 0.0), (1.7, 123.456), (0.25, 1e4 + 0.01)):
        th, thd, _ = Harmonic(0.2, period, phase=peak_phase(period, t))(t)
        assert th == pytest.approx(0.2, abs=1e-10) and abs(thd) < 1e-8


def test_protocol_checks_its_fields():
    with pytest.raises(ParameterError, match="tolerance"):
        SweepProtocol(tolerance=0.0)
    with pytest.raises(ParameterError, match="max_periods"):
        SweepProtocol(max_periods=5, measure_periods=10)


def test_linear_plant_sweep_matches_the_closed_form():
    # Eq. (17) without its polynomial torque is linear: phi/theta = c/(I s + c) exactly
    p = IsolatorParameters(c=0.0, c_t=0.5, lambda1=0.0, lambda2=0.0, lambda3=0.0)
    f = np.array([0.05, 0.2, 0.8])
    res = stepped_sine(DirectPlant(ReducedModel(p)), f, math.radians(5.0))
    G = p.c_t / (p.I_phi * 2j * math.pi * f + p.c_t)
    assert res.settled.all()
    np.testing.assert_allclose(res.response, G, rtol=1e-6)
    assert np.all(res.periods >= SweepProtocol().least_periods)


def test_find_jumps_reports_the_first_frequency_back_on_the_other_branch():
    f = np.arange(10.0)
    up = np.array([1, 1, 1, 5, 5, 5, 1, 1, 1, 1], dtype=complex)
    down = np.ones(10, dtype=complex)
    assert find_jumps(f, up, down)[:2] == (6.0, 2.0)
    # a band reaching the end of the grid: that sweep never jumps
    up2 = np.array([1, 1, 1, 5, 5, 5, 5, 5, 5, 5], dtype=complex)
    assert find_jumps(f, up2, down)[:2] == (None, 2.0)
    assert find_jumps(f, down, down)[:2] == (None, None)
    # points that did not settle do not count as parted
    settled = np.ones(10, dtype=bool)
    settled[3:6] = False
    assert find_jumps(f, up, down, settled=settled)[:2] == (None, None)


@pytest.mark.parametrize("Theta, zeta", [(0.26, 0.05), (0.26, 0.17), (0.13, 0.05), (0.26, 0.2)])
def test_response_curve_holds_every_fixed_point_of_the_polynomial_solver(Theta, zeta):
    curve = response_curve(Theta, zeta)
    for W in (0.3, 0.5, 0.7, 0.75, 0.9, 1.2, 2.5):
        ref = fixed_points(W, Theta, zeta, rho_max=1.5)
        got = fixed_points_on_curve(curve, W)
        assert len(got) == len(ref), W
        for g, b in zip(got, ref):
            assert g["rho"] == pytest.approx(b.rho, rel=2e-3)
            assert g["transmissibility"] == pytest.approx(b.transmissibility, rel=2e-3)
            assert g["stable"] == b.stable
            direct = math.atan2(b.rho * math.sin(b.alpha), Theta + b.rho * math.cos(b.alpha))
            assert g["phase"] == pytest.approx(direct, abs=2e-3)
    # the folds: the polynomial solver's jump frequencies
    fr = frequency_response(np.linspace(0.1, 3.0, 300), Theta, zeta)
    up, down = curve_jumps(curve)
    for a, b in ((up, fr.up_jump), (down, fr.down_jump)):
        assert (a is None) == (b is None)
        if a is not None:
            assert a == pytest.approx(b, rel=1e-3)


def test_response_curve_with_amplitude_dependent_damping():
    # zeta(rho) = const is the constant case; a growing zeta(rho) damps the resonant branch
    c1 = response_curve(0.26, lambda r: np.full_like(r, 0.17))
    c0 = response_curve(0.26, 0.17)
    np.testing.assert_array_equal(c1.stable, c0.stable)
    c2 = response_curve(0.26, lambda r: 0.05 + 0.5 * r ** 2)
    assert np.nanmax(c2.transmissibility[c2.stable]) < np.nanmax(c0.transmissibility[c0.stable])
    with pytest.raises(ValueError):
        response_curve(0.26, lambda r: -r)


def test_describing_functions_against_closed_forms():
    p = IsolatorParameters(mu=8e-4)
    rho = 0.02
    # the polynomial: Delta(rho)/rho; the exact spring agrees with its Taylor series at small rho
    lam = (p.lambda1, p.lambda2, p.lambda3)
    delta = 0.75 * lam[0] * rho ** 3 + 0.625 * lam[1] * rho ** 5 + 35 / 64 * lam[2] * rho ** 7
    assert equivalent_polynomial_stiffness(p, rho) == pytest.approx(delta / rho, rel=1e-12)
    assert equivalent_spring_stiffness(p, rho) == pytest.approx(delta / rho, rel=1e-6)
    # spring-axis damper c (dl/dpsi)^2: c (sqrt2 l4 d3/l_s(0))^2 rho^2/4 to leading order
    a = SQ2 * p.l4 * p.d3 / p.l5
    assert equivalent_axial_damping(p, rho) == pytest.approx(p.c * a * a * rho ** 2 / 4, rel=1e-3)
    # Coulomb friction far above the regularisation rate: 4 T_f/(pi V)
    T_f = p.mu * p.r_b * p.joint_load
    V = 1000 * p.friction_rate
    assert equivalent_friction_damping(p, V) == pytest.approx(4 * T_f / (math.pi * V), rel=1e-3)
    assert equivalent_friction_damping(IsolatorParameters(), V) == 0.0


def eq18_params(zeta, w0=2 * math.pi, I=0.358, lb=(2.2, -0.18, 0.08)):
    """The reduced model as the paper's Eq. (18): f [Hz] = Omega for w0 = 2 pi rad/s."""
    K = I * w0 ** 2
    return IsolatorParameters(I_phi=I, c=0.0, c_t=2 * zeta * I * w0, lambda1=lb[0] * K,
                          lambda2=lb[1] * K, lambda3=lb[2] * K)


@pytest.mark.parametrize("Theta, zeta, Omega", [(0.26, 0.2, SQ2), (0.26, 0.17, 0.7), (0.13, 0.05, 2.0)])
def test_describing_function_model_reproduces_the_averaging_transmissibility(Theta, zeta, Omega):
    # rockiso linear's equivalent-linear reduced model, built in python-control from the dimensional
    # parameters at the averaged amplitude rho, is the averaging T_R on every branch (docs/derivation.md section 7)
    from rockiso.analysis.linear_compare import linear_models

    w0 = 2 * math.pi
    p = eq18_params(zeta, w0)
    for b in fixed_points(Omega, Theta, zeta, rho_max=1.5):
        G = linear_models(p, "reduced", rho=b.rho)["equivalent_linear"]
        T = abs(complex(G.tf(1j * Omega * w0)))
        assert T == pytest.approx(b.transmissibility, rel=1e-9)


class _ToyPlant:
    """A constructed plant with a known answer: phi = Re(H theta) plus a free oscillation of
    amplitude B at f_n that decays at the rate ``decay`` [1/s] (0: never)."""

    def __init__(self, H, B, f_n, decay):
        self.H, self.B, self.f_n, self.decay = H, B, f_n, decay
        self.t_start = None

    def start(self, excitation, t0, step):
        self.e, self.t0, self.step, self.i = excitation, t0, step, 0
        if self.t_start is None:
            self.t_start = t0

    def run(self, n):
        t = self.t0 + (self.i + np.arange(1, n + 1)) * self.step
        self.i += n
        th = np.array([self.e(x)[0] for x in t])
        w = 2 * math.pi / self.e.period
        drive = self.e.amplitude * np.imag(self.H * np.exp(1j * (w * t + self.e.phase)))
        free = self.B * np.exp(-self.decay * (t - self.t_start)) * np.sin(2 * math.pi * self.f_n * t)
        return th, drive + free


@pytest.mark.parametrize("f_n, decay", [(0.113, 0.01), (0.13, 0.003)])
def test_a_settled_point_is_within_its_tolerance_of_the_true_response(f_n, decay):
    # a transient five times the response beating against the drive: the settled value is the known
    # H to twice the tolerance (two windows agreeing would take the second case 2.8e-3 from it)
    H = 0.37 * np.exp(-3.0j)
    proto = SweepProtocol(ramp_periods=0)
    res = stepped_sine(_ToyPlant(H, 0.2, f_n, decay), [0.1], 0.1, proto)
    assert res.settled.all()
    assert abs(res.response[0] - H) <= 2 * proto.tolerance * abs(H)
    two = stepped_sine(_ToyPlant(H, 0.2, f_n, decay), [0.1], 0.1, SweepProtocol(ramp_periods=0, settle_windows=2))
    assert abs(two.response[0] - H) >= abs(res.response[0] - H) or f_n == 0.113


def test_a_free_oscillation_that_never_decays_is_not_settled():
    proto = SweepProtocol(ramp_periods=0, max_periods=200)
    res = stepped_sine(_ToyPlant(0.37, 0.05, 0.1237, 0.0), [0.1], 0.1, proto)
    assert not res.settled.any() and res.periods[0] == 200


def test_the_settling_criterion_is_three_windows():
    p = SweepProtocol()
    assert (p.tolerance, p.measure_periods, p.settle_windows, p.least_periods) == (1e-3, 10, 3, 30)
    assert "within 0.001 (relative) of that over each of the 2 windows of 10 periods" in p.criterion()
    with pytest.raises(ParameterError, match="max_periods"):
        SweepProtocol(max_periods=25)


def test_points_that_did_not_settle_take_no_part_in_the_jumps():
    f = np.arange(10.0)
    up = np.array([1, 1, 1, 5, 5, 5, 1, 1, 1, 1], dtype=complex)
    down = np.ones(10, dtype=complex)
    settled = np.ones(10, dtype=bool)
    settled[[2, 6]] = False  # the points a jump would land on
    assert find_jumps(f, up, down, settled=settled)[:2] == (7.0, 1.0)
