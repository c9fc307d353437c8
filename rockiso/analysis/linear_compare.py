"""How far linear models are from the co-simulated isolator: ``rockiso linear SCENARIO``.

A scenario is run (fmpy engine); its recorded theta(t) is fed through python-control's
``forced_response`` of linear references built from the scenario's own isolator parameters (the
.ssv and the --set values, exactly what the FMU got). Each reference says what of the mechanism it
keeps and what it drops (``keeps``, ``drops``, ``matched`` in the JSON, the verdict and the plots):

* ``linearised`` -- the mechanism linearised about the central position (:mod:`rockiso.analysis.linear`):
  inertia I_eff, inertial coupling C(0), gravity on the absolute angle, the tangent stiffness and
  damping at psi = 0;
* ``equivalent_linear`` -- the same transfer function with the spring's stiffness and every damping
  torque replaced by their first-harmonic (describing-function) equivalents at the co-simulated
  relative amplitude rho = sqrt2 rms(psi - mean psi) (and, for the friction, the rate amplitude
  sqrt2 rms(psi')) over the steady state: the amplitude of a sine with the run's rms, so that one
  rule serves harmonic and irregular seas;
* ``coupled_spring_damper`` -- a linear isolator like for like with the mechanism: its inertia I_eff
  and inertial coupling C(0) theta'', one spring and one damper on the relative angle,
  (-C s^2 + c s + K)/(I_eff s^2 + c s + K), K the secant of the static torque curve over the run's
  stroke (the odd part of M_t(rho)/rho, gravity and spring; the tangent at the centre would be zero
  at the QZS height h_c and give no isolator at all) and c the equivalent damping of
  ``equivalent_linear``. Full mechanism only: the reduced model (Eq. 17) has no inertial coupling,
  so there it would be ``spring_damper``;
* ``spring_damper`` -- the conventional linear isolator without the coupling, (c s + K)/(I s^2 + c s + K),
  the same K, c and inertia (I_eff, or I_phi for the reduced model). Beside ``coupled_spring_damper``
  it shows what the inertial coupling costs: without it nothing bounds the isolation above the
  resonance, with it the transmissibility floor is C/I_eff.

Each is compared with the co-simulated phi(t) over the steady state (the second half of the run, as
in ``rockiso run``'s summary): rms, reduction (1 - A_phi/A_theta with the steady half peak-to-peak
amplitudes), rms reduction, and the rms error against phi(t). Then the transfer function
(:mod:`.linear_spectra`): a harmonic base motion (a *tone*) is compared at its one frequency, by the
first harmonics over the whole periods that end the run; a broadband one (a sea, a chirp) by Welch's
H1 estimate with its coherence, over the bins where the coherence reaches the stated threshold
(bands never span a bin that does not). A model is *within* where its own estimate (its forced
response through the same estimator, so that both carry the same window leakage) is within
:data:`VERDICT_TOLERANCE` of the co-simulation's magnitude.

Angles in rad in the API and JSON, degrees in the printed text and the plots; frequencies in Hz.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np

from ..errors import RockisoError
from ..models import qzs_mechanism as mech
from ..models.qzs_harmonic import (equivalent_polynomial_stiffness, equivalent_spring_stiffness,
                                   relative_damping)
from ..case import isolator_parameters
from ..models.qzs_params import DERIVED, IsolatorParameters
from ..models.validation import ParameterError, parameter_names
from .linear import (coupled_spring_damper, linear_damping, linearised_full_mechanism,
                     linearised_reduced_model, spring_damper)
from .linear_plan import (MIN_STEADY_PERIODS, MIN_TONE_PERIODS, base_motion, check_run_length,
                          check_steady_periods, most_steady_periods)
from .linear_spectra import (TransferEstimate, WelchSettings, bands, steady, tone_frequency, tone_response,
                             transfer_estimate)
from ..files import atomic_write_files
from ..plots import linear_time_figure, linear_transfer_figure, png
from ..run import prepare, run_bound

__all__ = ["isolator_params", "component_parameters", "component_model", "LinearModel", "linear_models", "RecordedRun", "LinearComparison", "compare",
           "run_linear", "VERDICT_TOLERANCE", "transfer_estimate", "check_steady_periods",
           "most_steady_periods", "check_run_length", "MIN_STEADY_PERIODS", "MIN_TONE_PERIODS"]

#: Relative tolerance of the verdict: a model is "within" where ||G| - |H_emp|| <= 10 % |H_emp|.
VERDICT_TOLERANCE = 0.10
_FIELDS = frozenset(parameter_names(IsolatorParameters))


def isolator_params(values: dict, origin: dict | None = None) -> IsolatorParameters:
    """IsolatorParameters from a QzsIsolator's FMU parameter values {name: value}, as the FMU builds them:
    names that are not IsolatorParameters fields (model, use_rate_inputs, phi0, phi_dot0, max_substep)
    are left out, and a derived parameter (h, l5, joint_load, I_phi, lambda1..3) counts as given only
    if set to something else than its derived default. A rejected value names where it came from."""
    defaults = IsolatorParameters()
    kw = {}
    for name, value in values.items():
        if name not in _FIELDS:
            continue
        if name in DERIVED and value == getattr(defaults, name):
            continue
        kw[name] = float(value)
    try:
        return IsolatorParameters(**kw)
    except ParameterError as exc:
        origin = origin or {}
        where = origin.get(exc.name)
        if where:
            raise RockisoError(f"{where}: {exc}") from None
        # a derived parameter out of range: say which given values it came from
        given = [origin[n] for n in kw if origin.get(n)]
        raise RockisoError(f"{exc}" + (f" (given: {', '.join(given)})" if given else "")) from None


def component_parameters(component) -> IsolatorParameters:
    """The IsolatorParameters a bound QzsIsolator component's FMU initializes with, by the FMU's own
    rule (rockiso.case.isolator_parameters: the scenario's values over the FMU's start values, h =
    h_c + dh of its payload unless h is given, derived values). A refused value names where it came
    from."""
    origin = {n: p.origin for n, p in component.component.parameters.items()}
    try:
        return isolator_parameters(component)
    except ParameterError as exc:
        where = origin.get(exc.name)
        if where:
            raise RockisoError(f"{where}: {exc}") from None
        given = [o for o in origin.values() if o]
        raise RockisoError(f"{exc}" + (f" (given: {', '.join(given)})" if given else "")) from None


def component_model(component) -> str:
    """"full" or "reduced": a bound QzsIsolator component's ``model`` parameter (the scenario's, else
    its FMU's start value)."""
    p = component.component.parameters.get("model")
    if p is not None:
        value = p.value
    else:
        v = component.variables.get("model")
        value = v.start if v is not None and v.start is not None else 1
    return "reduced" if int(value) == 2 else "full"


