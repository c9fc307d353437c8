"""What a co-simulated frequency response sweeps (rockiso.analysis.frf): the two-FMU scenario
(SeaWave -> QzsIsolator, bound and checked as ``rockiso run`` checks a scenario), the frequency
grid, the ``--set`` options it takes and the ones that make the reduced model the paper's Eq. (18).
The protocol each frequency is held and measured by is :class:`rockiso.models.stepped_sine.SweepProtocol`."""
from __future__ import annotations

import math

import numpy as np

from ..errors import RockisoError

__all__ = ["MODELS", "WAVE_OUT", "frf_scenario", "bind_frf", "frequencies", "eq18_sets", "check_sets"]

#: --model -> the isolator's ``model`` parameter
MODELS = {"full": 1, "reduced": 2}
#: SeaWave's outputs, the isolator's inputs of the same names
WAVE_OUT = ("theta", "theta_dot", "theta_ddot")


def frf_scenario(model: str):
    """SeaWave -> QzsIsolator as a scenario, so that --set is checked exactly as for ``rockiso run``."""
    from ..scenario import Component, Connection, Connector, Parameter, Scenario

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
    from ..run import prepare

    return prepare(frf_scenario(model), sets=list(sets), fmus=fmus, fmu_dir=fmu_dir)


def frequencies(f_min: float, f_max: float, points: int, spacing: str = "log") -> np.ndarray:
    """The ascending frequency grid [Hz], both ends included."""
    if not (math.isfinite(f_min) and f_min > 0):
        raise RockisoError(f"--f-min = {f_min!r} Hz is out of range: valid is f_min > 0 Hz")
    if not (math.isfinite(f_max) and f_max > f_min):
        raise RockisoError(f"--f-max = {f_max!r} Hz is out of range: valid is f_max > f_min = {f_min:g} Hz")
    if not (isinstance(points, int) and 2 <= points <= 2000):
        raise RockisoError(f"--points = {points!r} is out of range: valid is a whole number 2..2000")
    if spacing == "log":
        return np.geomspace(f_min, f_max, points)
    if spacing == "linear":
        return np.linspace(f_min, f_max, points)
    raise RockisoError(f"--spacing = {spacing!r}: valid is 'log' or 'linear'")


def eq18_sets(zeta: float, w0_hz: float = 1.0, I_phi: float = 0.358, lb=(2.2, -0.18, 0.08)) -> list[str]:
    """``--set`` options that make the reduced model the paper's nondimensional Eq. (18) with damping
    ratio ``zeta`` and lambda_bar ``lb``, on the time scale w0 = 2 pi ``w0_hz``: then f [Hz] =
    Omega w0_hz. (I_phi psi'' + c_t psi' + lambda_i psi^(2i+1) = -I_phi theta'' with
    lambda_i = lb_i I_phi w0^2, c_t = 2 zeta I_phi w0; the spring-axis damper c and friction off.)"""
    w0 = 2 * math.pi * w0_hz
    K = I_phi * w0 ** 2
    return [f"isolator.I_phi={I_phi!r}", "isolator.c=0", "isolator.mu=0",
            f"isolator.c_t={2 * zeta * I_phi * w0!r}"] + \
        [f"isolator.lambda{i + 1}={lb[i] * K!r}" for i in range(3)]


def check_sets(sets) -> None:
    """Only isolator parameters, and not its model (that is --model)."""
    from ..scenario import parse_set

    for text in sets:
        comp, name, _ = parse_set(text)
        if comp != "isolator":
            raise RockisoError(f"--set {text!r}: only the isolator's parameters can be set "
                               f"(isolator.PARAM=VALUE); the sweep drives the wave itself")
        if name == "model":
            raise RockisoError(f"--set {text!r}: choose the model with --model full|reduced")
