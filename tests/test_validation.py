"""The models' parameter ranges (rockiso.models.validation and the parameter dataclasses), fuzzed:
every parameter of every model at 0, tiny, huge, negative and its range's edges is either valid
(finite results) or refused by a ParameterError naming it, never an internal error text such as
"Singular matrix" or "math domain error"."""
from __future__ import annotations

import dataclasses
import math


INTERNAL_TEXTS = ("Singular matrix", "ZeroDivisionError", "division by zero", "math domain error",
                  "Numerical result out of range", "cannot convert float", "OverflowError", "nan", "inf")


def edges(meta) -> list:
    """0, tiny, huge, negative and the declared range's edges (the values a careless user types)."""
    if meta["kind"] == "boolean":
        return []
    if meta["kind"] == "integer":
        vals = {0, 1, -1, 2 ** 31 - 1, -2 ** 31}
        for b in (meta["lo"], meta["hi"]):
            if b is not None:
                vals |= {int(b), int(b) + 1, int(b) - 1}
        return sorted(vals)
    vals = {0.0, 5e-324, 1e-300, 1e-12, -5e-324, -1e-300, -1.0, 1e30, -1e30, 1e308, -1e308}
    for b in (meta["lo"], meta["hi"]):
        if b is not None:
            vals |= {float(b), math.nextafter(float(b), math.inf), math.nextafter(float(b), -math.inf)}
    return sorted(vals)


def _fuzz(cls, evaluate):
    """Every parameter of ``cls`` at every edge: either a ParameterError whose message names it (and
    no internal text), or finite results from ``evaluate``."""
    from rockiso.models.validation import ParameterError, parameter_fields

    problems = []
    for f in parameter_fields(cls):
        for v in edges(f.metadata):
            try:
                out = evaluate(cls(**{f.name: v}))
            except ParameterError as exc:
                msg = str(exc)
                # "inf"/"nan" may appear as the value itself ("k = inf"), never as a derived result
                words = [t for t in INTERNAL_TEXTS if t in msg and t not in ("nan", "inf")]
                if f.name not in msg or words:
                    problems.append(f"{f.name}={v!r}: {msg}")
                continue
            except Exception as exc:
                problems.append(f"{f.name}={v!r}: {type(exc).__name__}: {exc}")
                continue
            if out is not None and not all(math.isfinite(x) for x in out):
                problems.append(f"{f.name}={v!r}: non-finite {out}")
    return problems


def test_isolator_parameters_at_their_edges_are_valid_or_refused_by_name():
    # 12 in-range values ended in "Singular matrix", "math domain error", ...; 23 more in
    # "joint statics: singular configuration", which named no parameter
    from rockiso.models.qzs_dynamics import FullMechanism
    from rockiso.models.qzs_params import IsolatorParameters

    def evaluate(p):
        FullMechanism(p)
        return [p.h, p.l5, p.joint_load, p.I_phi, p.lambda1, p.lambda2, p.lambda3]

    assert _fuzz(IsolatorParameters, evaluate) == []


def test_sea_wave_parameters_at_their_edges_are_valid_or_refused_by_name():
    # Tp = 5e-324 s and roll_period = 5e-324 s were inside the range and gave theta = NaN (status OK)
    from rockiso.models.sea_wave import SeaWaveParameters

    def evaluate(p):
        rows = []
        for mode in (1, 2, 3):
            e = dataclasses.replace(p, mode=mode).excitation()
            rows += [x for t in (0.0, 5.0, 17.3, 600.0) for x in e(t)]
        return rows

    assert _fuzz(SeaWaveParameters, evaluate) == []


def test_tilt_sensor_parameters_at_their_edges_are_valid_or_refused_by_name():
    # bandwidth = 5e-324 Hz divided by zero; resolution = 5e-324 rad, bias = 1e308 rad, ... made
    # "cannot convert float infinity to integer"
    from rockiso.models.tilt_sensor import TiltSensorStepper

    from rockiso.models.tilt_sensor import TiltSensorParameters

    def evaluate(p):
        s = TiltSensorStepper(p)
        s.start(0.0, 0.01, 0.02, -0.01)
        return [s.advance_to(0.25 * (k + 1), 0.01 + 0.001 * k, 0.02, -0.01, 0.25 * k) for k in range(12)]

    assert _fuzz(TiltSensorParameters, evaluate) == []
