"""How far linear models are from the co-simulated isolator: ``rockiso linear SCENARIO``.

A scenario is run (fmpy engine); its recorded theta(t) is fed through python-control's
``forced_response`` of three linear references built from the scenario's own isolator parameters
(the .ssv and the --set values, exactly what the FMU got):

* ``linearised`` -- the mechanism linearised about the central position (:mod:`rockiso.analysis.linear`);
* ``equivalent_linear`` -- the describing-function model at the run's amplitude: the same transfer
  function with the spring's stiffness and every damping torque replaced by their first-harmonic
  equivalents at the co-simulated relative amplitude rho = sqrt2 rms(psi - mean psi) (and, for the
  friction, the rate amplitude sqrt2 rms(psi')) over the steady state: the amplitude of a sine with
  the run's rms, so that one rule serves harmonic and irregular seas;
* ``spring_damper`` -- a conventional linear isolator, the platform on a torsional spring and damper
  to the base, (c s + K)/(I s^2 + c s + K), tuned to the isolator's static stiffness over the run's
  stroke: K = the secant M_t(rho)/rho of the static torque curve at theta = 0 (gravity and spring;
  for the reduced model its polynomial), the same inertia (I_eff, or I_phi for the reduced model)
  and the same equivalent damping c as ``equivalent_linear``. (The tangent stiffness at the centre
  would be zero at the QZS height h_c and give no isolator at all.)

Each is compared with the co-simulated phi(t) over the steady state (the second half of the run, as
in ``rockiso run``'s summary): rms, reduction (1 - A_phi/A_theta with the steady half peak-to-peak
amplitudes), rms reduction, and the rms error against phi(t); and the empirical transfer estimate
|Phi(f)|/|Theta(f)| = |P_theta,phi|/P_theta,theta (Welch cross-spectra, Hann, 50 % overlap), kept
where theta has power (above 1e-3 of its peak density) and the coherence is >= 0.9, plotted against
each Bode magnitude. The verdict -- the bands where a model is within 10 % of the co-simulation --
compares the co-simulation's estimate with each model's forced response through the same estimator,
so that a harmonic run, whose one line leaks into the neighbouring bins, is judged fairly.

Angles in rad in the API and JSON, degrees in the printed text and the plots; frequencies in Hz.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RockisoError
from ..models import qzs_mechanism as mech
from ..models.qzs_params import DERIVED, IsolatorParameters
from ..models.validation import ParameterError, parameter_names

__all__ = ["isolator_params", "LinearModel", "linear_models", "LinearComparison", "compare",
           "run_linear", "VERDICT_TOLERANCE"]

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


# --------------------------------------------------------------------------------- references

@dataclass
class LinearModel:
    """One linear reference: a python-control transfer function theta -> phi and what it used."""

    name: str
    description: str
    tf: object
    info: dict = field(default_factory=dict)

    def response(self, f_hz) -> np.ndarray:
        """Complex G(j 2 pi f) at the frequencies [Hz]."""
        return np.array([complex(self.tf(2j * math.pi * float(f))) for f in np.atleast_1d(f_hz)])


def linear_models(p: IsolatorParameters, model: str = "full", rho: float | None = None,
                  rate_amplitude: float | None = None) -> dict[str, LinearModel]:
    """The three references of the module docstring; without ``rho`` [rad] only ``linearised``.

    ``model`` "full" or "reduced"; ``rate_amplitude`` [rad/s] of psi' (used only when mu > 0)."""
    from .linear import linear_damping, linearised_full_mechanism, linearised_reduced_model
    from ..models.qzs_harmonic import (equivalent_polynomial_stiffness, equivalent_spring_stiffness,
                                      relative_damping)

    if model not in ("full", "reduced"):
        raise RockisoError(f"model {model!r}: valid is 'full' or 'reduced'")
    full = model == "full"
    lin = linearised_full_mechanism if full else linearised_reduced_model
    out = {"linearised": LinearModel(
        "linearised", "mechanism linearised about psi = 0" if full else "Eq. (17) linearised about psi = 0",
        lin(p), {"damping": linear_damping(p)})}
    if rho is None:
        return out
    if not (math.isfinite(rho) and rho > 0):
        raise RockisoError(f"the run's relative amplitude rho = {rho!r} rad: valid is rho > 0 (did the "
                           f"platform move?)")
    if p.mu > 0 and not (rate_amplitude and rate_amplitude > 0):
        raise RockisoError("joint friction (mu > 0) needs the run's relative-rate amplitude for its "
                           "describing function")
    c_eq = relative_damping(p, rho, rate_amplitude)
    K_eq = equivalent_spring_stiffness(p, rho) if full else equivalent_polynomial_stiffness(p, rho)
    out["equivalent_linear"] = LinearModel(
        "equivalent_linear", f"describing function at rho = {math.degrees(rho):.3g} deg",
        lin(p, spring_stiffness=K_eq, damping=c_eq), {"rho": rho, "stiffness": K_eq, "damping": c_eq})
    if full:
        K_s = float(mech.torque(p, rho)) / rho
        inertia = mech.effective_inertia(p)
    else:
        K_s = float(rho ** 2 * (p.lambda1 + rho ** 2 * (p.lambda2 + rho ** 2 * p.lambda3)))
        inertia = p.I_phi
    import control

    out["spring_damper"] = LinearModel(
        "spring_damper", f"spring-damper, K = {K_s:.4g} N m/rad (static secant at "
        f"{math.degrees(rho):.3g} deg)", control.tf([c_eq, K_s], [inertia, c_eq, K_s],
                                                    inputs="theta", outputs="phi"),
        {"stiffness": K_s, "damping": c_eq, "inertia": inertia})
    return out


