"""``rockiso simulate``: the monolithic reference run (solve_ivp, no FMU) under harmonic rocking."""
from __future__ import annotations

import json
import math

from .params import add_isolator_arguments, finite_float, isolator_params
from ..errors import RockisoError
from ..models.harmonic_experiment import (DEFAULT_PERIODS, MAX_ANGLE, MAX_PERIOD, MAX_RUN_PERIODS, MIN_PERIOD,
                                          RAMP_PERIODS, harmonic_response)
from ..models.qzs_dynamics import make_model


def register(sub) -> None:
    p = sub.add_parser("simulate", help="integrate the isolator directly (solve_ivp) under harmonic rocking",
                       description="Integrate the full mechanism or the reduced Eq. (17) model with "
                       "solve_ivp under theta = A sin(2 pi t/T) with a smooth 3-period start ramp, and "
                       "print the steady-state platform amplitude (half peak-to-peak of phi over the "
                       "last 5 periods) and the reduction 1 - |phi|/|theta|.")
    p.add_argument("--model", choices=("full", "reduced"), default="full")
    p.add_argument("--period", type=finite_float, required=True, metavar="T", help="period [s]")
    p.add_argument("--amplitude", type=finite_float, required=True, metavar="DEG",
                   help="base amplitude [deg]")
    add_isolator_arguments(p)
    p.add_argument("--stop-time", type=finite_float, default=None, metavar="S",
                   help=f"simulated time [s] (default {DEFAULT_PERIODS} periods)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run_harmonic(params, model: str, period: float, amplitude_deg: float,
                 stop_time: float | None = None) -> dict:
    if not MIN_PERIOD <= period <= MAX_PERIOD:
        raise RockisoError(f"--period = {period} s is out of range: valid is {MIN_PERIOD:g} s <= period <= "
                           f"{MAX_PERIOD:g} s (rocking slower than 10 Hz)")
    if not 0 < amplitude_deg <= math.degrees(MAX_ANGLE):
        raise RockisoError(f"--amplitude = {amplitude_deg:g} deg is out of range: valid is 0 deg < amplitude "
                           f"<= {math.degrees(MAX_ANGLE):g} deg")
    stop = DEFAULT_PERIODS * period if stop_time is None else stop_time
    if not stop > RAMP_PERIODS * period:
        raise RockisoError(f"--stop-time = {stop} s is out of range: valid is more than the "
                           f"{RAMP_PERIODS}-period ramp, > {RAMP_PERIODS * period:g} s")
    if not stop <= MAX_RUN_PERIODS * period:
        raise RockisoError(f"--stop-time = {stop:g} s is {stop / period:.4g} periods of {period:g} s: more than the "
                           f"limit of {MAX_RUN_PERIODS} periods, <= {MAX_RUN_PERIODS * period:g} s")
    r = harmonic_response(make_model(model, params), math.radians(amplitude_deg), period,
                          stop_time=stop)
    return {"model": model, "period": period, "amplitude_in": r.amplitude_in, "amplitude": r.amplitude,
            "amplitude_deg": math.degrees(r.amplitude), "reduction": r.reduction, "stop_time": stop,
            "window": list(r.window)}


def run(args) -> int:
    out = run_harmonic(isolator_params(args), args.model, args.period, args.amplitude, args.stop_time)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"model {out['model']}, theta = {args.amplitude:g} deg sin(2 pi t/{args.period:g} s), "
              f"steady state over t = {out['window'][0]:g}..{out['window'][1]:g} s:")
        print(f"  platform amplitude |phi| = {out['amplitude_deg']:.4f} deg "
              f"({out['amplitude']:.6g} rad)")
        print(f"  reduction 1 - |phi|/|theta| = {100 * out['reduction']:.1f} %")
    return 0
