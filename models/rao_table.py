"""A ship's roll response amplitude operator (RAO) from a table: reading, checking, interpolating.

The table is data a naval architect has (a panel code such as WAMIT, Capytaine, ShipX or AQWA, or
model tests): per wave frequency and heading, the roll amplitude per metre of wave amplitude and its
phase. The file format (CSV, UTF-8, ``#`` comment lines allowed anywhere)::

    omega_rad_s,heading_deg,roll_amplitude_rad_per_m,roll_phase_deg
    0.10,90,0.0101,-0.3
    0.12,90,0.0146,-0.4
    ...

one row per (heading, frequency), in blocks of one heading each (the blocks in any order, each heading
once), every block on the same frequencies (a full grid). The header declares the units, one column
of each group in any order (:data:`FREQUENCY_COLUMNS` and the others):

- the frequency: ``omega_rad_s`` (rad/s), ``frequency_hz`` (Hz) or ``period_s`` (s); inside a block
  strictly ascending or strictly descending (a table by period ascends in period);
- ``heading_deg``;
- the amplitude per metre of wave amplitude: ``roll_amplitude_rad_per_m`` or ``roll_amplitude_deg_per_m``;
- the phase: ``roll_phase_deg`` or ``roll_phase_rad``.

Read into SI (rad/s, rad/m, rad): a table in deg/m declared as such is the same table as in rad/m.
The phase is that of roll relative to the wave elevation at the ship's
origin: for a wave zeta = cos(omega t) the roll is A cos(omega t + phase) (the convention of
:func:`rockiso.models.sea_wave.roll_rao`). Heading in degrees, 90 = beam seas, 180 = head seas
(Capytaine's ``wave_direction`` 0 is a wave travelling along +x, i.e. from astern; the table's
heading is the same angle in degrees).

Interpolation (:meth:`RaoTable.at`): linear in heading, then linear in frequency, of the amplitude and
of the phase unwrapped along frequency. Not of the real and imaginary parts: at the roll resonance
the phase turns through 180 degrees within a few damping widths, and a straight line between two
complex samples on either side of it cuts across the circle the RAO describes, so the amplitude
would dip between samples exactly where it is largest (for a damping ratio 0.05 and samples 0.02
rad/s apart straddling the peak the largest amplitude error is 6.1 % of the peak that way, 3.1 %
in amplitude and phase; over sea state 5 through the default roll filter sampled every 0.02 rad/s
the roll's rms error is 0.41 % against 0.85 %, every 0.05 rad/s 2.3 % against 4.5 %: measured in
tests/test_rao_table.py, where the time series shows exactly the error the components predict).
Outside the table's frequencies the RAO is taken as zero: :func:`check_band` has made sure that the
sea has no more than :data:`ENERGY_OUTSIDE` of its energy there.

Hostile tables are refused in one line naming the file, the line and what is valid: not the
columns above, a field that is not a number, a non-finite value, a negative amplitude, a phase
beyond :data:`MAX_PHASE_DEG`, frequencies out of order, a heading given twice, an incomplete grid, a
file larger than :data:`MAX_TABLE_BYTES`. So is a table no hull can have, which is a table declared
in the wrong units (:func:`check_plausible`): a roll per unit of wave slope beyond
:data:`MAX_ROLL_PER_SLOPE`, a roll resonance outside :data:`ROLL_PERIOD_RANGE`.
"""
from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from .validation import ParameterError
from .xsd_numbers import parse_double

__all__ = ["COLUMNS", "FREQUENCY_COLUMNS", "HEADING_COLUMN", "AMPLITUDE_COLUMNS", "PHASE_COLUMNS",
           "MAX_TABLE_BYTES", "ENERGY_OUTSIDE", "MAX_GAP", "MAX_ROLL_PER_SLOPE", "ROLL_PERIOD_RANGE",
           "RaoTable", "RaoTableError", "RaoBandError", "read_rao_csv", "format_rao_csv",
           "check_plausible", "resolve_table_path", "load_rao", "energy_band", "check_band"]

