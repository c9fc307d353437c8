"""The data model of a scenario: components with connectors and parameters, connections, and the
experiment (start, stop, fixed step). It knows no file format (see reader and writer) and nothing
of the FMUs' contents (see rockiso.binding)."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import RockisoError
from .ssp_format import SSD_NAME

__all__ = ["Parameter", "Connector", "Component", "Connection", "Unit", "Scenario", "DataFile",
           "steps_for", "in_archive", "BASE_UNITS"]

#: The exponents of an SSP/FMI ``<BaseUnit>``, in this order.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Parameter:
    """One value of a ``.ssv`` parameter set; ``value`` is float, int, bool or str by ``type``."""

    name: str
    type: str
    value: float | int | bool | str
    description: str = ""
    origin: str = field(default="", compare=False)  # where the value came from, for messages


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str
    type: str
    unit: str | None = None  # <ssc:Real unit="..."/>: None when the connector states none


@dataclass(frozen=True)
class Unit:
    """A unit of the SSD's ``<ssd:Units>``: value in SI = factor * value + offset, with the base-unit
    exponents in the order of :data:`BASE_UNITS`."""

    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class DataFile:
    """A data file a scenario carries from outside its folder (``rockiso run --rao FILE``): ``path``
    is what is read, ``shown`` what the user named (in messages)."""

    path: Path
    shown: str


@dataclass
class Component:
    name: str
    source: str                       # as written in the SSD, e.g. "resources/SeaWave.fmu"
    connectors: list[Connector] = field(default_factory=list)
    parameters: dict[str, Parameter] = field(default_factory=dict)
    parameter_file: str | None = None  # as written, e.g. "resources/wave.ssv"
    description: str = ""

    @property
    def ssv_path(self) -> str:
        """The parameter file as written, or where a new one goes: ``resources/<component>.ssv``."""
        return self.parameter_file or f"resources/{self.name}.ssv"

    @property
    def model_identifier(self) -> str:
        """The FMU's name without directory and ``.fmu``: the key into the built FMUs."""
        return Path(self.source).stem

    def connector(self, name: str) -> Connector | None:
        return next((c for c in self.connectors if c.name == name), None)


