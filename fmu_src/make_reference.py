"""The reference results of the FMUs, computed from the pure models (rockiso.models, no FMU): what a
user compares an import of ``QzsIsolator.fmu``, ``SeaWave.fmu`` or ``TiltSensor.fmu`` into another
tool against (as the Modelica Association's Reference-FMUs keep ``<Model>_out.csv`` beside each
model). Each case is described in the FMU's ``readme.md`` (section "Reference result"):

============== ================================================================================
QzsIsolator    the accuracy case: theta = 15 deg sin(2 pi t / 12 s) with a 36 s C2 ramp, every
               other parameter at its default, 120 s; phi, phi_dot, psi every 0.5 s from scipy's
               DOP853 on the full mechanism (rtol 1e-11) with the exact base motion. The scenario
               ``paper-T12-A15`` is this case: ``rockiso run paper-T12-A15 --stop-time 120``
SeaWave        mode 3 (irregular sea through the roll filter) with every default, t = k 0.05 s
               for 60 s: theta, theta_dot, theta_ddot (a pure function of t)
TiltSensor     the default sensor, phi = 5 deg sin(2 pi t / 8 s) with its rates as inputs at
               t_k = k 0.01 s (set before the step from t_k), 20 s: phi_measured after each step
============== ================================================================================

Run it after a deliberate change of a model (``tests/test_make_reference.py`` checks that the
committed files are what it writes, and against ``rockiso run``)::

    python fmu_src/make_reference.py                 # all three, into fmu_src/<Model>/
    python fmu_src/make_reference.py --out DIR SeaWave

This file is a tool beside the FMUs, not part of any: no slave imports it, so ``rockiso build``
never packs it (nor does it enter an FMU's content hash).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

#: the isolator's case: amplitude [rad], period [s], ramp [s], duration [s], output interval [s]
ISOLATOR_CASE = dict(amplitude=math.radians(15.0), period=12.0, ramp_time=36.0, t_end=120.0, every=0.5)
#: SeaWave's: output interval [s], duration [s]
SEA_WAVE_CASE = dict(step=0.05, t_end=60.0)
#: TiltSensor's: motion amplitude [rad] and period [s], step [s], duration [s]
TILT_SENSOR_CASE = dict(amplitude=math.radians(5.0), period=8.0, step=0.01, t_end=20.0)


def isolator_excitation():
    """The isolator case's base motion (rockiso.models.excitation.Harmonic)."""
    from rockiso.models.excitation import Harmonic

    c = ISOLATOR_CASE
    return Harmonic(c["amplitude"], c["period"], ramp_time=c["ramp_time"])


def qzs_isolator_reference() -> tuple[str, np.ndarray]:
    from rockiso.models.qzs_dynamics import FullMechanism, simulate
    from rockiso.models.qzs_params import IsolatorParameters

    c = ISOLATOR_CASE
    t = np.arange(int(round(c["t_end"] / c["every"])) + 1) * c["every"]
    ref = simulate(FullMechanism(IsolatorParameters()), isolator_excitation(), c["t_end"], t_eval=t,
                   rtol=1e-11, atol=1e-13)
    return "time,theta,phi,phi_dot,psi", np.column_stack([ref.t, ref.theta, ref.phi, ref.phi_dot, ref.psi])


def sea_wave_reference() -> tuple[str, np.ndarray]:
    from rockiso.models.sea_wave import SeaWaveParameters

    c = SEA_WAVE_CASE
    e = SeaWaveParameters().excitation()
    t = np.arange(int(round(c["t_end"] / c["step"])) + 1) * c["step"]
    return "time,theta,theta_dot,theta_ddot", np.array([[tk, *e(float(tk))] for tk in t])


def tilt_sensor_motion(t: float) -> tuple[float, float, float]:
    """The sensor case's platform motion and its rates at t [s]."""
    a, w = TILT_SENSOR_CASE["amplitude"], 2 * math.pi / TILT_SENSOR_CASE["period"]
    return a * math.sin(w * t), a * w * math.cos(w * t), -a * w * w * math.sin(w * t)


def tilt_sensor_reference() -> tuple[str, np.ndarray]:
    from rockiso.models.tilt_sensor import TiltSensorParameters, TiltSensorStepper

    c = TILT_SENSOR_CASE
    h = c["step"]
    s = TiltSensorStepper(TiltSensorParameters())
    rows = [[0.0, *tilt_sensor_motion(0.0), s.start(0.0, *tilt_sensor_motion(0.0))]]
    for i in range(int(round(c["t_end"] / h))):
        t = i * h
        y = s.advance_to(t + h, *tilt_sensor_motion(t))
        rows.append([t + h, *tilt_sensor_motion(t + h), y])
    return "time,phi,phi_dot,phi_ddot,phi_measured", np.array(rows)


def _repr_rows(header: str, rows: np.ndarray) -> str:
    return header + "\n" + "".join(",".join(repr(float(x)) for x in r) + "\n" for r in rows)


def _g17_rows(header: str, rows: np.ndarray) -> str:
    return header + "\n" + "".join(",".join("%.17g" % x for x in r) + "\n" for r in rows)


#: model -> (the reference, how its numbers are written: every double round-trips either way)
REFERENCES = {
    "QzsIsolator": (qzs_isolator_reference, _g17_rows),
    "SeaWave": (sea_wave_reference, _repr_rows),
    "TiltSensor": (tilt_sensor_reference, _repr_rows),
}


def reference_path(model: str, folder: Path | None = None) -> Path:
    """Where ``model``'s reference result goes: ``<Model>_out.csv`` in ``folder`` (default: the
    FMU's own source folder)."""
    return (HERE / model if folder is None else Path(folder)) / f"{model}_out.csv"


def write_reference(model: str, folder: Path | None = None) -> Path:
    """Compute and write ``model``'s reference result; returns the file (written whole or not at all)."""
    import os
    import tempfile  # (not rockiso.files: a tool of fmu_src/ imports nothing above models/)

    make, fmt = REFERENCES[model]
    path = reference_path(model, folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = fmt(*make())
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Write the FMUs' reference results from the pure models.")
    p.add_argument("models", nargs="*", metavar="MODEL", help=f"of {', '.join(REFERENCES)} (default: all)")
    p.add_argument("--out", metavar="DIR", help="write DIR/<Model>_out.csv (default: fmu_src/<Model>/)")
    args = p.parse_args(argv)
    unknown = [m for m in args.models if m not in REFERENCES]
    if unknown:
        print(f"make_reference: unknown model {unknown[0]!r}: valid are {', '.join(REFERENCES)}",
              file=sys.stderr)
        return 2
    for model in args.models or REFERENCES:
        path = write_reference(model, args.out)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