COLUMNS = ("omega_rad_s", "heading_deg", "roll_amplitude_rad_per_m", "roll_phase_deg")
#: The largest table file read: 16 MiB holds 1000 frequencies x 180 headings (about 60 bytes a row);
#: anything larger is refused before it is read, so a wrong file cannot fill the host's memory.
MAX_TABLE_BYTES = 16 * 2 ** 20
#: The band a table must cover is where the wave spectrum holds all but this fraction of its energy
#: (half of it below the band, half above), inside [omega_min, omega_max].
ENERGY_OUTSIDE = 1e-4
#: Inside that band no two consecutive table frequencies may be further apart than this fraction of
#: the spectral peak frequency (the JONSWAP peak's width parameter sigma is 0.07-0.09 of it).
MAX_GAP = 0.1
_HEADING_TOLERANCE = 1e-9  # deg


class RaoTableError(ParameterError):
    """A roll RAO table that cannot be used: the message names the file (and the line), what is
    wrong and what is valid."""

    def __init__(self, name: str, value: Any, why: str):
        self.name, self.value, self.valid, self.unit = name, value, why, ""
        ValueError.__init__(self, f"{name} = {value!r}: {why}")


@dataclass(frozen=True, eq=False)
class RaoTable:
    """A roll RAO on a grid: ``amplitude[j, i]`` (rad/m) and ``phase[j, i]`` (rad, unwrapped along
    frequency) at ``omega[i]`` (rad/s, strictly ascending) and ``heading[j]`` (deg, strictly
    ascending). ``source`` names where it came from (in error messages)."""

    omega: np.ndarray
    heading: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    source: str = "the RAO table"
    name: str = "rao_file"  # the parameter that named it, for error messages

    @classmethod
    def from_complex(cls, omega: Any, heading: Any, rao: Any, source: str = "the RAO table",
                     name: str = "rao_file") -> "RaoTable":
        """A table from complex values ``rao[j, i]`` (heading j, frequency i), e.g. a transfer function
        sampled."""
        h = np.asarray(rao, dtype=complex).reshape(len(np.atleast_1d(heading)), len(omega))
        return cls(np.asarray(omega, dtype=float), np.atleast_1d(np.asarray(heading, dtype=float)),
                   np.abs(h), np.unwrap(np.angle(h), axis=1), source, name)

    def _at_heading(self, heading: float) -> tuple[np.ndarray, np.ndarray]:
        """Amplitude and unwrapped phase at the table's frequencies for ``heading`` (deg)."""
        hd = self.heading
        lo, hi = float(hd[0]), float(hd[-1])
        if not (math.isfinite(heading) and lo - _HEADING_TOLERANCE <= heading <= hi + _HEADING_TOLERANCE):
            valid = (f"heading = {lo:g} deg, the only heading of {self.source}" if len(hd) == 1 else
                     f"{lo:g} deg <= heading <= {hi:g} deg, the headings of {self.source}")
            raise ParameterError("heading", heading, valid, "deg")
        if len(hd) == 1:
            return self.amplitude[0], self.phase[0]
        j = int(np.clip(np.searchsorted(hd, heading, side="right") - 1, 0, len(hd) - 2))
        w = (heading - hd[j]) / (hd[j + 1] - hd[j])
        amp = (1.0 - w) * self.amplitude[j] + w * self.amplitude[j + 1]
        # the phase difference between neighbouring headings taken the short way round
        dphi = np.angle(np.exp(1j * (self.phase[j + 1] - self.phase[j])))
        return amp, np.unwrap(self.phase[j] + w * dphi)

    def at(self, omega: Any, heading: float) -> np.ndarray:
        """The complex RAO (rad/m) at frequencies ``omega`` (rad/s) for ``heading`` (deg); zero outside
        the table's frequencies (see the module docstring)."""
        amp, phase = self._at_heading(float(heading))
        w = np.asarray(omega, dtype=float)
        a = np.interp(w, self.omega, amp, left=0.0, right=0.0)
        p = np.interp(w, self.omega, phase)
        return a * np.exp(1j * p)


