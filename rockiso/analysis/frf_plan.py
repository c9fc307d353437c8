"""What a co-simulated frequency response sweeps (rockiso.analysis.frf): the two-FMU scenario
(SeaWave -> QzsIsolator, bound and checked as ``rockiso run`` checks a scenario), the frequency
grid, the ``--set`` options it takes and the ones that make the reduced model the paper's Eq. (18).
The protocol each frequency is held and measured by is :class:`rockiso.models.stepped_sine.SweepProtocol`.

Every limit of a sweep is checked here, once, for the API and the command line alike (``rockiso frf``
calls these checks; the messages name the command's options): the amplitude (0 to 90 deg), the
frequencies (the SeaWave's rocking periods, 0.1 mHz to 10 Hz), the points (2 to 2000), Eq. (18)'s
damping ratio (0 to 10), and the most steps a sweep may take."""
from __future__ import annotations

import math

import numpy as np

from ..errors import RockisoError
from ..models.excitation import MAX_ANGLE, MAX_FREQUENCY
from ..models.harmonic_experiment import MAX_PERIOD
from ..run import prepare
from ..scenario import Component, Connection, Connector, Parameter, parse_set, Scenario
from ..scenario.model import MAX_STEPS

__all__ = ["MODELS", "WAVE_OUT", "frf_scenario", "bind_frf", "frequencies", "eq18_sets", "check_sets",
           "check_amplitude", "check_sweep_size", "F_MIN", "F_MAX", "MAX_POINTS", "MAX_EQ18_ZETA"]

#: --model -> the isolator's ``model`` parameter
MODELS = {"full": 1, "reduced": 2}
#: SeaWave's outputs, the isolator's inputs of the same names
WAVE_OUT = ("theta", "theta_dot", "theta_ddot")
#: Hz: the frequencies a sweep takes, the SeaWave harmonic's rocking periods (MIN_PERIOD .. MAX_PERIOD)
F_MIN, F_MAX = 1.0 / MAX_PERIOD, MAX_FREQUENCY
#: the most frequencies of a grid
MAX_POINTS = 2000
#: the largest damping ratio of Eq. (18) (zeta = 10: a platform that follows the base)
MAX_EQ18_ZETA = 10.0


def frf_scenario(model: str):
    """SeaWave -> QzsIsolator as a scenario, so that --set is checked exactly as for ``rockiso run``."""
    wave = Component("wave", "resources/SeaWave.fmu",
                     [Connector(n, "output", "Real") for n in WAVE_OUT])
    iso = Component("isolator", "resources/QzsIsolator.fmu",
                    [Connector(n, "input", "Real") for n in WAVE_OUT]
                    + [Connector("phi", "output", "Real"), Connector("use_rate_inputs", "parameter", "Boolean"),
                       Connector("model", "parameter", "Integer")],
                    {"use_rate_inputs": Parameter("use_rate_inputs", "Boolean", True),
                     "model": Parameter("model", "Integer", MODELS[model])},
                    "resources/isolator.ssv")
    conns = [Connection("wave", n, "isolator", n) for n in WAVE_OUT]
    return Scenario("frf", [wave, iso], conns)


def bind_frf(model: str, sets, fmus=None, fmu_dir=None):
    """The frf scenario of ``model`` bound to its FMUs with the isolator's ``sets``."""
    return prepare(frf_scenario(model), sets=list(sets), fmus=fmus, fmu_dir=fmu_dir)


def _band() -> str:
    return (f"{F_MIN:g} Hz <= f <= {F_MAX:g} Hz (rocking periods {1.0 / F_MAX:g} s to {1.0 / F_MIN:g} s)")


