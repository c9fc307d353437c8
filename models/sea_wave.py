"""Irregular-sea deck roll: wave spectra, the 1-DOF ship roll response and a random-phase synthesis.

Conventions: omega in rad/s, spectra S(omega) one-sided in m^2 s/rad (S(f) = 2 pi S(omega)), so that
m0 = integral of S d omega = Hs^2 / 16. Deep water, zero ship speed, beam seas folded into
``slope_factor`` (mu = effective wave-slope factor, including sin(heading); mu <= 1).

The deck roll theta(t) is the sum of N cosines whose frequencies are drawn one per bin inside
[omega_min, omega_max] (so the signal does not repeat after 2 pi / d omega as equally spaced
components would), with phases uniform[0, 2 pi) + arg H(omega_i). It is evaluated analytically at
the requested t, so the signal is the same on every time grid.

References: DNV-RP-C205 (2021) sec. 3.5.5 (JONSWAP, A_gamma = 1 - 0.287 ln gamma, gamma rule);
Fossen, Handbook of Marine Craft Hydrodynamics (2011), roll RAO and damping ratios.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Callable

import numpy as np

from .excitation import MAX_ANGLE, MIN_PERIOD, Chirp, Harmonic, ramped, smooth_ramp_array
from .rao_table import RaoTable, RaoTableError, check_band, load_rao
from .validation import ParameterError, derive, parameter_names, spec, validate_dataclass

G = 9.80665  # m/s^2, standard gravity (deep-water dispersion k = omega^2 / G)
# Physically meaningful floors instead of "> 0" (Tp = 5e-324 s was inside the range and made the
# spectrum NaN with status OK): ocean waves and ship rolls are slower than 1 s.
MIN_WAVE_PERIOD = 1.0  # s, spectral peak period
MIN_ROLL_PERIOD = 1.0  # s, natural roll period
INT32_MAX = 2 ** 31 - 1  # an FMI 2 Integer is 32 bits

PIERSON_MOSKOWITZ = 1
JONSWAP = 2
ROLL_FILTER = 1  # roll_model: the 1-DOF roll filter (roll_period, roll_damping, slope_factor)
RAO_TABLE = 2  # roll_model: a roll RAO table (rao_file, heading; rockiso.models.rao_table)

__all__ = [
    "G", "PIERSON_MOSKOWITZ", "JONSWAP", "pierson_moskowitz", "jonswap", "dnv_gamma",
    "wave_spectrum", "roll_rao", "roll_spectrum", "spectral_moment", "IrregularSea",
    "SeaWaveParameters", "make_excitation", "ROLL_FILTER", "RAO_TABLE",
]


def _positive_omega(omega: Any) -> tuple[np.ndarray, np.ndarray]:
    w = np.asarray(omega, dtype=float)
    pos = w > 0.0
    return np.where(pos, w, 1.0), pos  # 1.0 is a dummy value where omega <= 0 (S = 0 there)


def pierson_moskowitz(omega: Any, Hs: float, Tp: float) -> np.ndarray:
    """Two-parameter Pierson-Moskowitz (Bretschneider / ITTC) spectrum S(omega) in m^2 s/rad.

    S = (5/16) Hs^2 wp^4 omega^-5 exp(-(5/4) (wp/omega)^4), wp = 2 pi / Tp; 0 for omega <= 0.
    """
    w, pos = _positive_omega(omega)
    wp = 2.0 * math.pi / Tp
    r4 = (wp / w) ** 4
    s = (5.0 / 16.0) * Hs * Hs * r4 / w * np.exp(-1.25 * r4)
    return np.where(pos, s, 0.0)


def jonswap(omega: Any, Hs: float, Tp: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP spectrum (DNV-RP-C205): A_gamma S_PM gamma^exp(-(omega - wp)^2 / (2 sigma^2 wp^2)).

    sigma = 0.07 for omega <= wp, 0.09 above; A_gamma = 1 - 0.287 ln(gamma) keeps m0 within about
    0.3 % of Hs^2/16 for gamma in [1, 5] (gamma = 1 is Pierson-Moskowitz).
    """
    w = np.asarray(omega, dtype=float)
    wp = 2.0 * math.pi / Tp
    sigma = np.where(w <= wp, 0.07, 0.09)
    peak = gamma ** np.exp(-((w - wp) ** 2) / (2.0 * sigma * sigma * wp * wp))
    return (1.0 - 0.287 * math.log(gamma)) * pierson_moskowitz(w, Hs, Tp) * peak