# --------------------------------------------------------------------------------- comparison

def _steady(t: np.ndarray) -> np.ndarray:
    # the second half of the run, as Results.summary's steady state
    return t >= t[0] + 0.5 * (t[-1] - t[0])


#: the fewest periods of the base's motion (zero up-crossings of theta about its mean) the steady half
#: of the run must hold: Welch's transfer estimate averages segments of a third to a sixth of it, each
#: of which must span a period of the motion, and a verdict from less is no verdict
MIN_STEADY_PERIODS = 8


def check_steady_periods(t: np.ndarray, theta: np.ndarray, theta_name: str = "theta") -> int:
    """The periods of theta in the steady half of the run; RockisoError below :data:`MIN_STEADY_PERIODS`."""
    ss = _steady(t)
    x = theta[ss] - float(np.mean(theta[ss])) if ss.any() else np.zeros(0)
    n = int(np.count_nonzero((x[:-1] < 0) & (x[1:] >= 0)))
    if n < MIN_STEADY_PERIODS:
        span = float(t[-1] - t[0]) if len(t) else 0.0
        raise RockisoError(f"--stop-time: the steady half of the run ({0.5 * span:g} s of {span:g} s) holds {n} "
                           f"period{'' if n == 1 else 's'} of {theta_name} (upward crossings of its mean); comparing with the linear models "
                           f"needs at least {MIN_STEADY_PERIODS}: lengthen the run")
    return n


def most_steady_periods(bound, source: str) -> tuple[int, str] | None:
    """The most periods (upward crossings of its mean) the base angle from output ``source``
    (``component.output``) can have in the steady half of ``bound``'s run, and what bounds them, known
    before the run from the scenario's stop time and its excitation: a SeaWave's harmonic period, the
    chirp's highest frequency, the irregular sea's highest component frequency omega_max (a signal of
    no frequency above f_max crosses its mean upwards at most f_max L + 1 times in a time L). None where
    the source is no SeaWave (the check after the run counts the crossings)."""
    from ..models.sea_wave import CHIRP, HARMONIC, SeaWaveParameters

    name = source.split(".", 1)[0]
    comp = next((c for c in bound.components if c.name == name), None)
    if comp is None or comp.md.coSimulation.modelIdentifier != "SeaWave":
        return None
    given = {n: p.value for n, p in comp.component.parameters.items()}
    defaults = SeaWaveParameters()

    def value(n):
        return float(given.get(n, getattr(defaults, n)))

    scn = bound.scenario
    mid, half = 0.5 * (scn.start_time + scn.stop_time), 0.5 * (scn.stop_time - scn.start_time)
    mode = int(value("mode"))
    if mode == HARMONIC:
        cycles, why = half / value("period"), f"a harmonic of period {value('period'):g} s"
    elif mode == CHIRP:  # the cycles of its phase over the steady half
        from ..models.excitation import Chirp

        chirp = Chirp(f_start=value("f_start"), f_end=value("f_end"), sweep_time=value("sweep_time"))
        cycles = abs(chirp.phase_and_rates(scn.stop_time)[0] - chirp.phase_and_rates(mid)[0]) / (2.0 * math.pi)
        why = f"a chirp of {chirp.f_start:g} to {chirp.f_end:g} Hz over {chirp.sweep_time:g} s"
    else:
        cycles = half * value("omega_max") / (2.0 * math.pi)
        why = f"an irregular sea of components up to omega_max = {value('omega_max'):g} rad/s"
    return int(math.floor(cycles)) + 1, why