def frequencies(f_min: float, f_max: float, points: int, spacing: str = "log") -> np.ndarray:
    """The ascending frequency grid [Hz], both ends included, within F_MIN..F_MAX."""
    for option, f in (("--f-min", f_min), ("--f-max", f_max)):
        if not (isinstance(f, (int, float)) and math.isfinite(f) and F_MIN <= f <= F_MAX):
            raise RockisoError(f"{option} = {f:g} Hz is out of range: valid is {_band()}"
                               if isinstance(f, (int, float)) else f"{option} = {f!r}: valid is a number of Hz")
    if not f_max > f_min:
        raise RockisoError(f"--f-max = {f_max:g} Hz is out of range: valid is f_max > f_min = {f_min:g} Hz")
    if isinstance(points, bool) or not (isinstance(points, (int, np.integer)) and 2 <= points <= MAX_POINTS):
        raise RockisoError(f"--points = {points!r} is out of range: valid is a whole number 2..{MAX_POINTS}")
    points = int(points)
    if spacing == "log":
        return np.geomspace(f_min, f_max, points)
    if spacing == "linear":
        return np.linspace(f_min, f_max, points)
    raise RockisoError(f"--spacing = {spacing!r}: valid is 'log' or 'linear'")


def eq18_sets(zeta: float, w0_hz: float = 1.0, I_phi: float = 0.358, lb=(2.2, -0.18, 0.08)) -> list[str]:
    """``--set`` options that make the reduced model the paper's nondimensional Eq. (18) with damping
    ratio ``zeta`` (0 to :data:`MAX_EQ18_ZETA`) and lambda_bar ``lb``, on the time scale
    w0 = 2 pi ``w0_hz``: then f [Hz] = Omega w0_hz. (I_phi psi'' + c_t psi' + lambda_i psi^(2i+1) =
    -I_phi theta'' with lambda_i = lb_i I_phi w0^2, c_t = 2 zeta I_phi w0; the spring-axis damper c
    and friction off.) The values themselves are checked against the isolator's ranges where the
    sets are bound."""
    if not (isinstance(zeta, (int, float)) and math.isfinite(zeta) and 0.0 <= zeta <= MAX_EQ18_ZETA):
        raise RockisoError(f"--eq18 = {zeta:g} is out of range: valid is a damping ratio 0 <= zeta <= "
                           f"{MAX_EQ18_ZETA:g}" if isinstance(zeta, (int, float)) else
                           f"--eq18 = {zeta!r}: valid is a damping ratio 0 <= zeta <= {MAX_EQ18_ZETA:g}")
    for name, v in (("w0_hz", w0_hz), ("I_phi", I_phi)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise RockisoError(f"{name} = {v!r}: valid is a number > 0")
    if len(lb) != 3 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in lb):
        raise RockisoError(f"lambda_bar = {lb!r}: valid is three finite numbers")
    w0 = 2 * math.pi * w0_hz
    K = I_phi * w0 ** 2
    return [f"isolator.I_phi={I_phi!r}", "isolator.c=0", "isolator.mu=0",
            f"isolator.c_t={2 * zeta * I_phi * w0!r}"] + \
        [f"isolator.lambda{i + 1}={lb[i] * K!r}" for i in range(3)]


def check_sets(sets) -> None:
    """Only isolator parameters, and not its model (that is --model)."""
    for text in sets:
        comp, name, _ = parse_set(text)
        if comp != "isolator":
            raise RockisoError(f"--set {text!r}: only the isolator's parameters can be set "
                               f"(isolator.PARAM=VALUE); the sweep drives the wave itself")
        if name == "model":
            raise RockisoError(f"--set {text!r}: choose the model with --model full|reduced")


def check_amplitude(amplitude: float) -> None:
    """The base amplitude [rad] of a sweep: 0 < amplitude <= 90 deg (SeaWave's range)."""
    if not (isinstance(amplitude, (int, float)) and math.isfinite(amplitude) and 0 < amplitude <= MAX_ANGLE):
        shown = f"{math.degrees(amplitude):g} deg" if isinstance(amplitude, (int, float)) else repr(amplitude)
        raise RockisoError(f"--amplitude = {shown} is out of range: valid is 0 deg < amplitude <= "
                           f"{math.degrees(MAX_ANGLE):g} deg")


def check_sweep_size(points: int, protocol) -> None:
    """At most a run's step limit in one direction of the sweep: points x max_periods x
    steps_per_period (the most a direction can take when no frequency settles)."""
    most = points * protocol.max_periods * protocol.steps_per_period
    if most > MAX_STEPS:
        raise RockisoError(f"--points {points} x --max-periods {protocol.max_periods} x --steps-per-period "
                           f"{protocol.steps_per_period} = {most:.4g} steps at most per sweep, more than the "
                           f"limit of {MAX_STEPS:.0e} steps a run")
