"""Generate the project's SSP scenarios (run from anywhere: ``python scenarios/generate.py``).

The scenario folders are committed; this script is how they are kept consistent with each other, and
``tests/test_ssp.py`` checks that the committed files equal its output. The choices are documented in
``scenarios/README.md``.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from rockiso.models.qzs_params import IsolatorParameters  # noqa: E402
from rockiso.scenario import (Component, Connection, Connector, Parameter, Scenario,  # noqa: E402
                              scenario_files)

DEG = math.pi / 180.0
STEP = 0.01

# Ship for the irregular seas (one ship throughout, so that sea states compare): natural roll period
# 8 s, damping ratio 0.1, full wave slope (slope_factor 1); see README.md.
SHIP = dict(roll_period=8.0, roll_damping=0.1, slope_factor=1.0)

# WMO sea state code: (Hs [m] mid-range, Tp [s] modal period of ocean statistics)
SEA_STATES = {3: (0.875, 7.5), 4: (1.875, 8.8), 5: (3.25, 9.7), 6: (5.0, 12.4), 7: (7.5, 15.0)}


def _params(**values) -> dict[str, Parameter]:
    out = {}
    for name, value in values.items():
        if isinstance(value, bool):
            type_ = "Boolean"
        elif isinstance(value, str):
            type_ = "String"
        elif isinstance(value, int):
            type_ = "Integer"
        else:
            type_ = "Real"
            value = float(value)
        out[name] = Parameter(name, type_, value)
    return out


def _component(name: str, model: str, ports: list[tuple[str, str]], params: dict[str, Parameter]) -> Component:
    cons = [Connector(n, kind, "Real") for n, kind in ports]
    cons += [Connector(p.name, "parameter", p.type) for p in params.values()]
    return Component(name=name, source=f"resources/{model}.fmu", connectors=cons, parameters=params)


RATES = ("theta", "theta_dot", "theta_ddot")
PLATFORM = ("phi", "phi_dot", "phi_ddot")


def scenario(name: str, description: str, wave: dict, isolator: dict, stop_time: float,
             sensor: dict | None = None) -> Scenario:
    sensor = dict(seed=1) if sensor is None else sensor
    comps = [
        _component("wave", "SeaWave", [(v, "output") for v in RATES], _params(**wave)),
        _component("isolator", "QzsIsolator", [(v, "input") for v in RATES] + [(v, "output") for v in PLATFORM],
                   _params(use_rate_inputs=True, **isolator)),
        _component("sensor", "TiltSensor", [(v, "input") for v in PLATFORM] + [("phi_measured", "output")],
                   _params(**sensor)),
    ]
    conns = [Connection("wave", v, "isolator", v) for v in RATES]
    conns += [Connection("isolator", v, "sensor", v) for v in PLATFORM]
    return Scenario(name=name, components=comps, connections=conns, start_time=0.0, stop_time=stop_time,
                    step_size=STEP, description=description)


# The paper's spring and damper: the defaults of the isolator's parameters (Table 1 and the paper's
# c), written into each scenario so that a scenario states its setup whatever the defaults become.
_DEFAULTS = IsolatorParameters()
PAPER = dict(k=_DEFAULTS.k, c=_DEFAULTS.c)
PAPER_TEXT = f"k = {PAPER['k']:g} N/m, c = {PAPER['c']:g} N s/m"

# The default scenario's isolator: the paper's bare design (h = h_c, no torsional damping) drifts
# over a whole sea state (docs/physics.md, "The slow drift"). These are the load height offset and
# the torsional damping that `rockiso design sea-state-5 --vary isolator.dh=0,3e-5,1e-4,3e-4,1e-3
# --vary isolator.c_t=0,0.003,0.03,0.3 --duration 1h --seeds 2` recommends (the point of its region
# farthest from the edge; docs/physics.md gives its output and margins).
# The design is written as dh, the load height's offset from the critical height of the payload
# carried (h = h_c + dh): a copy of the scenario with another payload (--set isolator.m0=...) keeps
# the design instead of toppling the payload at a height fixed for 30 kg.
DESIGN_DH = 1e-4   # m: h - h_c
DESIGN_C_T = 0.003  # N m s/rad
DESIGN = dict(PAPER, dh=DESIGN_DH, c_t=DESIGN_C_T)
DESIGN_TEXT = (f"{PAPER_TEXT}, dh = {DESIGN_DH * 1e3:g} mm (h = h_c + dh), c_t = {DESIGN_C_T:g} N m s/rad "
               f"(rockiso design; the paper's bare design: sea-state-5-bare)")


def all_scenarios() -> list[Scenario]:
    paper = PAPER
    out = []
    for period in (12.0, 3.0):
        for amp in (15, 3):
            out.append(scenario(
                f"paper-T{period:g}-A{amp}",
                f"Wang et al. 2017 experiment: harmonic base rocking {amp} deg, period {period:g} s, "
                f"smooth 3-period start ramp; {PAPER_TEXT}",
                wave=dict(mode=1, amplitude=amp * DEG, period=period, phase=0.0, ramp_time=3 * period),
                isolator=paper, stop_time=156.0 if period == 12.0 else 60.0))
    out.append(scenario(
        "paper-fig12",
        "Wang et al. 2017 Fig. 12: harmonic base rocking 8 deg, period 12 s, smooth 3-period ramp; "
        f"vary the spring with --set isolator.k=<N/m> (c = {PAPER['c']:g} N s/m)",
        wave=dict(mode=1, amplitude=8 * DEG, period=12.0, phase=0.0, ramp_time=36.0),
        isolator=paper, stop_time=156.0))
    for code, (hs, tp) in SEA_STATES.items():
        sea = (f"Irregular sea, WMO sea state {code}: JONSWAP Hs = {hs:g} m, Tp = {tp:g} s, gamma 3.3; deck "
               f"roll of a ship with roll period {SHIP['roll_period']:g} s, damping ratio "
               f"{SHIP['roll_damping']:g}; 30 s start ramp")
        wave = dict(mode=3, Hs=hs, Tp=tp, spectrum=2, gamma=3.3, seed=code, ramp_time=30.0, **SHIP)
        if code == 5:  # the default scenario: a design that holds for the whole sea state
            out.append(scenario(f"sea-state-{code}", f"{sea}; isolator {DESIGN_TEXT}", wave=wave,
                                isolator=DESIGN, stop_time=600.0))
            out.append(scenario(f"sea-state-{code}-bare", f"{sea}; the paper's bare isolator ({PAPER_TEXT}, "
                                f"h = h_c): drifts over a whole sea state", wave=wave, isolator=paper,
                                stop_time=600.0))
        else:
            out.append(scenario(f"sea-state-{code}", sea, wave=wave, isolator=paper, stop_time=600.0))
    # The reference hull's own roll (scenarios/barge_rao.py: a 30 m x 10 m x 3 m box barge, GM 1 m,
    # Capytaine 3.0 plus 5 % of critical viscous roll damping) in the sea of sea-state-5, beam seas.
    # Its table resources/roll_rao.csv is written by barge_rao.py, not here (it is committed).
    hs, tp = SEA_STATES[5]
    out.append(scenario(
        "sea-state-5-barge",
        f"Irregular sea, WMO sea state 5 (JONSWAP Hs = {hs:g} m, Tp = {tp:g} s, gamma 3.3) on the "
        "reference box barge (30 m x 10 m x 3 m, GM 1 m): deck roll from its roll RAO table "
        "resources/roll_rao.csv (Capytaine 3.0, 5 % viscous roll damping), beam seas; 30 s start ramp",
        wave=dict(mode=3, Hs=hs, Tp=tp, spectrum=2, gamma=3.3, seed=5, ramp_time=30.0, roll_model=2,
                  rao_file="roll_rao.csv", heading=90.0),
        isolator=paper, stop_time=600.0))
    out.append(scenario(
        "chirp",
        "Linear chirp 3 deg from 0.02 Hz to 0.5 Hz over 400 s (periods 50 s to 2 s, through the "
        "isolator's band and the paper's 3-12 s ship periods), 20 s start ramp",
        wave=dict(mode=2, amplitude=3 * DEG, f_start=0.02, f_end=0.5, sweep_time=400.0, ramp_time=20.0),
        isolator=paper, stop_time=400.0))
    return out


def generate(root: Path = HERE) -> dict[Path, bytes]:
    """All files, path -> content."""
    files = {}
    for scn in all_scenarios():
        for rel, data in scenario_files(scn).items():
            files[root / scn.name / rel] = data
    return files


def main() -> int:
    for path, data in generate().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_bytes() != data:
            path.write_bytes(data)
            print(f"wrote {path.relative_to(HERE.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
