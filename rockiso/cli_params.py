"""Shared argparse helpers: isolator parameters from the command line."""
from __future__ import annotations

import argparse
import math

from .errors import RockisoError
from .models.qzs_params import IsolatorParameters
from .models.validation import ParameterError


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def add_isolator_arguments(parser: argparse.ArgumentParser, damping: bool = True) -> None:
    g = parser.add_argument_group("isolator parameters (SI units)")
    g.add_argument("--h", type=finite_float, default=None, metavar="H",
                   help="load centre of mass below o2 [m], h > 0 below (default: critical, -0.03687)")
    g.add_argument("--k", type=finite_float, default=None, metavar="K",
                   help="spring stiffness [N/m] (default 200)")
    if damping:
        g.add_argument("--c", type=finite_float, default=None, metavar="C",
                       help="damper along the spring [N s/m] (default 10)")
        g.add_argument("--c-t", type=finite_float, default=None, metavar="CT", dest="c_t",
                       help="torsional damping on psi' [N m s/rad] (default 0)")
        g.add_argument("--c-paper", type=finite_float, default=None, metavar="CP", dest="c_paper",
                       help="the paper's |d(M-N)/dt|^2 damper [N s/m] (default 0)")
        g.add_argument("--mu", type=finite_float, default=None, metavar="MU",
                       help="joint friction coefficient (default 0; the paper: 8e-4)")


def isolator_params(args: argparse.Namespace) -> IsolatorParameters:
    names = ("h", "k", "c", "c_t", "c_paper", "mu")
    kw = {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
    try:
        return IsolatorParameters(**kw)
    except ParameterError as exc:
        raise RockisoError(f"--{exc.name.replace('_', '-')}: {exc}") from None