def check_run_length(bound, source: str, theta_name: str = "theta") -> None:
    """Refuse, before the run, a run whose steady half cannot hold :data:`MIN_STEADY_PERIODS` periods
    of the base angle (see :func:`most_steady_periods`); the count itself is checked after the run."""
    most = most_steady_periods(bound, source)
    if most is None or most[0] >= MIN_STEADY_PERIODS:
        return
    n, why = most
    scn = bound.scenario
    span = scn.stop_time - scn.start_time
    raise RockisoError(f"--stop-time: the steady half of the run ({0.5 * span:g} s of {span:g} s) holds at most "
                       f"{n} period{'' if n == 1 else 's'} of {theta_name} ({why}); comparing with the linear "
                       f"models needs at least {MIN_STEADY_PERIODS}: lengthen the run")


def _amplitude(x: np.ndarray) -> float:
    return 0.5 * float(x.max() - x.min())


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def _bands(f: np.ndarray, inside: np.ndarray, valid: np.ndarray) -> list[list[float]]:
    """Contiguous runs (over the valid bins) where ``inside`` holds, as [f_lo, f_hi] [Hz]."""
    out: list[list[float]] = []
    run: list[float] | None = None
    for fi, ok in zip(f[valid], inside[valid]):
        if ok:
            run = [float(fi), float(fi)] if run is None else [run[0], float(fi)]
        elif run is not None:
            out.append(run)
            run = None
    if run is not None:
        out.append(run)
    return out


