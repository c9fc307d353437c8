"""A small fmpy driver for FMU tests: one instance, its log messages captured, values by name.

Used by the FMU tests instead of a mock: it runs the real FMU binary through fmpy's FMI 2 API.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks


@lru_cache(maxsize=None)
def _unpacked(path: str):
    md = read_model_description(path)
    return md, extract(path)


class FmuInstance:
    """One co-simulation instance of an FMU file, with its log in ``messages`` as (status, text)."""

    def __init__(self, path, instance_name: str = "instance", logging: bool = True):
        self.md, unzip_dir = _unpacked(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        # keep the callback objects alive as long as the instance
        self._log_cb = fmi2CallbackLoggerTYPE(
            lambda env, name, status, category, msg: self.messages.append((status, msg.decode())))
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._log_cb
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip_dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging)
        self.vr = {n: v.valueReference for n, v in self.vars.items()}

    def set(self, **values) -> None:
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.slave.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.slave.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.slave.setBoolean([v.valueReference], [bool(value)])
            elif v.type == "String":
                self.slave.setString([v.valueReference], [str(value)])
            else:
                raise TypeError(f"{name}: type {v.type}")

    def get(self, *names):
        return self.slave.getReal([self.vr[n] for n in names])

    def initialize(self, t0: float = 0.0, **params) -> "FmuInstance":
        self.slave.setupExperiment(startTime=t0)
        self.slave.enterInitializationMode()
        self.set(**params)
        self.slave.exitInitializationMode()
        return self

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()

    def run_times(self, outputs, times, inputs=(), motion=None) -> np.ndarray:
        """Step an initialised instance through the communication points ``times`` (any spacing),
        setting ``inputs`` to ``motion(t_k)`` before each step from t_k; rows (t, *outputs), the first
        one at times[0]. The one stepping loop of the FMU tests."""
        out_vr = [self.vr[n] for n in outputs]
        in_vr = [self.vr[n] for n in inputs]
        rows = np.empty((len(times), 1 + len(outputs)))
        rows[0] = [times[0], *self.slave.getReal(out_vr)]
        for i in range(len(times) - 1):
            t = float(times[i])
            if in_vr:
                self.slave.setReal(in_vr, list(motion(t)))
            self.slave.doStep(t, float(times[i + 1]) - t)
            rows[i + 1] = [times[i + 1], *self.slave.getReal(out_vr)]
        return rows

    def run_grid(self, outputs, step: float, t_end: float, t0: float = 0.0, inputs=(),
                 motion=None) -> np.ndarray:
        """:meth:`run_times` on the fixed grid t_k = t0 + k step up to t_end."""
        n = int(round((t_end - t0) / step))
        return self.run_times(outputs, [t0 + k * step for k in range(n + 1)], inputs, motion)


def run_isolator(fmu: FmuInstance, excitation, t_end: float, step: float, rate_inputs: bool,
                 outputs=("phi",)) -> tuple[np.ndarray, np.ndarray]:
    """Drive an initialized QzsIsolator with theta(t) (and its rates if ``rate_inputs``) on
    t_n = n*step; returns t (n+1,) and the outputs (n+1, len(outputs)), row 0 at t = 0."""
    inputs = ("theta", "theta_dot", "theta_ddot") if rate_inputs else ("theta",)
    rows = fmu.run_grid(outputs, step, t_end, inputs=inputs,
                        motion=excitation if rate_inputs else (lambda t: excitation(t)[:1]))
    return rows[:, 0], rows[:, 1:]


def is_finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def rejected_messages(path, **params) -> str:
    """The log of an instance given ``params`` in initialization mode, which must refuse them (at the
    set or at fmi2ExitInitializationMode): the messages joined by newlines."""
    import pytest

    f = FmuInstance(path)
    f.slave.setupExperiment(startTime=0.0)
    f.slave.enterInitializationMode()
    with pytest.raises(Exception):
        f.set(**params)
        f.slave.exitInitializationMode()
    return "\n".join(m for _, m in f.messages)