# --------------------------------------------------------------------------------- references

@dataclass
class LinearModel:
    """One linear reference: a python-control transfer function theta -> phi, what it keeps of the
    mechanism and what it drops, and how its stiffness, damping and inertia were matched."""

    name: str
    description: str
    tf: object
    info: dict = field(default_factory=dict)
    #: a few words for legends
    label: str = ""
    keeps: tuple[str, ...] = ()
    drops: tuple[str, ...] = ()
    #: {"stiffness": how, "damping": how, "inertia": how, ...}
    matched: dict = field(default_factory=dict)

    def response(self, f_hz) -> np.ndarray:
        """Complex G(j 2 pi f) at the frequencies [Hz]."""
        return np.array([complex(self.tf(2j * math.pi * float(f))) for f in np.atleast_1d(f_hz)])

    def describe(self) -> dict:
        return {"label": self.label or self.name, "description": self.description, "keeps": list(self.keeps),
                "drops": list(self.drops), "matched": dict(self.matched)}


#: what every linear reference drops of the nonlinear co-simulation
_NOT_LINEAR = "the response's higher harmonics and its dependence on the amplitude from moment to moment"


def _secant_stiffness(p: IsolatorParameters, rho: float, full: bool) -> float:
    """The static torque's secant over +-rho [N m/rad]: its odd part M_t(rho)/rho (gravity and spring;
    for the reduced model its polynomial)."""
    if full:
        return float(mech.torque(p, rho) - mech.torque(p, -rho)) / (2.0 * rho)
    return float(rho ** 2 * (p.lambda1 + rho ** 2 * (p.lambda2 + rho ** 2 * p.lambda3)))