def format_rao_csv(table: RaoTable, comments: list[str] = (), digits: int = 10) -> str:
    """The CSV text of ``table`` (phases wrapped to (-180, 180] deg), ``comments`` as ``#`` lines first."""
    out = io.StringIO()
    for c in comments:
        out.write(f"# {c}\n")
    out.write(",".join(COLUMNS) + "\n")
    for j, hd in enumerate(table.heading):
        deg = np.degrees(np.angle(np.exp(1j * table.phase[j])))
        for i, w in enumerate(table.omega):
            out.write(f"{w:.{digits}g},{hd:.{digits}g},{table.amplitude[j, i]:.{digits}g},"
                      f"{deg[i]:.{digits}g}\n")
    return out.getvalue()


#: The columns a table may have, one of each group, in any order: the frequency as omega (rad/s), as
#: frequency (Hz) or as period (s); the heading (deg); the amplitude per metre of wave amplitude in
#: rad/m or deg/m; the phase in deg or rad. Each maps the column's value onto SI (rad/s, rad/m, rad).
FREQUENCY_COLUMNS = {"omega_rad_s": "rad/s", "frequency_hz": "Hz", "period_s": "s"}
HEADING_COLUMN = "heading_deg"
AMPLITUDE_COLUMNS = {"roll_amplitude_rad_per_m": 1.0,
                     "roll_amplitude_deg_per_m": math.pi / 180.0}
PHASE_COLUMNS = {"roll_phase_deg": math.pi / 180.0, "roll_phase_rad": 1.0}
_GROUPS = (("frequency", tuple(FREQUENCY_COLUMNS)), ("heading", (HEADING_COLUMN,)),
           ("amplitude", tuple(AMPLITUDE_COLUMNS)), ("phase", tuple(PHASE_COLUMNS)))
VALID_HEADER = ("one column of each group, in any order: " +
                "; ".join(" or ".join(names) for _, names in _GROUPS) +
                f" (e.g. {','.join(COLUMNS)!r})")
#: The largest |phase| read, in degrees (a phase unwrapped over many turns stays far below it; 1e300
#: is no phase).
MAX_PHASE_DEG = 1e6
#: Standard gravity for the wave number of deep water, k = omega^2 / g (as rockiso.models.sea_wave).
G = 9.80665
#: The largest roll per unit of wave slope |RAO| / (omega^2 / g) a hull can have: at a resonance it
#: is the dynamic magnification, 1 / (2 zeta) for a damping ratio zeta, and no hull rolls with less
#: than 1 % of critical damping (ships and barges are 3 % to 15 %, docs/physics.md). Tables read in
#: the wrong units go far beyond: the reference barge in deg/m read as rad/m reaches about 300.
MAX_ROLL_PER_SLOPE = 50.0
#: s: the periods between which a hull's roll resonance lies (a small workboat rolls at 2-4 s, a
#: ship at 6-25 s, a semi-submersible at up to a minute). A table whose resonance falls outside is
#: read in the wrong frequency unit: a rad/s column read as Hz puts an 8 s roll at 1.3 s.
ROLL_PERIOD_RANGE = (2.0, 60.0)
#: A heading whose largest roll per unit slope is below this share of the table's largest has no
#: resonance to check (head seas on a symmetric hull: numerically zero roll).
_MIN_RESONANT = 1e-3


def _to_omega(column: str, x: np.ndarray) -> np.ndarray:
    unit = FREQUENCY_COLUMNS[column]
    if unit == "rad/s":
        return np.asarray(x, dtype=float)
    if unit == "Hz":
        return 2.0 * math.pi * np.asarray(x, dtype=float)
    return 2.0 * math.pi / np.asarray(x, dtype=float)


def _header(fields: list[str]) -> dict[str, tuple[int, str]] | str:
    """group -> (column index, column name) of a header line, or why it is not a valid header."""
    found: dict[str, tuple[int, str]] = {}
    known = {name: group for group, names in _GROUPS for name in names}
    for i, f in enumerate(fields):
        group = known.get(f)
        if group is None:
            return f"column {f!r} is not one rockiso reads"
        if group in found:
            return f"columns {found[group][1]!r} and {f!r} both give the {group}"
        found[group] = (i, f)
    missing = [g for g, _ in _GROUPS if g not in found]
    if missing:
        return f"it has no {' and no '.join(missing)} column"
    return found


