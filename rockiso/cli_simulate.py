"""``rockiso simulate``: the monolithic reference run (solve_ivp, no FMU) under harmonic rocking."""
from __future__ import annotations

import json
import math

from .cli_params import add_isolator_arguments, finite_float, isolator_params
from .errors import RockisoError
from .models.excitation import Harmonic
from .models.qzs_dynamics import half_peak_to_peak, make_model, simulate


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
                   help="simulated time [s] (default 40 periods)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run_harmonic(params, model: str, period: float, amplitude_deg: float,
                 stop_time: float | None = None) -> dict:
    if not period > 0:
        raise RockisoError(f"--period = {period} s is out of range: valid is period > 0 s")
    if not amplitude_deg > 0:
        raise RockisoError(f"--amplitude = {amplitude_deg} deg is out of range: valid is amplitude > 0 deg")
    stop = 40 * period if stop_time is None else stop_time
    if not stop > 3 * period:
        raise RockisoError(f"--stop-time = {stop} s is out of range: valid is more than the 3-period "
                           f"ramp, > {3 * period:g} s")
    A = math.radians(amplitude_deg)
    ex = Harmonic(A, period, ramp_time=3 * period)
    res = simulate(make_model(model, params), ex, stop, dt_out=period / 200, rtol=1e-9, atol=1e-12)
    # Steady state: the last 5 periods, or what is left after the ramp if the run is shorter.
    t_from = max(stop - 5 * period, 3 * period)
    amp = half_peak_to_peak(res.window(t_from).phi)
    return {"model": model, "period": period, "amplitude_in": A, "amplitude": amp,
            "amplitude_deg": math.degrees(amp), "reduction": 1.0 - amp / A, "stop_time": stop,
            "window": [t_from, stop]}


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
