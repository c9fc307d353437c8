"""Reproduce the paper's results with the corrected physics: ``rockiso paper --out DIR``.

Writes, together (atomically):

* ``statics.png`` -- the paper's Fig. 3: torque and stiffness against the platform angle for several
  load heights h (with the sign convention of the matrices: h > h_c is positive stiffness);
* ``frequency_response.png`` -- Figs. 5-8: the averaged transmissibility of Eq. (18) for
  Theta = 0.26, 0.13, 0.05 (isolation and resonant branches, jumps marked) against the linear isolator
  with the same damping;
* ``damping.png`` -- T_R at Omega = sqrt 2 against zeta on the isolation branch;
* ``experiments.png`` -- the four experiments (15 and 3 deg at 12 and 3 s) and the Fig. 12 k sweep:
  the paper's theory and measurements against the reconstructed mechanism and the reduced model;
* ``report.md`` and ``report.json`` -- every figure, the paper's value beside ours.

Everything is computed here from ``rockiso.models``; nothing is fitted to the paper's numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import atomic_write_files, json_bytes
from ..models import qzs_mechanism as mech
from ..models.harmonic_experiment import harmonic_response
from ..models.qzs_dynamics import make_model
from ..models.qzs_frequency import fixed_points, frequency_response, linear_transmissibility
from ..models.qzs_params import IsolatorParameters
from .. import plots

# The paper's reported figures (section 4-5, Table 2 and the abstract): reduction or amplitude [deg]
PAPER_EXPERIMENTS = {
    # (T, A): (theory amplitude deg, experiment amplitude deg)
    (12.0, 15.0): (5.1, 7.0),
    (12.0, 3.0): (0.26, 0.62),
    (3.0, 15.0): (1.8, 2.7),
    (3.0, 3.0): (0.27, 0.43),
}
MODELS = {
    "C2: full mechanism, spring-axis damper c = 10 N s/m": ("full", {}),
    "D: full mechanism, paper's damper on (d(M-N)/dt)^2, c = 10": ("full", {"c": 0.0, "c_paper": 10.0}),
    "A: Eq. 17 literally, c_t = 10 N m s/rad": ("reduced", {"c": 0.0, "c_t": 10.0}),
}
HEIGHTS_MM = (-20.0, -30.0, -36.0, None, -37.0, -40.0)


def statics_curves(p: IsolatorParameters) -> tuple[np.ndarray, dict, dict]:
    """Fig. 3's data: phi, {label: {torque, stiffness}}, and K_t(0), M_t(pi/12) per height."""
    phi = np.linspace(-math.pi / 12, math.pi / 12, 401)
    curves, data = {}, {}
    for h_mm in HEIGHTS_MM:
        q = p if h_mm is None else p.replace(h=h_mm / 1000.0)
        label = f"h = {1000 * q.h:.2f} mm" + (" (h_c)" if h_mm is None else "")
        curves[label] = {"torque": mech.torque(q, phi), "stiffness": mech.stiffness(q, phi)}
        data[label] = {"K_t(0)": float(mech.stiffness(q, 0.0)),
                       "M_t(pi/12)": float(mech.torque(q, math.pi / 12))}
    return phi, curves, data


def frequency_responses(zeta: float) -> tuple[np.ndarray, dict, np.ndarray, dict]:
    """Figs. 5-8's data: Omega, {Theta: FrequencyResponse}, the linear isolator's T, and the table."""
    W = np.linspace(0.1, 3.0, 300)
    responses, data = {}, {}
    for Theta in (0.26, 0.13, 0.05):
        fr = frequency_response(W, Theta, zeta)
        responses[Theta] = fr
        iso = [b for b in fixed_points(math.sqrt(2), Theta, zeta, rho_max=1.5) if b.stable]
        data[f"Theta={Theta}"] = {"up_jump": fr.up_jump, "down_jump": fr.down_jump,
                                  "T_R_sqrt2_dB": iso[0].transmissibility_db,
                                  "T_R_sqrt2_resonant_dB": iso[-1].transmissibility_db if len(iso) > 1 else None}
    data["linear_sqrt2_dB"] = 20 * math.log10(float(linear_transmissibility(math.sqrt(2), zeta)))
    return W, responses, linear_transmissibility(W, zeta), data