def read_rao_csv(path: str | os.PathLike, name: str = "rao_file", shown: str | None = None) -> RaoTable:
    """Read and check a roll RAO table (the module docstring's format, in the units its header
    declares: see :data:`FREQUENCY_COLUMNS`, :data:`AMPLITUDE_COLUMNS`, :data:`PHASE_COLUMNS`) into
    SI units, then :func:`check_plausible`. ``name`` and ``shown`` (the value the user gave, default
    the path) go into the error messages."""
    path = Path(path)
    shown = str(path) if shown is None else shown
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise RaoTableError(name, shown, f"cannot be read ({exc.strerror or exc}); valid is a roll RAO "
                            f"table file (CSV with {VALID_HEADER})") from None
    if size > MAX_TABLE_BYTES:
        raise RaoTableError(name, shown, f"the file is {size / 2 ** 20:.1f} MiB; a roll RAO table may be "
                            f"at most {MAX_TABLE_BYTES // 2 ** 20} MiB")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise RaoTableError(name, shown, "is not UTF-8 text; valid is a CSV file") from None
    except OSError as exc:
        raise RaoTableError(name, shown, f"cannot be read ({exc.strerror or exc})") from None

    def bad(line: int, why: str) -> RaoTableError:
        return RaoTableError(name, shown, f"line {line}: {why}")

    header: dict[str, tuple[int, str]] | None = None
    rows: list[tuple[int, float, float, float, float]] = []
    reader = csv.reader(io.StringIO(text))
    while True:
        try:
            fields = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:  # e.g. a field beyond csv's field size limit (128 KiB)
            raise bad(reader.line_num, f"not a CSV line ({exc})") from None
        line_no = reader.line_num
        if not fields or not "".join(fields).strip() or fields[0].lstrip().startswith("#"):
            continue
        fields = [f.strip() for f in fields]
        if header is None:
            found = _header(fields)
            if isinstance(found, str):
                raise bad(line_no, f"the header is {','.join(fields)!r}: {found}; valid is {VALID_HEADER}")
            header = found
            order = [header[g] for g, _ in _GROUPS]  # (index, column) of frequency, heading, amplitude, phase
            continue
        if len(fields) != len(header):
            raise bad(line_no, f"{len(fields)} fields; valid is {len(header)} "
                      f"({','.join(c for _, c in sorted(header.values()))})")
        values = []
        for i, col in order:
            f = fields[i]
            if f.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                raise bad(line_no, f"{col} = {f} is not finite; valid is a finite number")
            try:
                v = parse_double(f)  # the one xs:double reader: no 9_0, no non-ASCII digits
            except ValueError as exc:
                raise bad(line_no, f"{col} = {f!r} is {exc}") from None
            values.append(v)
        x, hd, amp, ph = values
        if x <= 0.0:
            raise bad(line_no, f"{order[0][1]} = {x:g}; valid is {order[0][1]} > 0")
        if amp < 0.0:
            raise bad(line_no, f"{order[2][1]} = {amp:g}; valid is an amplitude >= 0")
        phase_deg = ph if order[3][1] == "roll_phase_deg" else math.degrees(ph)
        if not abs(phase_deg) <= MAX_PHASE_DEG:
            raise bad(line_no, f"{order[3][1]} = {ph:g}; valid is a phase within +-{MAX_PHASE_DEG:g} deg")
        rows.append((line_no, x, hd, amp, ph))
    if header is None:
        raise RaoTableError(name, shown, f"has no header line; valid is a CSV file whose first line "
                            f"names its columns, {VALID_HEADER}")
    freq_col, amp_col, phase_col = order[0][1], order[2][1], order[3][1]
    # blocks of one heading each, in file order
    blocks: list[list[tuple]] = []
    for row in rows:
        if blocks and blocks[-1][0][2] == row[2]:
            blocks[-1].append(row)
        else:
            blocks.append([row])
    if not blocks:
        raise RaoTableError(name, shown, "has no rows; valid is at least 2 frequencies per heading")
    first_line: dict[float, int] = {}
    for b in blocks:
        hd = b[0][2]
        if hd in first_line:
            raise bad(b[0][0], f"heading_deg = {hd:g} again (its block began on line {first_line[hd]}): "
                      f"valid is one block of rows per heading")
        first_line[hd] = b[0][0]
    for b in blocks:
        if len(b) < 2:
            raise bad(b[0][0], f"heading {b[0][2]:g} deg has 1 frequency; valid is at least 2")
        ascending = b[1][1] > b[0][1]
        for row, prev in zip(b[1:], b):
            if not (row[1] > prev[1] if ascending else row[1] < prev[1]):
                raise bad(row[0], f"{freq_col} = {row[1]:g} after {prev[1]:g} (heading {row[2]:g} "
                          f"deg): the {freq_col} values are not strictly "
                          f"{'ascending' if ascending else 'descending'} (valid: each heading's rows "
                          f"in one order, ascending or descending)")
    blocks.sort(key=lambda b: b[0][2])
    grids = []
    for b in blocks:
        x = np.array([r[1] for r in b])
        order_i = np.argsort(_to_omega(freq_col, x))
        grids.append((b, order_i, _to_omega(freq_col, x)[order_i]))
    omega = grids[0][2]
    for b, _, w in grids[1:]:
        if len(w) != len(omega) or not np.array_equal(w, omega):
            raise bad(b[0][0], f"heading {b[0][2]:g} deg has other frequencies than heading "
                      f"{grids[0][0][0][2]:g} deg; valid is a full grid (every heading on the same "
                      f"frequencies)")
    amplitude = np.array([np.array([r[3] for r in b])[o] for b, o, _ in grids]) * AMPLITUDE_COLUMNS[amp_col]
    phase = np.unwrap(np.array([np.array([r[4] for r in b])[o] for b, o, _ in grids])
                      * PHASE_COLUMNS[phase_col], axis=1)
    heading = np.array([b[0][2] for b, _, _ in grids])
    table = RaoTable(omega, heading, amplitude, phase, shown, name)
    check_plausible(table, freq_col, amp_col, np.array([r[1] for r in grids[0][0]])[grids[0][1]])
    return table


