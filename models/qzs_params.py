"""Parameters of the dual-parallelogram QZS rocking isolator, in SI units.

Defaults are Table 1 of Wang, Gao, Hu, Li (Appl. Sci. 2017, 7(4), 367), converted from mm to m, with
the corrections of ``docs/derivation.md`` (sections 1.3 and 2):

* ``d3`` (spring attachment offset along the T-stems) is the paper's ``l3/20`` = 12.125 mm.
* ``l5`` (the spring's free length) is derived by default: the paper states the spring is unstressed
  at the central position, so ``l5 = l4 + sqrt(2) d3`` (299.167 mm; Table 1 rounds it to 299.17 mm).
  Given explicitly, another l5 pre-loads the spring and adds a linear torsional stiffness
  k sqrt(2) l4 d3 (l5 - l_s(0))/l_s(0).
* ``h`` (load centre of mass below the platform's rotation centre o2; h > 0 means below) defaults to
  the critical height h_c = -36.870 mm at which gravity's torque vanishes identically, plus ``dh``.
* ``dh`` (the load height's offset from the critical height of the payload carried, h = h_c + dh)
  is how a design states the load height: changing the payload (m0, Iz0) keeps the design, where a
  fixed h would topple a heavier payload (h_c moves with the masses). Given h, dh is h - h_c; given
  neither, dh = 0 (the paper's h = h_c).

Sign conventions: theta (base) and phi (platform) are absolute angles, counter-clockwise positive;
psi = phi - theta is the relative angle through which every joint of the linkage turns.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from collections.abc import Iterable, Mapping
from typing import Any

from .validation import ParameterError, derive, describe_values, parameter_names, spec, validate_dataclass

POSITIVE = dict(lo=0.0, lo_open=True)
# Every field has a physical range, both ends: a value a field can never take in a
# rocking isolator on a ship is refused where it enters (IsolatorParameters, the FMU's fmi2SetReal and
# its modelDescription's min/max, --set, sweeps' --param), not after it overflowed a derivation or
# stalled an integration (g = 1e300, r_b = 1e300 were taken). The ranges are generous: they only
# exclude what is no isolator.
# Physically meaningful floors instead of "> 0": a link or a body of this mechanism is not shorter
# than 1 mm or lighter than 1 g, and values near 0 (l1 = 5e-324 m, m0 = 1e-300 kg) only made the
# statics singular or overflow.
MIN_LENGTH = 1e-3  # m
MIN_MASS = 1e-3  # kg
#: The longest link: 10 m, a mechanism 50 times Table 1's (whose links are 0.2-0.36 m).
MAX_LENGTH = 10.0  # m
#: The heaviest body: 100 t, a payload beyond any a deck-mounted isolator carries (Table 1's is 30 kg).
MAX_MASS = 1e5  # kg
#: The largest centroidal inertia of one body: MAX_MASS at a radius of gyration of MAX_LENGTH. No
#: floor above 0: a body's centroidal inertia may be as small as a point mass's (I_eff is dominated
#: by the m d^2 terms), so Iz > 0 stays open.
MAX_INERTIA = MAX_MASS * MAX_LENGTH ** 2  # kg.m2
#: The reduced model's inertia I_phi about the rotation point (Eq. 17: I1 - I3): eight bodies of
#: MAX_MASS at up to 2 MAX_LENGTH from it plus their own inertias stay below 1e9 kg.m2; its floor,
#: 1e-6 kg.m2 (1 g at 3 cm), since the reduced model divides its torque by I_phi.
MIN_REDUCED_INERTIA, MAX_REDUCED_INERTIA = 1e-6, 1e9  # kg.m2
#: Bearing radius for joint friction: from a 0.1 mm pin to a 1 m slewing ring.
MIN_BEARING_RADIUS, MAX_BEARING_RADIUS = 1e-4, 1.0  # m
#: The sum of the joints' static reactions: 8 MAX_MASS bodies under MAX_GRAVITY give 8e7 N, and the
#: linkage's statics multiply the weight by about 4 (1533 N for Table 1's 39 kg): 1e10 N leaves room.
MAX_JOINT_LOAD = 1e10  # N
#: Coulomb friction's regularisation rate: from 1e-6 rad/s (practically the sign function: below, the
#: tanh's slope T_f/rate only makes the equations stiff) to 10 rad/s (beyond any rocking rate, where
#: the "friction" is a viscous damper).
MIN_FRICTION_RATE, MAX_FRICTION_RATE = 1e-6, 10.0  # rad/s
#: Gravity: 0.1 to 100 m/s2 covers every body a ship could sail on (Titan's 1.35 m/s2, Earth's
#: 9.81, Jupiter's cloud tops 24.8) and a test rig's reduced gravity; g = 0 leaves the critical height
#: undefined.
MIN_GRAVITY, MAX_GRAVITY = 0.1, 100.0  # m/s2
#: The reduced model's torque coefficients lambda1..3 (of psi^3, psi^5, psi^7; either sign): their
#: Taylor values are 0.026, -0.0055, 3.5e-4 N.m for Table 1 and 1.3e4, -2.7e3, 174 N.m with the
#: stiffest spring (MAX_STIFFNESS); 1e9 N.m bounds them with the longest links too.
MAX_TORQUE_COEFFICIENT = 1e9  # N.m
#: The stiffest spring accepted: springs of this size are below 1e6 N/m, and 1e8 N/m leaves room
#: (measured: up to 1e8 N/m the fixed 10 ms RK4 stayed within 3e-7 rad of a 1 ms one
#: over a sea-state-5 minute, and the error-controlled default runs it), while k = 1e308 ran to
#: phi = 4e303 rad with every status OK.
MAX_STIFFNESS = 1e8  # N/m
#: End stop laws (IsolatorParameters.stop_law).
STOP_NONE, STOP_LINEAR, STOP_HUNT_CROSSLEY = 0, 1, 2
STOP_LAWS = {STOP_NONE: "none", STOP_LINEAR: "linear spring-dashpot",
             STOP_HUNT_CROSSLEY: "Hunt-Crossley"}
#: The stiffest stop accepted: 1e6 N m/rad on I_eff = 0.64 kg m2 is a contact period of 5 ms,
#: which the error control resolves in tens of steps per contact; far stiffer stops only make every
#: contact cost more steps than an fmi2DoStep may take (qzs_stepper.MAX_STEPS).
#: N.s/m, N.m.s/rad: the largest damping coefficient (c, c_t, c_paper) a model takes. Far beyond any
#: damper of this isolator (its defaults are 10 and 0; c_t = 1e3 makes the platform follow the base
#: within a millisecond). The monolithic solve takes any of them in bounded time (Radau where stiff,
#: qzs_dynamics.choose_method); a co-simulation, whose FMU integrates explicitly, is refused up front
#: past rockiso.run.MAX_ISOLATOR_EVALUATIONS.
MAX_DAMPING = 1e6
#: m: the largest |dh| = |h - h_c|: twice the range of h itself (|h| <= 0.5 m), so that every h within
#: its range is some h_c + dh; h's own range is checked after the derivation.
MAX_DH = 1.0
#: m: how closely h and dh given together must agree (h = h_c + dh) to be taken as one statement.
DH_AGREEMENT = 1e-12
MAX_STOP_STIFFNESS = 1e6  # N.m/rad
MAX_STOP_DAMPING = 1e6  # N.m.s/rad
MAX_STOP_ALPHA = 1e3  # s/rad


class ConflictError(ParameterError):
    """Two parameters that say the same thing differently (h and dh): the message says both."""

    def __init__(self, name: str, value: Any, why: str, unit: str = ""):
        self.name, self.value, self.valid, self.unit = name, value, why, unit
        ValueError.__init__(self, why)


def _length(default_mm: float, what: str):
    # via the decimal string, so that 159.7 mm is the double nearest 0.1597 m
    return spec(float(f"{default_mm!r}e-3"), "m", what, lo=MIN_LENGTH, hi=MAX_LENGTH)


def _mass(default: float, what: str):
    return spec(default, "kg", what, lo=MIN_MASS, hi=MAX_MASS)


def _inertia(default: float, what: str):
    return spec(default, "kg.m2", f"centroidal moment of inertia of {what}", hi=MAX_INERTIA,
                **POSITIVE)


@dataclass(frozen=True)
class IsolatorParameters:
    """Every parameter of the isolator (full mechanism and reduced model), SI units.

    ``l5``, ``h``, ``joint_load``, ``I_phi`` and ``lambda1..3`` given as ``None`` are derived: l5 from
    l4 and d3 (unstressed spring), h from the masses (critical height), joint_load from the statics of the linkage, I_phi from Eq. (17)'s I1 - I3 read "about the rotation point", lambda1..3 from the exact
    Taylor series of the torque at theta = 0. Construct with keyword arguments; invalid values raise
    :class:`~.validation.ParameterError` naming the field, the value and the valid range.
    """

    # geometry (Table 1)
    l1: float = _length(200.0, "rocking rod length")
    l2: float = _length(200.0, "parallelogram base link A1A4 length")
    l3: float = _length(242.5, "T-frame stem length")
    l4: float = _length(282.02, "platform length C1C2")
    R: float = _length(362.0, "height of the platform rotation centre o2 above the base pivot O")
    L: float = _length(200.0, "distance between the fixed pivots A4 and B4")
    H: float = _length(110.0, "height of the fixed pivots A4, B4 above O")
    d1: float = _length(141.01, "distance from o2 down to the platform (l4/2)")
    d2: float = _length(159.7, "distance from o2 to the T-frame centre of mass along the stem")
    d3: float = _length(12.125, "spring attachment offset from C1, C2 along the T-stems (l3/20)")
    l5: float = spec(None, "m", "spring free length (default: l4 + sqrt(2) d3, unstressed at psi = 0)",
                     lo=MIN_LENGTH, hi=MAX_LENGTH)
    # masses (Table 1): 0 load, 1 3 5 7 rods, 2 6 T-frames, 4 platform
    m0: float = _mass(30.0, "load mass")
    m1: float = _mass(0.72, "rod A1A2 mass")
    m2: float = _mass(2.45, "T-frame A2A3C1 mass")
    m3: float = _mass(0.72, "rod A3A4 mass")
    m4: float = _mass(1.50, "platform C1C2 mass")
    m5: float = _mass(0.72, "rod B1B2 mass")
    m6: float = _mass(2.45, "T-frame B2B3C2 mass")
    m7: float = _mass(0.72, "rod B3B4 mass")
    Iz0: float = _inertia(0.3215, "the load")
    Iz1: float = _inertia(0.0038, "rod A1A2")
    Iz2: float = _inertia(0.0196, "T-frame A2A3C1")
    Iz3: float = _inertia(0.0038, "rod A3A4")
    Iz4: float = _inertia(0.0097, "the platform")
    Iz5: float = _inertia(0.0038, "rod B1B2")
    Iz6: float = _inertia(0.0196, "T-frame B2B3C2")
    Iz7: float = _inertia(0.0038, "rod B3B4")
    # load placement, spring, damping, friction
    h: float = spec(None, "m", "load centre of mass below o2 (h > 0: below; default: h_c + dh, the "
                    "critical height of the payload carried plus dh)", lo=-0.5, hi=0.5)
    dh: float = spec(None, "m", "load height's offset from the critical height of the payload carried: "
                     "h = h_c + dh (default: 0, or h - h_c when h is given)", lo=-MAX_DH, hi=MAX_DH)
    k: float = spec(200.0, "N/m", "spring stiffness", lo=0.0, hi=MAX_STIFFNESS)
    c: float = spec(10.0, "N.s/m", "viscous damper along the spring axis", lo=0.0, hi=MAX_DAMPING)
    c_t: float = spec(0.0, "N.m.s/rad", "torsional viscous damping on the relative rate psi'", lo=0.0,
                      hi=MAX_DAMPING)
    c_paper: float = spec(0.0, "N.s/m", "the paper's literal damper on |d(M - N)/dt|^2 (Eq. 14)",
                          lo=0.0, hi=MAX_DAMPING)
    mu: float = spec(0.0, "1", "joint (bearing) friction coefficient (the paper: 8e-4)", lo=0.0, hi=1.0)
    r_b: float = spec(0.005, "m", "bearing radius for joint friction (assumed; not in the paper)",
                      lo=MIN_BEARING_RADIUS, hi=MAX_BEARING_RADIUS)
    joint_load: float = spec(None, "N", "sum of the static reaction magnitudes over the 10 joints "
                             "(default: from the statics of the linkage, 1533 N)", lo=0.0,
                             hi=MAX_JOINT_LOAD)
    friction_rate: float = spec(1e-3, "rad/s", "regularisation rate of Coulomb friction "
                                "(torque = T_f tanh(psi'/friction_rate))", lo=MIN_FRICTION_RATE,
                                hi=MAX_FRICTION_RATE)
    g: float = spec(9.81, "m/s2", "gravitational acceleration", lo=MIN_GRAVITY, hi=MAX_GRAVITY)
    # reduced model, Eq. (17)
    I_phi: float = spec(None, "kg.m2", "reduced-model inertia (default: I1 - I3 = 0.358)",
                          lo=MIN_REDUCED_INERTIA, hi=MAX_REDUCED_INERTIA)
    lambda1: float = spec(None, "N.m", "reduced-model torque coefficient of psi^3 (default: Taylor)",
                           lo=-MAX_TORQUE_COEFFICIENT, hi=MAX_TORQUE_COEFFICIENT)
    lambda2: float = spec(None, "N.m", "reduced-model torque coefficient of psi^5 (default: Taylor)",
                           lo=-MAX_TORQUE_COEFFICIENT, hi=MAX_TORQUE_COEFFICIENT)
    lambda3: float = spec(None, "N.m", "reduced-model torque coefficient of psi^7 (default: Taylor)",
                           lo=-MAX_TORQUE_COEFFICIENT, hi=MAX_TORQUE_COEFFICIENT)
    # end stop: a travel limit on psi, off by default (stop_law = 0); see docs/physics.md
    # "End stops". "Off" is its own switch, not a special psi_limit (0 or infinity): a limit of 0 is
    # an error, and every limit stays a finite number that modelDescriptions, .ssv files and sweeps
    # carry as it is.
    stop_law: int = spec(STOP_NONE, "1", "end stop on psi: 0 = none (default), 1 = linear "
                         "spring-dashpot, 2 = Hunt-Crossley", STOP_NONE, STOP_HUNT_CROSSLEY,
                         kind="integer")
    psi_limit: float = spec(math.radians(30.0), "rad", "travel limit: the stop acts where "
                            "|psi| > psi_limit (with stop_law 1 or 2)", lo=0.0, hi=math.pi,
                            lo_open=True)
    stop_stiffness: float = spec(100.0, "N.m/rad", "the stop's stiffness k_s: torque k_s delta at "
                                 "a penetration delta = |psi| - psi_limit", lo=0.0,
                                 hi=MAX_STOP_STIFFNESS, lo_open=True)
    stop_damping: float = spec(0.3, "N.m.s/rad", "the linear stop's dashpot c_s (stop_law 1): "
                               "torque k_s delta + c_s delta'", lo=0.0, hi=MAX_STOP_DAMPING)
    stop_alpha: float = spec(0.3, "s/rad", "Hunt-Crossley's damping factor alpha (stop_law 2): "
                             "torque k_s delta (1 + 3/2 alpha delta'), never pulling", lo=0.0,
                             hi=MAX_STOP_ALPHA)

    # Which of DERIVED were given as None and filled in (so that replace() derives them again).
    _derived: frozenset = dataclasses.field(default=frozenset(), init=False, repr=False,
                                            compare=False)

    def __post_init__(self) -> None:
        derived = frozenset(n for n in DERIVED + PLACEMENT if getattr(self, n) is None)
        validate_dataclass(self, skip=derived)
        object.__setattr__(self, "_derived", derived)
        # Order matters: I_phi depends on h; the lambdas on the geometry and k only. A numerical
        # failure in a derivation (a singular linkage, an overflow) names what was being derived and
        # the parameters given among its sources (validation.derive).
        from . import qzs_mechanism as mech

        def derive_field(name, fn):
            return derive(name, DERIVED_FROM[name], self, DERIVED_SOURCES[name], fn)

        # h = h_c + dh: the one of the two not given follows from the other (dh = 0 given neither)
        h_c = derive_field("h", lambda: mech.critical_height(self))
        if "h" in derived:
            object.__setattr__(self, "h", h_c + (0.0 if "dh" in derived else self.dh))
        if "dh" in derived:
            object.__setattr__(self, "dh", 0.0 if "h" in derived else self.h - h_c)
        elif "h" not in derived and abs(self.h - (h_c + self.dh)) > DH_AGREEMENT:
            raise ConflictError("dh", self.dh, f"dh = {self.dh!r} m and h = {self.h!r} m both place the load, "
                                f"at different heights (h_c = {h_c!r} m for these masses, so h = h_c + dh "
                                f"would be {h_c + self.dh!r} m): give one of them", "m")
        if "l5" in derived:
            object.__setattr__(self, "l5", derive_field("l5", self.spring_free_length_unstressed))
        if "joint_load" in derived:
            object.__setattr__(self, "joint_load", float(derive_field(
                "joint_load", lambda: mech.static_joint_loads(self).sum())))
        if "I_phi" in derived:
            object.__setattr__(self, "I_phi", derive_field("I_phi", lambda: mech.reduced_inertia(self)))
        if derived & {"lambda1", "lambda2", "lambda3"}:
            # The spring part only: Eq. (17)'s torque has no gravity term.
            lam = derive_field(min(derived & {"lambda1", "lambda2", "lambda3"}),
                               lambda: mech.taylor_coefficients(self, gravity=False))
            for name in ("lambda1", "lambda2", "lambda3"):
                if name in derived:
                    object.__setattr__(self, name, lam[name])
        try:
            # a dh derived from a given h is a report of where h lies, not a design: not range-checked
            validate_dataclass(self, skip=derived & set(PLACEMENT))
        except ParameterError as exc:
            if exc.name not in derived:
                raise
            given = describe_values(self, DERIVED_SOURCES[exc.name])
            raise ParameterError(exc.name, exc.value, f"{exc.valid}; {exc.name} was derived from "
                                 f"{DERIVED_FROM[exc.name]}{f'; given {given}' if given else ''}: "
                                 f"give {exc.name} explicitly or change those", exc.unit) from None

    def replace(self, **changes) -> "IsolatorParameters":
        """A copy with some fields changed; derived fields not given are derived again."""
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
              if f.init and f.name not in self._derived}
        kw.update(changes)
        return IsolatorParameters(**kw)

    def derived_fields(self) -> frozenset:
        """The fields that were derived rather than given."""
        return self._derived

    def spring_free_length_unstressed(self) -> float:
        """l4 + sqrt(2) d3 [m]: the free length at which the spring is unstressed at psi = 0."""
        return self.l4 + math.sqrt(2.0) * self.d3


#: The former name, kept so that scripts written against rockiso 0.1 keep working.
IsolatorParams = IsolatorParameters


@functools.lru_cache(maxsize=1)
def default_parameters() -> IsolatorParameters:
    """``IsolatorParameters()``, built once: it derives h, the joint load and the Taylor
    coefficients (about 1 ms), and every FMU instance needs the defaults (frozen, so shared)."""
    return IsolatorParameters()

#: Fields that may be given as None and are then derived from the others.
DERIVED = ("l5", "h", "joint_load", "I_phi", "lambda1", "lambda2", "lambda3")
#: The load height's offset from the critical height: None is derived too (0, or h - h_c given h), but
#: it is a design's own statement, not a derivation of others (see :func:`resolve`).
PLACEMENT = ("dh",)
GEOMETRY = ("l1", "l2", "l3", "l4", "R", "L", "H", "d1", "d2", "d3")
MASSES = tuple(f"m{i}" for i in range(8))
INERTIAS = tuple(f"Iz{i}" for i in range(8))
#: The parameters each derived field is computed from (named in its errors when they were given).
DERIVED_SOURCES = {"l5": ("l4", "d3"), "h": MASSES + GEOMETRY + ("dh",), "dh": MASSES + GEOMETRY + ("h",),
                   "joint_load": MASSES + GEOMETRY + ("l5", "h", "k", "g"),
                   "I_phi": INERTIAS + MASSES + GEOMETRY + ("h",),
                   **{f"lambda{i}": ("k", "l5") + GEOMETRY for i in (1, 2, 3)}}
DERIVED_FROM = {"l5": "l4 and d3", "h": "the masses m0..m7, the geometry (the critical height h_c) and dh",
                "dh": "h and the critical height of the masses m0..m7",
                "joint_load": "the masses and the geometry (statics)",
                "I_phi": "the inertias, masses and h (Eq. 17's I1 - I3)",
                **{f"lambda{i}": "k and the geometry (Taylor series)" for i in (1, 2, 3)}}


class StartValueError(ParameterError):
    """A derived parameter set to exactly its start value while the parameters given derive another
    value for it: whether it was meant (honour it) or written back by an importer (derive it) cannot
    be told, so neither is done silently."""

    def __init__(self, name: str, value: float, derived: float, given: str, unit: str = ""):
        self.name, self.value, self.unit, self.derived = name, value, unit, derived
        u = f" {unit}" if unit and unit != "1" else ""
        instead = " or set dh (h = h_c + dh, kept as the payload changes)" if name == "h" else ""
        self.valid = (f"{name} = {value!r}{u} is its start value, derived from {DERIVED_FROM[name]} at the "
                      f"defaults, but with the parameters given ({given or 'none'}) it derives as {derived!r}{u}: "
                      f"leave {name} unset to derive it{instead}, or give it another value to fix it")
        ValueError.__init__(self, self.valid)


def resolve(values: Mapping[str, Any], given: Iterable[str], starts: Mapping[str, Any]) -> IsolatorParameters:
    """The isolator a host's settings make, as the QzsIsolator FMU builds it at initialization.

    ``values``: every field's current value (names that are no field are ignored); ``given``: the
    fields the host set; ``starts``: their declared start values. A derived field (:data:`DERIVED`)
    that was not set is derived from the others. Set to another value than its start, it is
    honoured. Set to exactly its start value (an importer may write every start value back, or a user
    may mean it), it is honoured when the derivation gives that value too, and refused in one line
    (:class:`StartValueError`) when it gives another: it is never silently replaced. The load
    height: h = h_c + dh with the host's dh, unless h is given (then dh = h - h_c); h and dh both set
    to other values than their starts must agree (:class:`ConflictError`)."""
    fields = set(parameter_names(IsolatorParameters))
    given = set(given) & fields
    explicit = {n for n in given if n not in DERIVED + PLACEMENT or values[n] != starts[n]}
    kw = {n: values[n] for n in fields if n not in DERIVED or n in explicit}
    if "h" in explicit and "dh" not in explicit:
        kw["dh"] = None  # h is given: dh is where it lies, h - h_c
    return _resolved(tuple(sorted(kw.items())), frozenset((given - explicit) & set(DERIVED)),
                     tuple(sorted((n, starts[n]) for n in DERIVED if n in given)))


@functools.lru_cache(maxsize=64)
def _resolved(kw: tuple, start_valued: frozenset, starts: tuple) -> IsolatorParameters:
    # an FMU initializes several times per run, and a sweep's runs repeat the same settings: the
    # derivations (about 1 ms) once per settings (frozen parameters: sharing them is safe)
    params = IsolatorParameters(**dict(kw))
    start = dict(starts)
    for name in (n for n in DERIVED if n in start_valued):  # h before what derives from it
        derived = getattr(params, name)
        if derived != start[name]:
            spec_unit = next(f.metadata["unit"] for f in dataclasses.fields(IsolatorParameters) if f.name == name)
            raise StartValueError(name, start[name], derived, describe_values(params, DERIVED_SOURCES[name]),
                                  spec_unit)
    return params


def resolve_settings(settings: Mapping[str, Any], defaults: IsolatorParameters | None = None) -> IsolatorParameters:
    """:func:`resolve` of the fields ``settings`` sets over ``defaults`` (default :func:`default_parameters`):
    what an FMU with those defaults builds from a host that set ``settings`` (a scenario's parameters)."""
    d = default_parameters() if defaults is None else defaults
    starts = {n: getattr(d, n) for n in parameter_names(IsolatorParameters)}
    return resolve({**starts, **settings}, settings.keys(), starts)