def damping_curves() -> tuple[np.ndarray, dict, np.ndarray, dict]:
    """Fig. 7's data: zeta, {Theta: T_R at sqrt 2 on the isolation branch}, the linear T, the table."""
    zetas = np.linspace(0.02, 0.4, 39)
    curves, data = {}, {}
    for Theta in (0.26, 0.13, 0.05):
        T = np.array([[b for b in fixed_points(math.sqrt(2), Theta, z, rho_max=1.5) if b.stable][0]
                      .transmissibility for z in zetas])
        curves[Theta] = T
        data[f"Theta={Theta}"] = dict(zip(map(float, zetas.round(3)), map(float, T)))
    return zetas, curves, linear_transmissibility(math.sqrt(2), zetas), data


def experiments(p: IsolatorParameters, periods: int = 40) -> dict:
    """Steady amplitudes [deg] of the four experiments for each model (last 5 of ``periods``)."""
    out = {}
    for name, (kind, kw) in MODELS.items():
        row = {}
        for (T, A) in PAPER_EXPERIMENTS:
            r = harmonic_response(make_model(kind, p.replace(**kw)), math.radians(A), T, periods=periods,
                                  rtol=1e-8, atol=1e-11)
            row[f"T={T:g}s A={A:g}deg"] = math.degrees(r.amplitude)
        out[name] = row
    return out


def fig12(p: IsolatorParameters, periods: int = 40) -> dict:
    out = {}
    for k in (100.0, 200.0, 300.0, 400.0):
        r = harmonic_response(make_model("full", p.replace(k=k)), math.radians(8), 12.0, periods=periods,
                              rtol=1e-8, atol=1e-11)
        out[f"k={k:g}"] = math.degrees(r.amplitude)
    return out


def experiments_series(exp: dict) -> tuple[list[str], dict[str, list[float]]]:
    """The bars of the experiments figure: the paper's theory and measurements, then each model."""
    cases = [f"T={T:g}s A={A:g}deg" for (T, A) in PAPER_EXPERIMENTS]
    series = {"paper, theory": [v[0] for v in PAPER_EXPERIMENTS.values()],
              "paper, experiment": [v[1] for v in PAPER_EXPERIMENTS.values()]}
    series.update({name.split(":")[0]: [exp[name][c] for c in cases] for name in exp})
    return cases, series


def _fmt(v, nd=3):
    return "-" if v is None else f"{v:.{nd}f}"


def report_markdown(r: dict) -> str:
    s = r["statics"]
    lines = ["# The paper's results, reproduced with the corrected physics", "",
             "Computed by `rockiso paper` from `rockiso.models`; nothing is fitted to the paper. See "
             "`docs/derivation.md` for the derivation and the errata, `docs/physics.md` for what was "
             "reproduced.", "",
             "## Statics", "",
             f"- critical height h_c = {1000 * s['h_c']:.3f} mm (paper: -36.87 mm); at h_c the gravity "
             f"torque vanishes identically and K_t(0) = 0",
             f"- Taylor coefficients at h_c, k = {s['k']:g} N/m: {s['lambda1']:.5g}, {s['lambda2']:.5g}, "
             f"{s['lambda3']:.5g} N m",
             f"- odd-polynomial fit over +-15 deg at h_c: 1 - R^2 = {max(1 - s['fit_r2'], 0.0):.1e}, max stiffness "
             f"error {100 * s['fit_stiffness_error']:.1e} % (paper: R^2 = 0.9984, 5 %: not reproducible)",
             f"- I_eff = {s['I_eff']:.4f} kg m^2, C(0) = {s['C0']:.4f} kg m^2: inertial floor "
             f"C/I_eff = {s['C0'] / s['I_eff']:.3f} (the paper drops C)", "",
             "## Frequency response (Eq. 18, averaging, corrected Eq. 26)", "",
             f"zeta = {r['zeta']}", "",
             "| Theta | up-jump Omega_u | down-jump Omega_d | T_R(sqrt 2), isolation [dB] | resonant [dB] |",
             "|---|---|---|---|---|"]
    for key, v in r["frequency_response"].items():
        if key.startswith("Theta="):
            lines.append(f"| {key[6:]} | {_fmt(v['up_jump'])} | {_fmt(v['down_jump'])} | "
                         f"{_fmt(v['T_R_sqrt2_dB'], 1)} | {_fmt(v['T_R_sqrt2_resonant_dB'], 1)} |")
    lines += ["", f"Linear isolator with the same zeta at sqrt 2: "
                  f"{abs(r['frequency_response']['linear_sqrt2_dB']):.1f} dB (0 dB for any zeta).", "",
              "## The four experiments: platform amplitude [deg]", "",
              "| model | " + " | ".join(f"T={T:g} s, {A:g} deg" for (T, A) in PAPER_EXPERIMENTS) + " |",
              "|---|" + "---|" * len(PAPER_EXPERIMENTS)]
    lines.append("| paper, theory | " + " | ".join(f"{v[0]:g}" for v in PAPER_EXPERIMENTS.values()) + " |")
    lines.append("| paper, experiment | " + " | ".join(f"{v[1]:g}" for v in PAPER_EXPERIMENTS.values()) + " |")
    for name, row in r["experiments"].items():
        lines.append(f"| {name} | " + " | ".join(f"{v:.3f}" for v in row.values()) + " |")
    lines += ["", "## Fig. 12: T = 12 s, 8 deg, full mechanism", "",
              "| k [N/m] | " + " | ".join(k[2:] for k in r["fig12"]) + " |",
              "|---|" + "---|" * len(r["fig12"]),
              "| |phi| [deg] | " + " | ".join(f"{v:.3f}" for v in r["fig12"].values()) + " |", "",
              "The spring acts through d3 = 12 mm: changing k from 100 to 400 N/m changes the output by "
              f"{max(r['fig12'].values()) - min(r['fig12'].values()):.3f} deg, not the strong effect the "
              "paper's Fig. 12 discussion describes.", ""]
    return "\n".join(lines)