def _unit_hint(freq_col: str, amp_col: str, too: str) -> str:
    """What a table in the wrong units would be called instead (for the plausibility messages)."""
    hints = []
    if too == "large" and amp_col == "roll_amplitude_rad_per_m":
        hints.append("the amplitudes in deg/m (name the column roll_amplitude_deg_per_m)")
    if freq_col != "frequency_hz":
        hints.append("the frequencies in Hz (frequency_hz)")
    if freq_col != "omega_rad_s":
        hints.append("in rad/s (omega_rad_s)")
    if freq_col != "period_s":
        hints.append("periods in s (period_s)")
    return "are " + " or ".join(hints) + "?" if hints else ""


def check_plausible(table: RaoTable, frequency_column: str = "omega_rad_s",
                    amplitude_column: str = "roll_amplitude_rad_per_m", raw=None) -> None:
    """Refuse a table no hull can have, which is a table read in the wrong units: a roll per unit of
    wave slope beyond :data:`MAX_ROLL_PER_SLOPE`, or a roll resonance (the peak of that ratio inside
    the table) at a period outside :data:`ROLL_PERIOD_RANGE`. ``raw``: the frequency column's values
    in the file's unit, ascending in omega (for the message: what another unit would make of them)."""
    k = table.omega ** 2 / G
    lo, hi = ROLL_PERIOD_RANGE
    largest = float(np.max(table.amplitude / k))
    for j, hd in enumerate(table.heading):
        ratio = table.amplitude[j] / k
        i = int(np.argmax(ratio))
        peak, w = float(ratio[i]), float(table.omega[i])
        if peak > MAX_ROLL_PER_SLOPE:
            raise RaoTableError(table.name, table.source, (
                f"heading {hd:g} deg: the roll per unit of wave slope |RAO|/(omega^2/g) reaches {peak:.3g} "
                f"at {w:.4g} rad/s, beyond any hull's (at most {MAX_ROLL_PER_SLOPE:g}: a resonance with "
                f"{0.5 / MAX_ROLL_PER_SLOPE:.0%} of critical damping; a potential-flow RAO needs the hull's "
                f"viscous roll damping added); {_unit_hint(frequency_column, amplitude_column, 'large')}"))
        if not peak > _MIN_RESONANT * largest or i in (0, len(ratio) - 1):
            continue  # no roll to speak of, or no peak inside the table
        period = 2.0 * math.pi / w
        if not lo <= period <= hi:
            x = None if raw is None else float(np.asarray(raw)[i])
            other = "" if x is None else "; read as " + ", as ".join(
                f"{col} it would be at {2 * math.pi / _to_omega(col, np.array([x]))[0]:.3g} s"
                for col in FREQUENCY_COLUMNS if col != frequency_column)
            raise RaoTableError(table.name, table.source, (
                f"heading {hd:g} deg: its roll resonance (the peak of the roll per unit of wave slope, "
                f"{peak:.3g}) is at a period of {period:.3g} s with the frequencies read as "
                f"{frequency_column}: a hull's roll resonance lies between {lo:g} and {hi:g} s{other}"))