@dataclass
class LinearComparison:
    """A co-simulated run against the linear references (see the module docstring)."""

    scenario: str
    model: str  # "full" or "reduced"
    params: IsolatorParameters
    sets: list[str]
    t: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    references: dict[str, LinearModel]
    outputs: dict[str, np.ndarray]
    rho: float
    rate_amplitude: float
    welch: dict  # f, H (complex), coherence, valid
    theta_name: str = "theta"
    phi_name: str = "phi"
    #: a model's |H| counts as the co-simulation's where it is within this fraction of it
    verdict_tolerance: float = VERDICT_TOLERANCE

    def statistics(self, y: np.ndarray) -> dict:
        ss = _steady(self.t)
        a_th, r_th = _amplitude(self.theta[ss]), _rms(self.theta[ss])
        return {"rms": _rms(y[ss]), "amplitude": _amplitude(y[ss]),
                "reduction": 1.0 - _amplitude(y[ss]) / a_th if a_th > 0 else None,
                "rms_reduction": 1.0 - _rms(y[ss]) / r_th if r_th > 0 else None}

    def within(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(the model's |H| at the Welch frequencies, mask where it is within VERDICT_TOLERANCE of the
        co-simulation's). The model's |H| is its own forced response through the same estimator, so
        that both carry the same window leakage (a pure tone spreads over neighbouring bins, where a
        Bode magnitude read at the bin's frequency would not be the tone's)."""
        w = self.welch
        G = np.abs(w["models"][name])
        H = np.abs(w["H"])
        return G, w["valid"] & (np.abs(G - H) <= self.verdict_tolerance * H)

    def excited_band(self) -> list[float] | None:
        f = self.welch["f"][self.welch["valid"]]
        return [float(f.min()), float(f.max())] if f.size else None

    def to_json(self) -> dict:
        ss = _steady(self.t)
        cos = self.statistics(self.phi)
        lin = {}
        for name, ref in self.references.items():
            st = self.statistics(self.outputs[name])
            st["rms_error"] = _rms(self.outputs[name][ss] - self.phi[ss])
            st["within_10_percent_hz"] = _bands(self.welch["f"], self.within(name)[1], self.welch["valid"])
            st["description"] = ref.description
            st.update({k: float(v) for k, v in ref.info.items()})
            lin[name] = st
        return {"scenario": self.scenario, "model": self.model, "sets": list(self.sets),
                "cosim": cos, "linear": lin,
                "relative_amplitude_deg": math.degrees(self.rho),
                "relative_rate_amplitude_deg_s": math.degrees(self.rate_amplitude),
                "steady_state_from_s": float(self.t[ss][0]), "stop_time_s": float(self.t[-1]),
                "excited_band_hz": self.excited_band(),
                "units": {"rms": "rad", "amplitude": "rad", "rms_error": "rad", "reduction": "1",
                          "stiffness": "N.m/rad", "damping": "N.m.s/rad", "inertia": "kg.m2",
                          "rho": "rad"}}

    def verdict(self) -> str:
        band = self.excited_band()
        lines = [f"# Linear references against the co-simulation: {self.scenario}", ""]
        if band is None:
            lines.append("theta has no power where the transfer estimate is coherent: no verdict.")
            return "\n".join(lines) + "\n"
        lines.append(f"Transfer estimate |Phi(f)|/|Theta(f)| (Welch) usable over {band[0]:.3g}-{band[1]:.3g} Hz; "
                     f"a model is *within* where its own estimate (its forced response through the same "
                     f"Welch estimator) is within {100 * self.verdict_tolerance:.0f} % of the co-simulation's. "
                     f"Steady state from t = {self.t[_steady(self.t)][0]:g} s.")
        lines.append("")
        j = self.to_json()
        c = j["cosim"]
        lines.append(f"- co-simulation: reduction {100 * c['reduction']:.1f} %, rms {math.degrees(c['rms']):.4g} deg")
        for name, st in j["linear"].items():
            bands = st["within_10_percent_hz"]
            where = ("within 10 % over " + ", ".join(f"{a:.3g}-{b:.3g} Hz" if b > a else f"{a:.3g} Hz"
                                                     for a, b in bands)) if bands else \
                "not within 10 % anywhere in that band"
            lines.append(f"- {name} ({st['description']}): {where}; reduction "
                         f"{100 * st['reduction']:.1f} % (co-simulation {100 * c['reduction']:.1f} %), rms error "
                         f"{math.degrees(st['rms_error']):.3g} deg")
        return "\n".join(lines) + "\n"

    def text(self) -> str:
        j = self.to_json()
        c = j["cosim"]
        head = (f"rockiso linear: {self.scenario} (QzsIsolator model {self.model}), steady state "
                f"t = {j['steady_state_from_s']:g}..{j['stop_time_s']:g} s, relative amplitude "
                f"rho = {j['relative_amplitude_deg']:.4g} deg")
        lines = [head, f"{'model':18s} {'rms [deg]':>10s} {'reduction':>10s} {'rms red.':>9s} "
                 f"{'rms error [deg]':>16s}  within 10 % of the transfer estimate"]
        lines.append(f"{'co-simulation':18s} {math.degrees(c['rms']):10.4f} {100 * c['reduction']:9.1f} % "
                     f"{100 * c['rms_reduction']:7.1f} % {'':>16s}")
        for name, st in j["linear"].items():
            bands = st["within_10_percent_hz"]
            where = ", ".join(f"{a:.3g}-{b:.3g} Hz" if b > a else f"{a:.3g} Hz" for a, b in bands) or "nowhere"
            lines.append(f"{name:18s} {math.degrees(st['rms']):10.4f} {100 * st['reduction']:9.1f} % "
                         f"{100 * st['rms_reduction']:7.1f} % {math.degrees(st['rms_error']):16.4g}  {where}")
        band = self.excited_band()
        lines.append("transfer estimate usable over " + (f"{band[0]:.3g}-{band[1]:.3g} Hz" if band else
                                                          "no band (theta without coherent power)"))
        return "\n".join(lines)

    def time_png(self) -> bytes:
        from ..plots import linear_time_figure, png

        return png(linear_time_figure(self))

    def transfer_png(self) -> bytes:
        from ..plots import linear_transfer_figure, png

        return png(linear_transfer_figure(self))

    def write(self, out_dir) -> dict[str, Path]:
        """linear.json, time_series.png, transfer.png and verdict.md, written together."""
        from ..files import atomic_write_files

        return atomic_write_files(out_dir, {
            "linear.json": (json.dumps(_json_safe(self.to_json()), indent=2, allow_nan=False) + "\n").encode(),
            "time_series.png": self.time_png(), "transfer.png": self.transfer_png(),
            "verdict.md": self.verdict().encode()})

    def json_text(self) -> str:
        return json.dumps(_json_safe(self.to_json()), indent=2, allow_nan=False) + "\n"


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


def transfer_estimate(t: np.ndarray, theta: np.ndarray, phi: np.ndarray) -> dict:
    """Welch H1 estimate phi/theta over the steady state: {f [Hz], H, coherence, valid}."""
    from scipy import signal

    ss = _steady(t)
    x, y = theta[ss], phi[ss]
    dt = float(np.mean(np.diff(t[ss])))
    n = x.size
    # segments of a third of the window (a power of two): six half-overlapping averages, and a
    # resolution fine enough for a harmonic run's few periods (n/4 put a 12 s period into 10 s)
    nperseg = int(min(n, max(64, 2 ** int(math.floor(math.log2(max(n / 3, 2)))))))
    f, Pxx = signal.welch(x, fs=1.0 / dt, nperseg=nperseg)
    _, Pxy = signal.csd(x, y, fs=1.0 / dt, nperseg=nperseg)
    _, coh = signal.coherence(x, y, fs=1.0 / dt, nperseg=nperseg)
    with np.errstate(invalid="ignore", divide="ignore"):
        H = Pxy / Pxx  # scipy's csd(x, y) averages conj(X) Y: H1 = S_xy/S_xx = Y/X
    H = np.where(Pxx > 0, H, np.nan)
    valid = (f > 0) & (Pxx > 1e-3 * Pxx.max()) & (coh >= 0.9) & np.isfinite(H)
    return {"f": f, "H": H, "coherence": coh, "valid": valid, "nperseg": nperseg}


def compare(t, theta, phi, params: IsolatorParameters, model: str = "full", psi_dot=None,
            scenario: str = "", sets=(), theta_name: str = "theta", phi_name: str = "phi") -> LinearComparison:
    """Feed theta(t) through the linear references and compare them with phi(t) [s, rad]."""
    import control

    t, theta, phi = (np.asarray(a, dtype=float) for a in (t, theta, phi))
    ss = _steady(t)
    check_steady_periods(t, theta, theta_name)
    psi = phi - theta
    rho = math.sqrt(2.0) * float(np.std(psi[ss]))
    if psi_dot is None:
        psi_dot = np.gradient(psi, t)
    V = math.sqrt(2.0) * float(np.std(np.asarray(psi_dot, dtype=float)[ss]))
    refs = linear_models(params, model, rho=rho if rho > 0 else None, rate_amplitude=V)
    outputs = {}
    for name, ref in refs.items():
        r = control.forced_response(ref.tf, T=t, U=theta)
        outputs[name] = np.asarray(r.outputs, dtype=float).reshape(-1)
    welch = transfer_estimate(t, theta, phi)
    welch["models"] = {name: transfer_estimate(t, theta, y)["H"] for name, y in outputs.items()}
    return LinearComparison(scenario, model, params, list(sets), t, theta, phi, refs, outputs, rho, V,
                            welch, theta_name, phi_name)


def run_linear(scenario, *, stop_time: float | None = None, sets=(), fmus=None, fmu_dir=None,
               progress=None) -> LinearComparison:
    """Run ``scenario`` (fmpy engine) and compare its QzsIsolator's phi with the linear references."""
    from ..run import prepare, run_bound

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
    values = {n: p.value for n, p in iso.component.parameters.items()}
    params = isolator_params(values, {n: p.origin for n, p in iso.component.parameters.items()})
    model = "reduced" if int(values.get("model", 1)) == 2 else "full"
    check_run_length(bound, feed["theta"], feed["theta"])  # before the run: a bad --stop-time costs nothing
    res = run_bound(bound, progress=progress)
    theta, phi = res[feed["theta"]], res[f"{iso.name}.phi"]
    psi_dot = None
    if "theta_dot" in feed and f"{iso.name}.phi_dot" in res.columns:
        psi_dot = res[f"{iso.name}.phi_dot"] - res[feed["theta_dot"]]
    return compare(res.time, theta, phi, params, model, psi_dot, scn.name, sets, feed["theta"],
                   f"{iso.name}.phi")