def dnv_gamma(Hs: float, Tp: float) -> float:
    """DNV-RP-C205 peak-shape parameter: 5 if Tp/sqrt(Hs) <= 3.6, exp(5.75 - 1.15 Tp/sqrt(Hs)) up to 5,
    1 if Tp/sqrt(Hs) >= 5 (Tp in s, Hs in m)."""
    r = Tp / math.sqrt(Hs)
    if r <= 3.6:
        return 5.0
    if r >= 5.0:
        return 1.0
    return math.exp(5.75 - 1.15 * r)


def wave_spectrum(omega: Any, Hs: float, Tp: float, spectrum: int = JONSWAP,
                  gamma: float = 3.3) -> np.ndarray:
    """S_zeta(omega) for ``spectrum`` 1 (Pierson-Moskowitz) or 2 (JONSWAP with ``gamma``)."""
    if spectrum == PIERSON_MOSKOWITZ:
        return pierson_moskowitz(omega, Hs, Tp)
    if spectrum == JONSWAP:
        return jonswap(omega, Hs, Tp, gamma)
    raise ParameterError("spectrum", spectrum, "1 (Pierson-Moskowitz) or 2 (JONSWAP)")


def roll_rao(omega: Any, roll_period: float, roll_damping: float, slope_factor: float = 1.0,
             g: float = G) -> np.ndarray:
    """Complex roll response per metre of wave amplitude, rad/m.

    From phi'' + 2 z wn phi' + wn^2 phi = wn^2 mu k zeta(t), k = omega^2 / g:
    H(omega) = mu (omega^2/g) wn^2 / (wn^2 - omega^2 + 2i z wn omega), wn = 2 pi / roll_period.
    For a wave zeta = cos(omega t) the roll is |H| cos(omega t + arg H).
    """
    w = np.asarray(omega, dtype=float)
    wn = 2.0 * math.pi / roll_period
    return slope_factor * (w * w / g) * wn * wn / (wn * wn - w * w + 2j * roll_damping * wn * w)


def roll_spectrum(omega: Any, Hs: float, Tp: float, spectrum: int = JONSWAP, gamma: float = 3.3,
                  roll_period: float = 8.0, roll_damping: float = 0.1,
                  slope_factor: float = 1.0) -> np.ndarray:
    """S_roll(omega) = |H(omega)|^2 S_zeta(omega) in rad^2 s/rad."""
    h = roll_rao(omega, roll_period, roll_damping, slope_factor)
    return (h.real ** 2 + h.imag ** 2) * wave_spectrum(omega, Hs, Tp, spectrum, gamma)


def spectral_moment(s: Callable[[np.ndarray], np.ndarray], n: int, omega_min: float,
                    omega_max: float, points: int = 20001) -> float:
    """m_n = integral of omega^n S(omega) over [omega_min, omega_max] (composite Simpson rule)."""
    from scipy.integrate import simpson

    w = np.linspace(omega_min, omega_max, points)
    return float(simpson(w ** n * s(w), x=w))


