"""What the QzsIsolator FMU declares to a host (rockiso.fmu_src.traits; not packed into the FMU).

- Its base-motion extrapolation (rockiso.models.qzs_stepper, readme.md): with ``use_rate_inputs`` the
  quintic Hermite through theta, theta', theta'' at t_{n-1} and t_n, else the Newton quintic through
  the last 6 theta samples.
- Its cost model: a stiff damper makes its error-controlled DOPRI5 (``integrator`` 1) take about
  STIFF_EVALUATIONS_PER_RATE x the damping rate |d phi''/d phi'| evaluations per second of run.
"""
from __future__ import annotations

from rockiso.fmu_src.traits import FmuTraits, StepCost
from rockiso.models.qzs_dynamics import damping_rate, model_for
from rockiso.models.qzs_params import IsolatorParameters
from rockiso.models.validation import ParameterError, parameter_names

#: Evaluations per second of simulated time per unit of damping rate, measured in the FMU's own
#: stepper (models.qzs_stepper, 10 ms steps): 0.044 x the damping rate evaluations a step once the
#: damper limits the step (the correct-then-predict integrates each step twice), i.e. 6,566 a step
#: (13 ms) at c_t = 1e5 N m s/rad and 68,618 (131 ms) at c_t = 1e6: 27 minutes for the 120 s of
#: paper-T3-A3 (tests/test_stiff_damping.py checks it against the stepper's count).
STIFF_EVALUATIONS_PER_RATE = 4.4
#: s: one evaluation of the equations of motion, measured 1.9-3.2 us
SECONDS_PER_EVALUATION = 2.0e-6

_NAMES = frozenset(parameter_names(IsolatorParameters))


def extrapolation(parameter):
    if parameter("use_rate_inputs") in (True, 1, "true", "1"):
        return "hermite5", ("theta", "theta_dot", "theta_ddot")
    return "newton5", ("theta",)


def cost(values):
    if int(values.get("integrator", 1)) != 1:
        return None  # the fixed-step RK4's cost does not depend on the damper
    try:
        # model_for keeps the last parameter sets' models: building one took 1 ms of every run
        fields = tuple(sorted((n, float(v) if n != "stop_law" else int(v)) for n, v in values.items() if n in _NAMES))
        model = model_for("reduced" if int(values.get("model", 1)) == 2 else "full", fields)
        rate = damping_rate(model, lambda t: (0.0, 0.0, 0.0))
    except (ParameterError, ArithmeticError, ValueError, TypeError):
        return None  # the FMU itself says what is wrong with its parameters
    return StepCost(rate, STIFF_EVALUATIONS_PER_RATE * rate, SECONDS_PER_EVALUATION)


TRAITS = FmuTraits(extrapolation, cost)