def resolve_table_path(value: str, folder: str | os.PathLike | None, name: str = "rao_file") -> Path:
    """The file a table parameter names: a relative path inside ``folder`` (the FMU's resources
    folder, or a scenario's ``resources/``). Absolute paths, ``..``, and names leading outside
    ``folder`` through a symbolic link are refused."""
    valid = "a relative path inside the FMU's resources folder, e.g. 'roll_rao.csv'"
    if not isinstance(value, str) or not value.strip():
        raise RaoTableError(name, value, f"no table named; valid is {valid}")
    pure = PurePosixPath(value.replace("\\", "/"))
    if pure.is_absolute() or (len(value) > 1 and value[1] == ":") or ".." in pure.parts:
        raise RaoTableError(name, value, f"leads outside the resources folder; valid is {valid}")
    if folder is None:
        raise RaoTableError(name, value, "roll_model = 2 reads the table from a resources folder, and "
                            "none was given (the FMU's instantiation named none)")
    try:  # a name the OS refuses (too long, a NUL) is the user's error, never an FMU's fatal one
        root = Path(folder).resolve()
        path = (root / Path(*pure.parts)).resolve()
        inside = root == path or root in path.parents
        found = inside and path.is_file()
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        shown = value if len(value) <= 80 else f"{value[:60]}... ({len(value)} characters)"
        raise RaoTableError(name, shown, f"cannot be looked up in the resources folder ({reason}); valid is "
                            f"{valid}") from None
    if not inside:
        raise RaoTableError(name, value, f"leads outside the resources folder (through a link); "
                            f"valid is {valid}")
    if not found:
        raise RaoTableError(name, value, f"no such file in the resources folder {root}; valid is {valid}")
    return path


_LOADED: dict[tuple, RaoTable] = {}  # (path, size, mtime_ns) -> table: an FMU state restore re-reads


def load_rao(value: str, folder: str | os.PathLike | None, name: str = "rao_file") -> RaoTable:
    """:func:`read_rao_csv` of the file ``value`` names inside ``folder``, read once while unchanged."""
    path = resolve_table_path(value, folder, name)
    try:
        st = path.stat()
    except OSError as exc:  # gone since it was found
        raise RaoTableError(name, value, f"cannot be read ({exc.strerror or exc})") from None
    key = (str(path), st.st_size, st.st_mtime_ns, name, value)
    table = _LOADED.get(key)
    if table is None:
        table = read_rao_csv(path, name, value)
        if len(_LOADED) > 32:
            _LOADED.clear()
        _LOADED[key] = table
    return table


