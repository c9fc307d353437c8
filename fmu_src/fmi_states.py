"""The FMI 2.0 co-simulation state machine of one FMU instance, as a table of allowed calls.

States and transitions follow FMI 2.0.x, section 4.2.4 (co-simulation calling sequence), reduced to
what a pythonfmu slave can observe (pythonfmu handles instantiate, free and reset itself: fmi2Reset
creates a new Python instance, so a reset instance starts again in INSTANTIATED)::

    INSTANTIATED --fmi2EnterInitializationMode--> INITIALIZATION_MODE
    INITIALIZATION_MODE --fmi2ExitInitializationMode--> STEP_COMPLETE
    STEP_COMPLETE --fmi2Terminate--> TERMINATED

A discarded step (a non-finite input, or a solution that became non-finite) commits nothing: the
instance stays in STEP_COMPLETE at the last accepted communication point, so a master may correct
its inputs or retry with a smaller step, as a rollback to that point would allow.

A call outside its states is refused with :class:`UsageError`, whose message names the call, the
state and the states where it is allowed. Value getters are allowed in every state: reading does not
change the instance, and pythonfmu's builder reads start values before any state exists.
"""
from __future__ import annotations

import enum


#: Two communication points closer than this (relative to max(1 s, |t|)) are the same point.
TIME_TOLERANCE = 1e-9


class UsageError(RuntimeError):
    """An FMI call the FMU does not allow in its current state (reported without a traceback)."""


class FmiState(enum.Enum):
    INSTANTIATED = "instantiated"
    INITIALIZATION_MODE = "initialization mode"
    STEP_COMPLETE = "stepComplete"
    TERMINATED = "terminated"


S = FmiState
#: call -> the states in which it is allowed. "set fixed parameter" and "set tunable parameter" are
#: fmi2SetXXX on a parameter of that variability; "set input" on an input; outputs are never set.
ALLOWED: dict[str, frozenset[FmiState]] = {
    "fmi2SetupExperiment": frozenset({S.INSTANTIATED}),
    "fmi2EnterInitializationMode": frozenset({S.INSTANTIATED}),
    "fmi2ExitInitializationMode": frozenset({S.INITIALIZATION_MODE}),
    "fmi2DoStep": frozenset({S.STEP_COMPLETE}),
    "fmi2Terminate": frozenset({S.STEP_COMPLETE}),
    "set fixed parameter": frozenset({S.INSTANTIATED, S.INITIALIZATION_MODE}),
    "set tunable parameter": frozenset({S.INSTANTIATED, S.INITIALIZATION_MODE, S.STEP_COMPLETE}),
    "set input": frozenset({S.INSTANTIATED, S.INITIALIZATION_MODE, S.STEP_COMPLETE}),
    "fmi2GetFMUstate": frozenset(S),
    "fmi2SetFMUstate": frozenset(S),
}
_DO_STEP_STATES = ALLOWED["fmi2DoStep"]
#: call -> the state it leads to when it succeeds (calls not listed keep the state).
NEXT: dict[str, FmiState] = {
    "fmi2EnterInitializationMode": S.INITIALIZATION_MODE,
    "fmi2ExitInitializationMode": S.STEP_COMPLETE,
    "fmi2Terminate": S.TERMINATED,
}
#: Advice for the usual mistakes, by (call, state).
_HINTS = {
    ("fmi2DoStep", S.INSTANTIATED): "fmi2DoStep called before fmi2ExitInitializationMode",
    ("fmi2DoStep", S.INITIALIZATION_MODE): "fmi2DoStep called before fmi2ExitInitializationMode",
    ("fmi2DoStep", S.TERMINATED): "fmi2DoStep called after fmi2Terminate (fmi2Reset first)",
}


class FmiStateMachine:
    """The current state of one instance and the checks of :data:`ALLOWED`."""

    def __init__(self) -> None:
        self.state = FmiState.INSTANTIATED

    @property
    def initialized(self) -> bool:
        """Past fmi2ExitInitializationMode (stepping or terminated)."""
        return self.state in (S.STEP_COMPLETE, S.TERMINATED)

    @property
    def in_initialization(self) -> bool:
        return self.state is S.INITIALIZATION_MODE

    @property
    def stepping(self) -> bool:
        """In a state that allows fmi2DoStep (checked every step, so without a table lookup)."""
        return self.state in _DO_STEP_STATES

    def allows(self, call: str) -> bool:
        return self.state in ALLOWED[call]

    def why_not(self, call: str) -> str:
        """The message for ``call`` refused in the current state."""
        hint = _HINTS.get((call, self.state))
        if hint:
            return hint
        where = ", ".join(sorted(s.value for s in ALLOWED[call]))
        return f"{call} is not allowed in state {self.state.value} (allowed in: {where})"

    def require(self, call: str) -> None:
        """Raise UsageError unless ``call`` is allowed now."""
        if not self.allows(call):
            raise UsageError(self.why_not(call))

    def done(self, call: str) -> None:
        """Record that ``call`` succeeded."""
        self.state = NEXT.get(call, self.state)