def linear_models(p: IsolatorParameters, model: str = "full", rho: float | None = None,
                  rate_amplitude: float | None = None) -> dict[str, LinearModel]:
    """The references of the module docstring; without ``rho`` [rad] only ``linearised``.

    ``model`` "full" or "reduced"; ``rate_amplitude`` [rad/s] of psi' (used only when mu > 0)."""
    if model not in ("full", "reduced"):
        raise RockisoError(f"model {model!r}: valid is 'full' or 'reduced'")
    full = model == "full"
    lin = linearised_full_mechanism if full else linearised_reduced_model
    inertia = mech.effective_inertia(p) if full else p.I_phi
    C0 = float(mech.coupling(p, 0.0)) if full else 0.0
    inertia_how = ("I_eff, the mechanism's effective inertia about o2" if full else
                   "I_phi of Eq. (17)")
    coupling_kept = (f"the inertial coupling C(0) theta'' (C(0) = {C0:.4g} kg m2: the floor C/I_eff = "
                     f"{C0 / inertia:.3g} of the transmissibility at high frequency)")
    common_keeps = ([f"the inertia ({inertia_how})", coupling_kept] if full else
                    [f"the inertia ({inertia_how}); Eq. (17) has no inertial coupling"])
    c0 = linear_damping(p)
    K0 = float(mech.spring_stiffness(p, 0.0)) if full else 0.0
    out = {"linearised": LinearModel(
        "linearised", "mechanism linearised about psi = 0" if full else "Eq. (17) linearised about psi = 0",
        lin(p), {"damping": c0, "inertia": inertia, "coupling": C0},
        label="linearised about psi = 0",
        keeps=tuple(common_keeps + (["gravity g S on the absolute angle phi"] if full else [])
                    + ["the stiffness and damping tangent at psi = 0"]),
        drops=("every torque's dependence on the amplitude: the spring's cubic and higher terms, the "
               "spring-axis damper (zero at psi = 0), C(psi)'s change and C'(psi) theta'^2" if full else
               "the polynomial torque (zero tangent at psi = 0)", _NOT_LINEAR),
        matched={"stiffness": f"tangent at psi = 0: {K0:.4g} N m/rad on psi"
                              + (f", gravity g S = {p.g * mech.first_moment(p):.4g} N m/rad on phi" if full else ""),
                 "damping": f"tangent at rest: c_t + mu r_b joint_load/friction_rate = {c0:.4g} N m s/rad",
                 "inertia": inertia_how})}
    if rho is None:
        return out
    if not (math.isfinite(rho) and rho > 0):
        raise RockisoError(f"the run's relative amplitude rho = {rho!r} rad: valid is rho > 0 (did the "
                           f"platform move?)")
    if p.mu > 0 and not (rate_amplitude and rate_amplitude > 0):
        raise RockisoError("joint friction (mu > 0) needs the run's relative-rate amplitude for its "
                           "describing function")
    rho_deg = math.degrees(rho)
    c_eq = relative_damping(p, rho, rate_amplitude)
    damping_how = (f"describing function of every damping torque at rho = {rho_deg:.3g} deg"
                   + (" and the run's rate amplitude" if p.mu > 0 else "") + f": {c_eq:.4g} N m s/rad")
    K_eq = equivalent_spring_stiffness(p, rho) if full else equivalent_polynomial_stiffness(p, rho)
    out["equivalent_linear"] = LinearModel(
        "equivalent_linear", f"describing function at rho = {rho_deg:.3g} deg",
        lin(p, spring_stiffness=K_eq, damping=c_eq),
        {"rho": rho, "stiffness": K_eq, "damping": c_eq, "inertia": inertia, "coupling": C0},
        label=f"describing function at rho = {rho_deg:.3g} deg",
        keeps=tuple(common_keeps + (["gravity g S on the absolute angle phi"] if full else [])
                    + [f"the first-harmonic stiffness and damping at the run's rho = {rho_deg:.3g} deg"]),
        drops=("the amplitude's change through the run (one rho for the whole run)",)
        + (("C(psi)'s change and C'(psi) theta'^2",) if full else ()) + (_NOT_LINEAR,),
        matched={"stiffness": f"describing function of the {'spring torque' if full else 'polynomial torque'} "
                              f"at rho = {rho_deg:.3g} deg: {K_eq:.4g} N m/rad",
                 "damping": damping_how, "inertia": inertia_how})
    K_s = _secant_stiffness(p, rho, full)
    stiffness_how = (f"secant of the static torque curve {'(gravity and spring) ' if full else ''}over "
                     f"+-rho = {rho_deg:.3g} deg: {K_s:.4g} N m/rad on psi")
    if full:
        out["coupled_spring_damper"] = LinearModel(
            "coupled_spring_damper", f"spring-damper with the inertial coupling, K = {K_s:.4g} N m/rad "
            f"(static secant at {rho_deg:.3g} deg)", coupled_spring_damper(inertia, C0, K_s, c_eq),
            {"stiffness": K_s, "damping": c_eq, "inertia": inertia, "coupling": C0},
            label="spring-damper with inertial coupling",
            keeps=(f"the inertia ({inertia_how})", coupling_kept,
                   "one linear spring and damper on the relative angle psi"),
            drops=("the mechanism's torque curve (one static secant for every amplitude)",
                   "gravity's action on the absolute angle (inside the secant, on psi)", _NOT_LINEAR),
            matched={"stiffness": stiffness_how, "damping": damping_how, "inertia": inertia_how,
                     "coupling": f"C(0) = {C0:.4g} kg m2"})
    out["spring_damper"] = LinearModel(
        "spring_damper", f"spring-damper, K = {K_s:.4g} N m/rad (static secant at {rho_deg:.3g} deg)",
        spring_damper(inertia, K_s, c_eq), {"stiffness": K_s, "damping": c_eq, "inertia": inertia,
                                            "coupling": 0.0},
        label="bare spring-damper" + (" (no inertial coupling)" if full else ""),
        keeps=(f"the inertia ({inertia_how})", "one linear spring and damper on the relative angle psi"),
        drops=((f"the inertial coupling C(psi) theta'' (so no floor C/I_eff = {C0 / inertia:.3g}: it "
                f"isolates without bound above its resonance)",) if full else ())
        + ("the mechanism's torque curve (one static secant for every amplitude)",)
        + (("gravity's action on the absolute angle (inside the secant, on psi)",) if full else ())
        + (_NOT_LINEAR,),
        matched={"stiffness": stiffness_how, "damping": damping_how, "inertia": inertia_how})
    return out