@dataclass(frozen=True)
class IrregularSea:
    """Deck roll in an irregular sea, a callable ``e(t) -> (theta, theta_dot, theta_ddot)``.

    theta = offset + ramp(t) sum a_i cos(w_i t + e_i), a_i = |H(w_i)| sqrt(2 S_zeta(w_i) dw) (times
    sqrt(-ln U_i), U_i uniform(0, 1], when ``random_amplitudes``: Rayleigh amplitudes give a Gaussian
    process whose variance differs between realisations; fixed amplitudes give the same variance in
    every realisation), e_i = uniform[0, 2 pi) + arg H(w_i), w_i uniform inside bin i of width
    dw = (omega_max - omega_min) / n_components. Random numbers come from
    ``numpy.random.default_rng(seed)`` in a fixed order (frequencies, phases, amplitudes), so the
    frequencies and phases do not depend on ``random_amplitudes``.

    ``t`` may be a float (returns floats; no numpy allocation, buffers are reused) or an array
    (returns arrays of the same shape).
    """

    Hs: float = spec(3.25, "m", "significant wave height (default: sea state 5, 2.5-4 m)",
                     0.0, 30.0, lo_open=True)
    Tp: float = spec(9.7, "s", "spectral peak period (default: sea state 5 modal period)",
                     MIN_WAVE_PERIOD, 40.0)
    spectrum: int = spec(JONSWAP, "1", "wave spectrum: 1 Pierson-Moskowitz, 2 JONSWAP", 1, 2,
                         kind="integer")
    gamma: float = spec(3.3, "1", "JONSWAP peak enhancement (DNV-RP-C205 default 3.3)", 1.0, 7.0)
    roll_period: float = spec(8.0, "s", "ship natural roll period", MIN_ROLL_PERIOD, 60.0)
    roll_damping: float = spec(0.1, "1", "ship roll damping ratio (typical 0.03-0.15)", 0.0, 1.0,
                               lo_open=True)
    slope_factor: float = spec(1.0, "1", "effective wave-slope factor mu (incl. sin(heading))",
                               0.0, 1.0)
    n_components: int = spec(200, "1", "number of harmonic components", 1, 100000,
                             kind="integer")
    omega_min: float = spec(0.2, "rad/s", "lowest component frequency", 0.0, None)
    omega_max: float = spec(3.0, "rad/s", "highest component frequency (theta_ddot variance grows "
                            "with it)", 0.0, 100.0, lo_open=True)
    random_amplitudes: bool = spec(False, "1", "Rayleigh-distributed amplitudes (else fixed)",
                                   kind="boolean")
    seed: int = spec(0, "1", "seed of numpy.random.default_rng", 0, INT32_MAX, kind="integer")
    offset: float = spec(0.0, "rad", "constant added to theta (not ramped)", -MAX_ANGLE, MAX_ANGLE)
    ramp_time: float = spec(10.0, "s", "C2 start ramp duration, 0 = none", 0.0, None)
    roll_model: int = spec(ROLL_FILTER, "1", "ship roll: 1 roll filter (roll_period, roll_damping, "
                           "slope_factor), 2 RAO table (rao_file, heading)", 1, 2, kind="integer")
    heading: float = spec(90.0, "deg", "wave heading for the RAO table (90 beam seas, 180 head "
                          "seas); must lie inside the table's headings", -360.0, 360.0)
    # The table itself (roll_model 2): data, not a parameter (SeaWaveParameters reads it from rao_file).
    rao: Any = field(default=None, repr=False, compare=False)

    # Derived arrays (not parameters): frequencies, phases, amplitudes and reusable buffers.
    omega: np.ndarray = field(init=False, repr=False, compare=False)
    phase: np.ndarray = field(init=False, repr=False, compare=False)
    amplitude: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        validate_dataclass(self)
        _check_omega_band(self.omega_min, self.omega_max)
        n = int(self.n_components)
        rng = np.random.default_rng(int(self.seed))
        dw = (self.omega_max - self.omega_min) / n
        w = self.omega_min + dw * (np.arange(n) + rng.random(n))
        u_phase = rng.random(n)
        u_amp = 1.0 - rng.random(n)  # in (0, 1]: -ln(u) finite
        if self.roll_model == RAO_TABLE:
            if not isinstance(self.rao, RaoTable):
                raise RaoTableError("rao_file", None, "roll_model = 2 needs a roll RAO table; none "
                                    "was given")
            check_band(self.rao, lambda x: wave_spectrum(x, self.Hs, self.Tp, self.spectrum,
                                                         self.gamma), 2.0 * math.pi / self.Tp,
                       self.omega_min, self.omega_max)
        h = self.transfer(w)
        a = derive("the components' roll amplitudes", "the wave spectrum (Hs, Tp, spectrum, gamma) "
                   "through the roll RAO (roll_period, roll_damping, slope_factor)", self,
                   ("Hs", "Tp", "spectrum", "gamma", "roll_period", "roll_damping", "slope_factor",
                    "omega_min", "omega_max", "n_components"),
                   lambda: np.abs(h) * np.sqrt(2.0 * wave_spectrum(w, self.Hs, self.Tp, self.spectrum,
                                                                  self.gamma) * dw))
        if self.random_amplitudes:
            a = a * np.sqrt(-np.log(u_amp))
        e = 2.0 * np.pi * u_phase + np.angle(h)
        object.__setattr__(self, "omega", w)
        object.__setattr__(self, "phase", e)
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "_aw", a * w)
        object.__setattr__(self, "_aww", a * w * w)
        # The scalar path (the FMU's, once per communication step): the phases go into one buffer,
        # cos and sin into the two halves of another, and one matrix-vector product gives
        # (f, f', f''): four numpy calls and no allocation but the 3-vector (it was eight calls).
        weights = np.zeros((3, 2 * n))
        weights[0, :n] = a
        weights[1, n:] = -a * w
        weights[2, :n] = -a * w * w
        cos_sin = np.empty(2 * n)
        object.__setattr__(self, "_weights", weights)
        object.__setattr__(self, "_arg", np.empty(n))
        object.__setattr__(self, "_cos_sin", cos_sin)
        object.__setattr__(self, "_cos", cos_sin[:n])
        object.__setattr__(self, "_sin", cos_sin[n:])

    def __reduce__(self):
        # Pickle (FMU state) the parameters only: the arrays are rebuilt, bit-identically, from the seed.
        return _rebuild, (type(self), {f.name: getattr(self, f.name) for f in fields(self) if f.init})

    @property
    def variance(self) -> float:
        """Variance of the synthesised theta (sum a_i^2 / 2), rad^2."""
        return float(0.5 * np.sum(self.amplitude ** 2))

    def transfer(self, omega: Any) -> np.ndarray:
        """The complex roll RAO (rad per m of wave amplitude) at ``omega``: the roll filter's
        (roll_model 1) or the table's at ``heading`` (roll_model 2)."""
        if self.roll_model == RAO_TABLE:
            return self.rao.at(omega, self.heading)
        return roll_rao(omega, self.roll_period, self.roll_damping, self.slope_factor)

    def roll_spectrum(self, omega: Any) -> np.ndarray:
        """The target roll spectrum S_roll(omega) = |H|^2 S_zeta of this sea and ship."""
        h = self.transfer(omega)
        return (h.real ** 2 + h.imag ** 2) * wave_spectrum(omega, self.Hs, self.Tp, self.spectrum,
                                                          self.gamma)

    def __call__(self, t: Any):
        if isinstance(t, float) or np.ndim(t) == 0:  # float first: the FMU's path, no numpy call
            return self._scalar(float(t))
        return self._array(np.asarray(t, dtype=float))

    def _scalar(self, t: float) -> tuple[float, float, float]:
        arg = np.multiply(self.omega, t, out=self._arg)
        arg += self.phase
        np.cos(arg, out=self._cos)
        np.sin(arg, out=self._sin)
        f, df, ddf = self._weights.dot(self._cos_sin).tolist()
        th, thd, thdd = ramped(t, self.ramp_time, f, df, ddf)
        return self.offset + th, thd, thdd

    def _array(self, t: np.ndarray, chunk: int = 4096):
        flat = t.ravel()
        f = np.empty(flat.size)
        df = np.empty(flat.size)
        ddf = np.empty(flat.size)
        for i in range(0, flat.size, chunk):
            arg = np.multiply.outer(flat[i:i + chunk], self.omega)
            arg += self.phase
            c = np.cos(arg)
            s = np.sin(arg, out=arg)
            f[i:i + chunk] = c @ self.amplitude
            df[i:i + chunk] = -(s @ self._aw)
            ddf[i:i + chunk] = -(c @ self._aww)
        w, dw, ddw = smooth_ramp_array(flat, self.ramp_time)
        th = w * f
        thd = dw * f + w * df
        thdd = ddw * f + 2.0 * dw * df + w * ddf
        shape = t.shape
        return (self.offset + th).reshape(shape), thd.reshape(shape), thdd.reshape(shape)