@dataclass
class PaperReproduction:
    """The result of ``rockiso paper`` (the protocol of rockiso.results.CommandResult): the report
    (``summary()``, report.json) and its figures."""

    report: dict
    figures: dict  # file name -> matplotlib Figure

    def summary(self) -> dict:
        return self.report

    def markdown(self) -> str:
        return report_markdown(self.report)

    def plot(self):
        """The four experiments and Fig. 12 (experiments.png)."""
        return self.figures["experiments.png"]

    def files(self) -> dict[str, bytes]:
        return {**{name: plots.png(fig) for name, fig in self.figures.items()},
                "report.md": self.markdown().encode(), "report.json": json_bytes(self.report)}  # NaN -> null

    def write(self, out) -> dict[str, Path]:
        return atomic_write_files(out, self.files())


def reproduce(params: IsolatorParameters | None = None, zeta: float = 0.17, periods: int = 40) -> PaperReproduction:
    """The paper's figures and numbers, recomputed for ``params`` (default: the paper's)."""
    p = params if params is not None else IsolatorParameters()
    fit = mech.fit_polynomial(p)
    lam = mech.taylor_coefficients(p)
    phi, curves, statics_table = statics_curves(p)
    W, responses, linear_T, freq = frequency_responses(zeta)
    zetas, damp_T, damp_linear, damp = damping_curves()
    exp = experiments(p, periods)
    k_sweep = fig12(p, periods)
    report = {
        "statics": {"h_c": mech.critical_height(p), "k": p.k, "lambda1": lam["lambda1"],
                    "lambda2": lam["lambda2"], "lambda3": lam["lambda3"], "fit_r2": fit.r_squared,
                    "fit_stiffness_error": fit.max_stiffness_error, "I_eff": mech.effective_inertia(p),
                    "C0": float(mech.coupling(p, 0.0)), "curves": statics_table},
        "zeta": zeta, "frequency_response": freq, "damping": damp, "experiments": exp, "fig12": k_sweep,
        "paper_experiments": {f"T={T:g}s A={A:g}deg": {"theory": v[0], "experiment": v[1]}
                              for (T, A), v in PAPER_EXPERIMENTS.items()},
    }
    cases, series = experiments_series(exp)
    figures = {"statics.png": plots.statics_figure(phi, curves),
               "frequency_response.png": plots.frequency_response_figure(W, responses, linear_T, zeta),
               "damping.png": plots.damping_figure(zetas, damp_T, damp_linear),
               "experiments.png": plots.experiments_figure(
                   cases, series, {float(k.split("=")[1]): v for k, v in k_sweep.items()})}
    return PaperReproduction(report, figures)
