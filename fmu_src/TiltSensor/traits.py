"""What the TiltSensor FMU declares to a host (rockiso.fmu_src.traits; not packed into the FMU): its
inputs over (t, t + H] are the quadratic Taylor polynomial of (phi, phi', phi'') at t (readme.md)."""
from __future__ import annotations

from rockiso.fmu_src.traits import FmuTraits


def extrapolation(parameter):
    return "taylor2", ("phi", "phi_dot", "phi_ddot")


TRAITS = FmuTraits(extrapolation)
