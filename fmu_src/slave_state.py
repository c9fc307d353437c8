"""The FMU state of the base slave: what a state holds, and how a state given back is checked
before it is applied (the byte format itself: :mod:`.fmu_state`).

A state is the slave's declared variables, its FMI state and times, and the numbers of its
``dynamic_state`` (what a restored run needs to continue bit-identically). It is its own
serialization (bytes, immutable, restorable any number of times). The last few states an instance
wrote are restored without decoding; any other bytes are decoded and every entry checked (anyone
can recompute a CRC-32), then applied as a whole: a state refused half-way leaves the instance as
it was.

Imports are relative: the builder bundles this package as ``rockiso_<hash>/fmu_src/``.
"""
from __future__ import annotations

import math
from typing import Mapping

from ..models.validation import MAX_START_TIME_ABS, ParameterError, check_motion, check_value, numerical_reason
from . import fmu_state, model_description
from .fmi_states import TIME_TOLERANCE, FmiState
from .fmu_state import StateFormatError, StateValue
from .variables import CAST

#: The FMI states by their index in a state's ``fmi.state``
STATES = list(FmiState)
#: States an instance wrote (fmi2GetFMUstate) that it restores without decoding them (_restore).
OWN_STATES_KEPT = 8


class FmuStateSlave:
    """The base slave's FMU-state callbacks (pythonfmu's ``_get_fmu_state``, ``_set_fmu_state`` and
    the static (de)serializers), a base class of :class:`.base.RockisoSlave`, whose ``_guarded``,
    ``dynamic_state`` and ``restore_dynamic_state`` they use."""

    def _guid(self) -> str:
        return model_description.guid(self.modelName, model_description.build_hash() or f"source:{type(self).__module__}")

    def _state_values(self) -> dict[str, StateValue]:
        values: dict[str, StateValue] = {f"var.{n}": CAST[i.kind](getattr(self, n))
                                         for n, i in self.info.items()}
        values["fmi.state"] = STATES.index(self._fmi.state)
        values["fmi.start_time"] = float(self.start_time)
        values["fmi.next_time"] = float(self.next_time)
        for name, value in self.dynamic_state().items():
            values[f"slave.{name}"] = tuple(value) if isinstance(value, list) else value
        return values

    def _get_fmu_state(self) -> bytes:
        # the state is its own serialization: bytes, immutable, restorable any number of times
        return self._guarded(self._encode_state)

    def _encode_state(self) -> bytes:
        values = self._state_values()
        state = fmu_state.encode(self.modelName, self._guid(), values)
        # A state this instance wrote holds values it held, so restoring the very same bytes needs
        # neither decoding nor checking (a kept instance's reset is such a restore: rockiso.engines.
        # fmpy_instance). The last few are kept; any other bytes are decoded and checked.
        own = self._own_states
        own[state] = values
        while len(own) > OWN_STATES_KEPT:
            del own[next(iter(own))]
        return state

    def _set_fmu_state(self, state: bytes) -> None:
        try:
            self._guarded(self._restore, state)
        finally:  # restored or not, the state and the compiled step may have changed
            self._sync_thin_path()

    def _restore(self, state: bytes) -> None:
        """Set the instance to the state ``state``: its bytes decoded, every entry checked (a state
        is an input like any other: anyone can recompute its CRC-32), then applied as a whole; a
        state refused half-way leaves the instance as it was."""
        saved = self._state_values()
        values = self._own_states.get(state)
        if values is None:
            values = fmu_state.decode(state, self.modelName, self._guid(), like=saved)
            self._check_state(values)
        try:
            self._apply_state(values)
        except BaseException as exc:
            self._apply_state(saved)
            if isinstance(exc, StateFormatError):
                raise
            if isinstance(exc, (ArithmeticError, ValueError)):  # ParameterError too
                why = str(exc) if isinstance(exc, ParameterError) else numerical_reason(exc)
                raise StateFormatError(f"the state cannot be restored: {why}") from None
            raise

    def _check_state(self, values: Mapping[str, StateValue]) -> None:
        """Refuse (StateFormatError) a state whose declared variables, FMI state or times are not
        values this instance could hold: parameters inside their ranges, Real inputs and outputs
        finite and within their limits, a start time, and a next communication point that is NaN
        before initialization and finite, not before the start time, after it."""
        index = values["fmi.state"]
        if not 0 <= index < len(STATES):
            raise StateFormatError(f"the state's FMI state {index} is not one of 0 to {len(STATES) - 1}")
        try:
            for name, info in self.info.items():
                value = values[f"var.{name}"]
                if info.causality == "parameter":
                    info.check(value)
                elif info.kind == "real":
                    check_motion(name, value, info.unit, info.limit)
            check_value("fmi.start_time", values["fmi.start_time"], -MAX_START_TIME_ABS,
                        MAX_START_TIME_ABS, unit="s")
        except ParameterError as exc:
            raise StateFormatError(f"the state's {exc}") from None
        start, next_time = values["fmi.start_time"], values["fmi.next_time"]
        if STATES[index] in (FmiState.STEP_COMPLETE, FmiState.TERMINATED):
            if not (math.isfinite(next_time) and
                    next_time >= start - TIME_TOLERANCE * max(1.0, abs(start))):
                raise StateFormatError(f"the state's next communication point {next_time!r} s is not a "
                                       f"finite time at or after its start time {start!r} s")
        elif not math.isnan(next_time):
            raise StateFormatError(f"the state is of an instance before initialization, whose next "
                                   f"communication point is undefined (NaN), not {next_time!r} s")

    def _apply_state(self, values: Mapping[str, StateValue]) -> None:
        for name, info in self.info.items():
            setattr(self, name, CAST[info.kind](values[f"var.{name}"]))
        self._fmi.state = STATES[values["fmi.state"]]
        self.start_time = values["fmi.start_time"]
        self.next_time = values["fmi.next_time"]
        self.restore_dynamic_state({k[6:]: v for k, v in values.items() if k.startswith("slave.")})

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return state

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> bytes:
        # checked when set (_restore), in the instance that can report it; the native loader has
        # checked the envelope already
        return bytes(state)