# --------------------------------------------------------------------------------- comparison

@dataclass
class RecordedRun:
    """What a co-simulated run gave the comparison: the base angle theta and the platform angle phi
    over time [s, rad], psi' if recorded [rad/s], and where they came from."""

    t: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    psi_dot: np.ndarray | None = None
    scenario: str = ""
    sets: tuple = ()
    theta_name: str = "theta"
    phi_name: str = "phi"

    def __post_init__(self) -> None:
        self.t, self.theta, self.phi = (np.asarray(a, dtype=float) for a in (self.t, self.theta, self.phi))
        if self.psi_dot is not None:
            self.psi_dot = np.asarray(self.psi_dot, dtype=float)


@dataclass
class Tone:
    """The base motion is one sinusoid: the comparison is made at its frequency."""

    frequency_hz: float
    source: str  # how it is known, in words
    periods: int  # whole periods of the first harmonics
    window_s: tuple[float, float]
    cosim: complex  # phi_1/theta_1
    models: dict  # name -> phi_1/theta_1 of the model's forced response

    def to_json(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "known_from": self.source, "periods": self.periods,
                "window_s": list(self.window_s)}


def _amplitude(x: np.ndarray) -> float:
    return 0.5 * float(x.max() - x.min())


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def _ratio_json(H: complex) -> dict:
    return {"transmissibility": abs(H), "phase_deg": math.degrees(math.atan2(H.imag, H.real))}


