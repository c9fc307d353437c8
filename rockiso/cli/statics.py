"""``rockiso statics``: the static QZS characteristics at theta = 0."""
from __future__ import annotations

import json
import math

from .params import add_isolator_arguments, finite_float, isolator_params
from ..errors import RockisoError
from ..models import qzs_mechanism as mech
from ..models.validation import MAX_ANGLE_ABS


def register(sub) -> None:
    p = sub.add_parser("statics", help="static torque, stiffness, h_c, inertia and Taylor coefficients",
                       description="Static characteristics of the isolator at theta = 0 (SI units), for "
                                   "the payload given (--m0, --Iz0): its critical height h_c, and the load "
                                   "height h = h_c + dh (--dh) or h itself (--h).")
    add_isolator_arguments(p, damping=False)
    p.add_argument("--phi", type=finite_float, default=math.pi / 12, metavar="PHI",
                   help="platform angle [rad] for torque and stiffness (default pi/12)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def statics(params, phi: float) -> dict:
    """The numbers ``rockiso statics`` prints, as a dict (SI units)."""
    lam = mech.taylor_coefficients(params)
    return {
        "m0": params.m0,
        "Iz0": params.Iz0,
        "h": params.h,
        "dh": params.dh,
        "k": params.k,
        "phi": phi,
        "h_crit": mech.critical_height(params),
        "torque": float(mech.torque(params, phi)),
        "stiffness": float(mech.stiffness(params, phi)),
        "stiffness_0": float(mech.stiffness(params, 0.0)),
        "first_moment": mech.first_moment(params),
        "I_eff": mech.effective_inertia(params),
        "C0": float(mech.coupling(params, 0.0)),
        "coupling_floor": float(mech.coupling(params, 0.0)) / mech.effective_inertia(params),
        "I_phi": params.I_phi,
        "lambda0": lam["lambda0"],
        "lambda1": lam["lambda1"],
        "lambda2": lam["lambda2"],
        "lambda3": lam["lambda3"],
        "l5": params.l5,
    }


UNITS = {"m0": "kg", "Iz0": "kg m2", "h": "m", "dh": "m", "k": "N/m", "phi": "rad", "h_crit": "m", "torque": "N m", "stiffness": "N m/rad",
         "stiffness_0": "N m/rad", "first_moment": "kg m", "I_eff": "kg m2", "C0": "kg m2",
         "coupling_floor": "-", "I_phi": "kg m2", "lambda0": "N m", "lambda1": "N m",
         "lambda2": "N m", "lambda3": "N m", "l5": "m"}
LABELS = {"m0": "payload mass m0", "Iz0": "payload inertia Iz0", "h": "load height h",
          "dh": "offset dh = h - h_c", "k": "spring k", "phi": "angle phi", "h_crit": "critical height h_c",
          "torque": "torque M_t(phi)", "stiffness": "stiffness K_t(phi)",
          "stiffness_0": "stiffness K_t(0)", "first_moment": "first moment S(h)",
          "I_eff": "effective inertia I_eff", "C0": "coupling C(0)",
          "coupling_floor": "floor C(0)/I_eff", "I_phi": "Eq. 17 inertia I_phi",
          "lambda0": "Taylor lambda0 (phi)", "lambda1": "Taylor lambda1 (phi^3)",
          "lambda2": "Taylor lambda2 (phi^5)", "lambda3": "Taylor lambda3 (phi^7)",
          "l5": "spring free length l5"}


def run(args) -> int:
    if not abs(args.phi) <= MAX_ANGLE_ABS:
        raise RockisoError(f"--phi = {args.phi:g} rad is out of range: valid is -pi rad <= phi <= pi rad "
                           f"(an angle of the platform, as the FMUs take it)")
    out = statics(isolator_params(args), args.phi)
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            print(f"{LABELS[key]:<26} {value: .6g} {UNITS[key]}")
    return 0