def energy_band(spectrum_fn, omega_p: float, outside: float = ENERGY_OUTSIDE) -> tuple[float, float]:
    """(w_lo, w_hi): below w_lo and above w_hi the spectrum ``spectrum_fn(omega)`` holds ``outside / 2``
    of its energy each (trapezoidal cumulative integral on 0.05 wp .. 40 wp, 40001 points)."""
    w = np.linspace(0.05 * omega_p, 40.0 * omega_p, 40001)
    s = spectrum_fn(w)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(w))])
    total = cum[-1]
    lo = float(np.interp(0.5 * outside * total, cum, w))
    hi = float(np.interp((1.0 - 0.5 * outside) * total, cum, w))
    return lo, hi


class RaoBandError(RaoTableError):
    """A table that does not cover the sea's band; ``omega_min`` / ``omega_max``: the sea's limits
    that would fit the table (None where that side is covered), ``dropped``: the share of the sea's
    energy they leave out."""

    def __init__(self, name: str, value: Any, why: str, omega_min: float | None = None,
                 omega_max: float | None = None, dropped: float = 0.0):
        super().__init__(name, value, why)
        self.omega_min, self.omega_max, self.dropped = omega_min, omega_max, dropped


def _energy_share(spectrum_fn, lo: float, hi: float, omega_p: float) -> float:
    """The share of the spectrum's energy (on 0.05 wp .. 40 wp, as :func:`energy_band`) outside [lo, hi]."""
    w = np.linspace(0.05 * omega_p, 40.0 * omega_p, 40001)
    s = spectrum_fn(w)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(w))])
    total = cum[-1]
    kept = float(np.interp(min(hi, w[-1]), w, cum) - np.interp(max(lo, w[0]), w, cum))
    return max(0.0, 1.0 - kept / total) if total > 0 else 0.0


def check_band(table: RaoTable, spectrum_fn, omega_p: float, omega_min: float,
               omega_max: float) -> tuple[float, float]:
    """Refuse a table that does not cover the sea's band (see :data:`ENERGY_OUTSIDE`, :data:`MAX_GAP`);
    return the band checked. A table too narrow is refused with the omega_min / omega_max that would
    fit it (:class:`RaoBandError`) and the share of the sea's energy those would leave out."""
    lo, hi = energy_band(spectrum_fn, omega_p)
    lo, hi = max(lo, omega_min), min(hi, omega_max)
    what = (f"the band {lo:.4g} to {hi:.4g} rad/s where the sea holds all but {ENERGY_OUTSIDE:g} "
            f"of its energy (inside omega_min..omega_max)")
    if lo >= hi:
        return lo, hi  # the components lie outside the sea's band: nothing to cover
    w = table.omega
    if w[0] > lo or w[-1] < hi:
        # the sea's limits that fit: rounded inwards, so that they lie inside the table
        fit_min = math.ceil(w[0] * 1e4) / 1e4 if w[0] > lo else None
        fit_max = math.floor(w[-1] * 1e4) / 1e4 if w[-1] < hi else None
        dropped = _energy_share(spectrum_fn, max(omega_min, fit_min or 0.0),
                                min(omega_max, fit_max or math.inf), omega_p)
        fits = " and ".join(f"{n} = {v:g} rad/s" for n, v in (("omega_min", fit_min), ("omega_max", fit_max))
                            if v is not None)
        raise RaoBandError(table.name, table.source, (
            f"its frequencies {w[0]:.4g} to {w[-1]:.4g} rad/s do not cover {what}; {fits} would fit the "
            f"table, leaving out {dropped:.2%} of the sea's energy (or extend the table)"),
            fit_min, fit_max, dropped)
    inside = (w[1:] > lo) & (w[:-1] < hi)
    gaps = np.diff(w)
    limit = MAX_GAP * omega_p
    if np.any(inside & (gaps > limit)):
        i = int(np.argmax(np.where(inside, gaps, -1.0)))
        raise RaoTableError(table.name, table.source, f"it has no frequency between {w[i]:.4g} and "
                            f"{w[i + 1]:.4g} rad/s, a gap of {gaps[i]:.3g} rad/s inside {what}; valid "
                            f"is at most {MAX_GAP:g} wp = {limit:.3g} rad/s between frequencies there")
    return lo, hi