def _band_text(bands_hz) -> str:
    return ", ".join(f"{a:.3g}-{b:.3g} Hz" if b > a else f"{a:.3g} Hz" for a, b in bands_hz)


@dataclass
class LinearComparison:
    """A co-simulated run against the linear references (see the module docstring)."""

    run: RecordedRun
    model: str  # "full" or "reduced"
    params: IsolatorParameters
    references: dict[str, LinearModel]
    outputs: dict[str, np.ndarray]
    rho: float
    rate_amplitude: float
    estimate: TransferEstimate  # the co-simulation's Welch estimate (drawn for a tone too)
    model_estimates: dict  # name -> the model's Welch H over estimate.f
    tone: Tone | None = None
    #: a model's |H| counts as the co-simulation's where it is within this fraction of it
    verdict_tolerance: float = VERDICT_TOLERANCE
    notes: list = field(default_factory=list)

    # the run's fields under their old names (the plots and callers read them)
    @property
    def t(self) -> np.ndarray:
        return self.run.t

    @property
    def theta(self) -> np.ndarray:
        return self.run.theta

    @property
    def phi(self) -> np.ndarray:
        return self.run.phi

    @property
    def scenario(self) -> str:
        return self.run.scenario

    @property
    def theta_name(self) -> str:
        return self.run.theta_name

    @property
    def phi_name(self) -> str:
        return self.run.phi_name

    def statistics(self, y: np.ndarray) -> dict:
        ss = steady(self.t)
        a_th, r_th = _amplitude(self.theta[ss]), _rms(self.theta[ss])
        return {"rms": _rms(y[ss]), "amplitude": _amplitude(y[ss]),
                "reduction": 1.0 - _amplitude(y[ss]) / a_th if a_th > 0 else None,
                "rms_reduction": 1.0 - _rms(y[ss]) / r_th if r_th > 0 else None}

    def within(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(the model's |H| at the Welch frequencies, mask where it is within the tolerance of the
        co-simulation's, over the valid bins only). The model's |H| is its own forced response
        through the same estimator, so that both carry the same window leakage."""
        e = self.estimate
        G = np.abs(self.model_estimates[name])
        H = np.abs(e.H)
        with np.errstate(invalid="ignore"):
            return G, e.valid & (np.abs(G - H) <= self.verdict_tolerance * H)

    def within_tone(self, name: str) -> bool:
        H, G = self.tone.cosim, self.tone.models[name]
        return bool(abs(abs(G) - abs(H)) <= self.verdict_tolerance * abs(H))

    def within_bands(self, name: str) -> list[list[float]]:
        """Where the model is within the tolerance: a tone's one frequency [[f, f]] (or none), or the
        runs of adjacent valid Welch bins where it holds."""
        if self.tone is not None:
            f = self.tone.frequency_hz
            return [[f, f]] if self.within_tone(name) else []
        return bands(self.estimate.f, self.within(name)[1], self.estimate.valid)

    def excited_band(self) -> list[list[float]]:
        """Where the comparison can tell: a tone's frequency, or the runs of valid Welch bins."""
        if self.tone is not None:
            return [[self.tone.frequency_hz, self.tone.frequency_hz]]
        return self.estimate.valid_bands()

    def summary(self) -> dict:
        ss = steady(self.t)
        cos = self.statistics(self.phi)
        tol = self.verdict_tolerance
        if self.tone is not None:
            cos["tone"] = _ratio_json(self.tone.cosim)
        lin = {}
        for name, ref in self.references.items():
            st = self.statistics(self.outputs[name])
            st["rms_error"] = _rms(self.outputs[name][ss] - self.phi[ss])
            st["within_10_percent_hz"] = self.within_bands(name)
            st.update(ref.describe())
            st.update({k: float(v) for k, v in ref.info.items()})
            if self.tone is not None:
                bode = complex(ref.response(self.tone.frequency_hz)[0])
                st["tone"] = {**_ratio_json(self.tone.models[name]), "within_10_percent": self.within_tone(name),
                              "bode": _ratio_json(bode)}
            lin[name] = st
        if self.tone is not None:
            excitation = {"kind": "tone", **self.tone.to_json()}
        else:
            excitation = {"kind": "broadband"}
        return {"scenario": self.scenario, "model": self.model, "sets": list(self.run.sets),
                "excitation": excitation,
                "cosim": cos, "linear": lin,
                "relative_amplitude_deg": math.degrees(self.rho),
                "relative_rate_amplitude_deg_s": math.degrees(self.rate_amplitude),
                "steady_state_from_s": float(self.t[ss][0]), "stop_time_s": float(self.t[-1]),
                "excited_band_hz": self.excited_band(),
                # a tone's Welch bins hold its leakage: drawn with the coherence, judged by nothing
                "transfer_estimate": {**self.estimate.describe(), "used_for_verdict": self.tone is None},
                "verdict_tolerance": tol,
                "notes": list(self.notes),
                "units": {"rms": "rad", "amplitude": "rad", "rms_error": "rad", "reduction": "1",
                          "stiffness": "N.m/rad", "damping": "N.m.s/rad", "inertia": "kg.m2",
                          "coupling": "kg.m2", "rho": "rad", "phase_deg": "deg", "transmissibility": "1"}}

    def method(self) -> str:
        """How the transfer was compared, in a sentence or two."""
        tol = f"{100 * self.verdict_tolerance:.0f} %"
        if self.tone is not None:
            tn = self.tone
            return (f"The base motion is a tone of {tn.frequency_hz:.4g} Hz ({tn.source}): each transfer is "
                    f"the first-harmonic ratio phi_1/theta_1 over the last {tn.periods} whole periods "
                    f"(t = {tn.window_s[0]:g}..{tn.window_s[1]:g} s), and a model is *within* where its "
                    f"|phi_1/theta_1| is within {tol} of the co-simulation's at that one frequency (no band "
                    f"is claimed from a tone).")
        return (f"The base motion is broadband: {self.estimate.sentence()}. A model is *within* over the "
                f"runs of adjacent such bins where its own estimate (its forced response through the same "
                f"estimator) is within {tol} of the co-simulation's magnitude; a bin that does not count "
                f"ends a band.")

    def verdict(self) -> str:
        j = self.summary()
        c = j["cosim"]
        lines = [f"# Linear references against the co-simulation: {self.scenario}", "",
                 f"QzsIsolator model {self.model}; steady state t = {j['steady_state_from_s']:g}.."
                 f"{j['stop_time_s']:g} s; relative amplitude rho = {j['relative_amplitude_deg']:.3g} deg.", "",
                 self.method(), ""]
        excited = self.excited_band()
        if not excited:
            lines += ["No bin of the transfer estimate counts (theta without coherent power): no verdict on "
                      "the transfer; the time-domain figures below still hold.", ""]
        else:
            lines += [f"The comparison can tell over: {_band_text(excited)}.", ""]
        red = lambda v: "n/a" if v is None else f"{100 * v:.1f} %"  # noqa: E731
        lines += ["| reference | keeps | drops | reduction | rms error [deg] | within "
                  f"{100 * self.verdict_tolerance:.0f} % |", "|---|---|---|---|---|---|",
                  f"| co-simulation | the whole mechanism | - | {red(c['reduction'])} | - | - |"]
        for name, st in j["linear"].items():
            where = _band_text(st["within_10_percent_hz"]) or "nowhere"
            lines.append(f"| `{name}`: {st['label']} | {'; '.join(st['keeps'])} | {'; '.join(st['drops'])} | "
                         f"{red(st['reduction'])} | {math.degrees(st['rms_error']):.3g} | {where} |")
        lines.append("")
        lines.append("How each was matched:")
        lines.append("")
        for name, st in j["linear"].items():
            lines.append(f"- `{name}`: " + "; ".join(f"{k} {v}" for k, v in st["matched"].items()))
        lin = j["linear"]
        if "coupled_spring_damper" in lin and "spring_damper" in lin:
            a, b = lin["coupled_spring_damper"], lin["spring_damper"]
            lines += ["", f"The two spring-dampers differ only by the inertial coupling: with it "
                      f"{red(a['reduction'])}, without it {red(b['reduction'])} (co-simulation "
                      f"{red(c['reduction'])}). A linear mount without the coupling is not the same "
                      f"mechanism made linear: its reduction is not one this mechanism could reach."]
        for note in self.notes:
            lines += ["", note]
        return "\n".join(lines) + "\n"

    def markdown(self) -> str:
        j = self.summary()
        c = j["cosim"]
        head = (f"rockiso linear: {self.scenario} (QzsIsolator model {self.model}), steady state "
                f"t = {j['steady_state_from_s']:g}..{j['stop_time_s']:g} s, relative amplitude "
                f"rho = {j['relative_amplitude_deg']:.4g} deg")
        tol = f"{100 * self.verdict_tolerance:.0f} %"
        lines = [head, f"{'model':22s} {'rms [deg]':>10s} {'reduction':>10s} {'rms red.':>9s} "
                 f"{'rms error [deg]':>16s}  within {tol}" + (" at the tone" if self.tone else
                                                                " of the transfer estimate")]
        lines.append(f"{'co-simulation':22s} {math.degrees(c['rms']):10.4f} {100 * c['reduction']:9.1f} % "
                     f"{100 * c['rms_reduction']:7.1f} % {'':>16s}")
        for name, st in j["linear"].items():
            where = _band_text(st["within_10_percent_hz"]) or "nowhere"
            lines.append(f"{name:22s} {math.degrees(st['rms']):10.4f} {100 * st['reduction']:9.1f} % "
                         f"{100 * st['rms_reduction']:7.1f} % {math.degrees(st['rms_error']):16.4g}  {where}")
        lines.append("references (what each keeps and drops: linear.json, verdict.md): "
                     + "; ".join(f"{name} = {st['label']}" for name, st in j["linear"].items()))
        excited = self.excited_band()
        if self.tone is not None:
            lines.append(f"tone of {self.tone.frequency_hz:.4g} Hz ({self.tone.source}): compared at that one "
                         f"frequency over {self.tone.periods} whole periods")
        else:
            lines.append("transfer estimate counts over " + (_band_text(excited) if excited else
                                                              "no band (theta without coherent power)")
                         + f"; {self.estimate.sentence()}")
        lines += list(self.notes)
        return "\n".join(lines)

    def time_png(self) -> bytes:
        return png(linear_time_figure(self))

    def transfer_png(self) -> bytes:
        return png(linear_transfer_figure(self))

    def plot(self):
        """The time series against the linear references (time_series.png)."""
        return linear_time_figure(self)

    def json_text(self) -> str:
        return json.dumps(_json_safe(self.summary()), indent=2, allow_nan=False) + "\n"

    def write(self, out_dir) -> dict[str, Path]:
        """linear.json, time_series.png, transfer.png and verdict.md, written together."""
        return atomic_write_files(out_dir, {
            "linear.json": self.json_text().encode(),
            "time_series.png": self.time_png(), "transfer.png": self.transfer_png(),
            "verdict.md": self.verdict().encode()})


def _json_safe(x):
    """NaN and infinities as None, numpy scalars as Python numbers (strict JSON)."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def compare(run: RecordedRun, params: IsolatorParameters, model: str = "full", *,
            tone_hz: float | None = None, tone_source: str = "", welch: WelchSettings | None = None,
            stop_time_given: bool = True) -> LinearComparison:
    """Feed the run's theta(t) through the linear references and compare them with its phi(t).

    ``tone_hz``: the base motion's frequency when known to be one sinusoid (a SeaWave harmonic;
    ``tone_source`` says so in words); otherwise the recorded theta is tested for a tone
    (:func:`~.linear_spectra.tone_frequency`). ``stop_time_given``: whether the user chose the stop
    time (a message about the run's length names ``--stop-time`` only then)."""
    t, theta, phi = run.t, run.theta, run.phi
    if tone_hz is None:
        found = tone_frequency(t, theta)
        if found is not None:
            tone_hz = found[0]
            tone_source = (f"one sinusoid explains {100 * found[1]:.2f} % of the recorded theta's variance")
    check_steady_periods(t, theta, run.theta_name, tone_hz, stop_time_given, run.scenario)
    ss = steady(t)
    psi = phi - theta
    rho = math.sqrt(2.0) * float(np.std(psi[ss]))
    psi_dot = run.psi_dot if run.psi_dot is not None else np.gradient(psi, t)
    V = math.sqrt(2.0) * float(np.std(psi_dot[ss]))
    refs = linear_models(params, model, rho=rho if rho > 0 else None, rate_amplitude=V)
    outputs = {}
    for name, ref in refs.items():
        r = control.forced_response(ref.tf, T=t, U=theta)
        outputs[name] = np.asarray(r.outputs, dtype=float).reshape(-1)
    est = transfer_estimate(t, theta, phi, welch)
    model_est = {name: transfer_estimate(t, theta, y, welch).H for name, y in outputs.items()}
    tone = None
    if tone_hz is not None:
        H, periods, window = tone_response(t, theta, phi, tone_hz)
        tone = Tone(float(tone_hz), tone_source, periods, window, H,
                    {name: tone_response(t, theta, y, tone_hz)[0] for name, y in outputs.items()})
    notes = []
    if model == "reduced" and rho > 0:
        notes.append("No coupled_spring_damper: the reduced model (Eq. 17) has no inertial coupling, so a "
                     "spring-damper with its coupling is spring_damper itself.")
    return LinearComparison(run, model, params, refs, outputs, rho, V, est, model_est, tone, notes=notes)


def run_linear(scenario, *, stop_time: float | None = None, sets=(), fmus=None, fmu_dir=None,
               progress=None, welch: WelchSettings | None = None) -> LinearComparison:
    """Run ``scenario`` (fmpy engine) and compare its QzsIsolator's phi with the linear references."""
    bound = prepare(scenario, stop_time=stop_time, sets=list(sets), fmus=fmus, fmu_dir=fmu_dir)
    scn = bound.scenario
    isos = [c for c in bound.components if c.md.coSimulation.modelIdentifier == "QzsIsolator"]
    if len(isos) != 1:
        raise RockisoError(f"{scn.ssd_path}: 'rockiso linear' needs exactly one QzsIsolator component; "
                           f"found {len(isos)}")
    iso = isos[0]
    feed = {c.end_connector: f"{c.start_element}.{c.start_connector}" for c in scn.connections
            if c.end_element == iso.name}
    if "theta" not in feed:
        raise RockisoError(f"{scn.ssd_path}: the input theta of component '{iso.name}' is not connected: "
                           f"nothing to feed the linear models")
    params = component_parameters(iso)
    model = component_model(iso)
    given = stop_time is not None
    # before the run: a stop time too short costs nothing
    check_run_length(bound, feed["theta"], feed["theta"], stop_time_given=given)
    motion = base_motion(bound, feed["theta"])
    res = run_bound(bound, progress=progress)
    theta, phi = res[feed["theta"]], res[f"{iso.name}.phi"]
    psi_dot = None
    if "theta_dot" in feed and f"{iso.name}.phi_dot" in res.columns:
        psi_dot = res[f"{iso.name}.phi_dot"] - res[feed["theta_dot"]]
    run = RecordedRun(res.time, theta, phi, psi_dot, scn.name, tuple(sets), feed["theta"], f"{iso.name}.phi")
    tone_hz = 1.0 / motion.period if motion is not None and motion.kind == "tone" else None
    return compare(run, params, model, tone_hz=tone_hz,
                   tone_source=f"{feed['theta']}: {motion.why}" if tone_hz else "", welch=welch,
                   stop_time_given=given)