def _rebuild(cls: type, params: dict) -> Any:
    return cls(**params)


def _check_omega_band(omega_min: float, omega_max: float) -> None:
    if not omega_min < omega_max:
        raise ParameterError("omega_min", omega_min,
                             f"omega_min < omega_max = {omega_max:g} rad/s", "rad/s")


def _same_spec(cls: type, name: str) -> Any:
    """A field with the default and metadata of ``cls.name``: one source of truth per parameter."""
    f = next(f for f in fields(cls) if f.name == name)
    return field(default=f.default, metadata=f.metadata)


HARMONIC, CHIRP, IRREGULAR = 1, 2, 3


@dataclass(frozen=True)
class SeaWaveParameters:
    """Every parameter of the SeaWave FMU (all modes), with units and valid ranges.

    All fields are validated whatever the mode (a bad value is an error even if unused), including
    the cross-field check omega_min < omega_max.
    """

    mode: int = spec(IRREGULAR, "1", "1 harmonic, 2 linear chirp, 3 irregular sea", 1, 3,
                     kind="integer")
    amplitude: float = _same_spec(Chirp, "amplitude")
    period: float = spec(8.0, "s", "harmonic period (paper: ship rocking periods 3-12 s)",
                         MIN_PERIOD, None)
    phase: float = spec(0.0, "rad", "harmonic phase")
    f_start: float = _same_spec(Chirp, "f_start")
    f_end: float = _same_spec(Chirp, "f_end")
    sweep_time: float = _same_spec(Chirp, "sweep_time")
    offset: float = _same_spec(Chirp, "offset")
    ramp_time: float = _same_spec(Chirp, "ramp_time")
    Hs: float = _same_spec(IrregularSea, "Hs")
    Tp: float = _same_spec(IrregularSea, "Tp")
    spectrum: int = _same_spec(IrregularSea, "spectrum")
    gamma: float = _same_spec(IrregularSea, "gamma")
    roll_period: float = _same_spec(IrregularSea, "roll_period")
    roll_damping: float = _same_spec(IrregularSea, "roll_damping")
    slope_factor: float = _same_spec(IrregularSea, "slope_factor")
    n_components: int = _same_spec(IrregularSea, "n_components")
    omega_min: float = _same_spec(IrregularSea, "omega_min")
    omega_max: float = _same_spec(IrregularSea, "omega_max")
    random_amplitudes: bool = _same_spec(IrregularSea, "random_amplitudes")
    seed: int = _same_spec(IrregularSea, "seed")
    roll_model: int = _same_spec(IrregularSea, "roll_model")
    heading: float = _same_spec(IrregularSea, "heading")
    rao_file: str = spec("roll_rao.csv", "", "roll RAO table (roll_model 2): a CSV file, relative to "
                         "the FMU's resources folder", kind="string")

    def __post_init__(self) -> None:
        validate_dataclass(self)
        _check_omega_band(self.omega_min, self.omega_max)

    def excitation(self, resources: Any = None) -> Callable:
        """The callable ``e(t) -> (theta, theta_dot, theta_ddot)`` of the selected mode.

        ``resources`` is the folder ``rao_file`` is relative to (the FMU's resources folder); the
        table is read only for the irregular sea with roll_model 2."""
        if self.mode == HARMONIC:
            return Harmonic(self.amplitude, self.period, self.phase, self.offset, self.ramp_time)
        if self.mode == CHIRP:
            return Chirp(self.amplitude, self.f_start, self.f_end, self.sweep_time, self.offset,
                         self.ramp_time)
        rao = None
        if self.roll_model == RAO_TABLE:
            rao = load_rao(self.rao_file, resources)
        return IrregularSea(**{n: getattr(self, n) for n in parameter_names(IrregularSea)}, rao=rao)


def make_excitation(mode: int, resources: Any = None, **params: Any) -> Callable:
    """Build the excitation of ``mode`` (1 harmonic, 2 chirp, 3 irregular) from SeaWave parameters
    (``rao_file`` relative to the folder ``resources``).

    Unknown keyword arguments raise TypeError; all given values are validated (ParameterError).
    """
    return SeaWaveParameters(mode=mode, **params).excitation(resources)