@dataclass(frozen=True)
class Connection:
    """A connection; ``factor``/``offset`` are its ``<ssc:LinearTransformation>`` (end = factor *
    start + offset), ``suppress_unit_conversion`` its attribute of that name (see
    scenarios/README.md, "Units and conversions")."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0
    suppress_unit_conversion: bool = False
    transformed: bool = False  # a LinearTransformation is written (even if it is the identity)

    def __str__(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class Scenario:
    """A parsed scenario. ``root`` is the folder that holds SystemStructure.ssd (for an .ssp, the
    temporary folder it was unpacked into); ``origin`` is what the user named; ``unpacked`` keeps
    that temporary folder alive as long as the scenario (or a copy of it) lives."""

    name: str
    components: list[Component]
    connections: list[Connection]
    start_time: float = 0.0
    stop_time: float = 10.0
    step_size: float = 0.01
    description: str = ""
    root: Path | None = None
    origin: Path | None = None
    unpacked: object = field(default=None, repr=False, compare=False)  # a TemporaryDirectory
    units: dict[str, Unit] = field(default_factory=dict)  # <ssd:Units>, by name
    #: the DefaultExperiment's rockisostep:AdaptiveStep tolerance: run with an error-controlled step
    #: (``--step auto``) unless a step is given; None: the fixed baseStepSize
    step_tolerance: float | None = None
    #: data files from outside the scenario folder, by the plain name its String parameters use
    #: (e.g. SeaWave's ``rao_file``); they take the place of a file of that name in ``resources/``
    data: dict[str, DataFile] = field(default_factory=dict)
    #: the name its SystemStructure.ssd gives, where ``name`` is the case's own (a copied template,
    #: named by its folder: rockiso.case.case_name); None where they are the same
    ssd_name: str | None = None

    def component(self, name: str) -> Component | None:
        return next((c for c in self.components if c.name == name), None)

    @property
    def ssd_path(self) -> Path:
        return (self.root or Path(".")) / SSD_NAME

    @property
    def is_archive(self) -> bool:
        """Read from an .ssp (self-contained: its FMUs come from inside the archive)."""
        return self.unpacked is not None

    def in_origin(self, message: str) -> str:
        """A message about a file of an unpacked .ssp names it inside the archive
        (``x.ssp/resources/a.ssv``) rather than in the temporary folder it was unpacked into."""
        if not self.is_archive or self.origin is None:
            return message
        return in_archive(message, str(self.root), self.origin)

    def copy(self) -> "Scenario":
        """A copy whose components (their connectors and parameters) can be changed without
        changing this scenario. The leaves (Connector, Parameter, Connection, paths) are immutable,
        so copying the containers is a deep copy (copy.deepcopy took about 1 ms a run)."""
        comps = [replace(c, connectors=list(c.connectors), parameters=dict(c.parameters))
                 for c in self.components]
        # keep an unpacked .ssp alive as long as any copy lives
        return replace(self, components=comps, connections=list(self.connections))

    @property
    def n_steps(self) -> int:
        return steps_for(self.start_time, self.stop_time, self.step_size)

    def with_experiment(self, stop_time: float | None = None, step_size: float | None = None) -> "Scenario":
        new = self.copy()
        if step_size is not None:
            if not (math.isfinite(step_size) and step_size > 0):
                raise RockisoError(f"--step {step_size!r}: the step must be a positive number of seconds")
            new.step_size = float(step_size)
        if stop_time is not None:
            if not (math.isfinite(stop_time) and stop_time > new.start_time):
                raise RockisoError(f"--stop-time {stop_time!r}: must be a number of seconds after the "
                                   f"start time {new.start_time:g} s")
            new.stop_time = float(stop_time)
        try:
            steps_for(new.start_time, new.stop_time, new.step_size)  # checks the grid
        except RockisoError as exc:
            given = " ".join(f"{opt} {v!r}" for opt, v in (("--stop-time", stop_time), ("--step", step_size))
                             if v is not None)
            raise RockisoError(f"{given}: {exc}") from None
        return new


#: The most communication steps one run may take: a 3-hour sea state at 0.1 ms, or about an hour of
#: computing at this machine's 30-40 us a step; a run past it is refused before it starts.
MAX_STEPS = 10 ** 8


def steps_for(start: float, stop: float, step: float) -> int:
    """Number of macro steps; the stop time must sit on the grid start + n*step (to 1e-9 relative),
    and there are at most :data:`MAX_STEPS` of them."""
    if not (math.isfinite(step) and step > 0):
        raise RockisoError(f"the step {step!r} s must be a positive, finite number of seconds")
    if not (math.isfinite(start) and math.isfinite(stop) and stop > start):
        raise RockisoError(f"the stop time {stop!r} s must be a finite time after the start time {start!r} s")
    ratio = (stop - start) / step
    if not ratio <= MAX_STEPS:
        raise RockisoError(f"{start:g} s to {stop:g} s in steps of {step:g} s is {ratio:.4g} steps, more than "
                           f"the limit of {MAX_STEPS:.0e} steps a run: lengthen the step or shorten the run")
    n = round(ratio)
    if n < 1 or abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise RockisoError(f"stop time {stop:g} s is not start time {start:g} s plus a whole number of "
                           f"steps of {step:g} s")
    return int(n)


def in_archive(message: str, unpacked: str, archive: os.PathLike) -> str:
    """A message about a file of an unpacked .ssp names it inside the archive (``x.ssp/resources/a.ssv``)
    rather than in the temporary folder the archive was unpacked into."""
    return message.replace(unpacked.rstrip(os.sep) + os.sep, f"{archive}{os.sep}").replace(unpacked, str(archive))
