"""A ship's roll response amplitude operator (RAO) from a table: reading, checking, interpolating.

The table is data a naval architect has (a panel code such as WAMIT, Capytaine, ShipX or AQWA, or
model tests): per wave frequency and heading, the roll amplitude per metre of wave amplitude and its
phase. The file format (CSV, UTF-8, ``#`` comment lines allowed anywhere)::

    omega_rad_s,heading_deg,roll_amplitude_rad_per_m,roll_phase_deg
    0.10,90,0.0101,-0.3
    0.12,90,0.0146,-0.4
    ...

one row per (heading, frequency), in blocks of one heading each, headings strictly ascending from
block to block and frequencies strictly ascending inside a block, every block on the same
frequencies (a full grid). The phase is that of roll relative to the wave elevation at the ship's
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
columns above, a field that is not a number, a non-finite value, a negative amplitude, frequencies
or headings not strictly ascending, an incomplete grid, a file larger than :data:`MAX_TABLE_BYTES`.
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

__all__ = ["COLUMNS", "MAX_TABLE_BYTES", "ENERGY_OUTSIDE", "MAX_GAP", "RaoTable", "RaoTableError",
           "read_rao_csv", "format_rao_csv", "resolve_table_path", "load_rao", "energy_band",
           "check_band"]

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


def read_rao_csv(path: str | os.PathLike, name: str = "rao_file", shown: str | None = None) -> RaoTable:
    """Read and check a roll RAO table (the module docstring's format). ``name`` and ``shown`` (the
    value the user gave, default the path) go into the error messages."""
    path = Path(path)
    shown = str(path) if shown is None else shown
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise RaoTableError(name, shown, f"cannot be read ({exc.strerror or exc}); valid is a roll RAO "
                            f"table file (CSV with columns {','.join(COLUMNS)})") from None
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

    header_seen = False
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
        if not header_seen:
            if tuple(fields) != COLUMNS:
                raise bad(line_no, f"the header is {','.join(fields)!r}; valid is {','.join(COLUMNS)!r}")
            header_seen = True
            continue
        if len(fields) != len(COLUMNS):
            raise bad(line_no, f"{len(fields)} fields; valid is {len(COLUMNS)} ({','.join(COLUMNS)})")
        values = []
        for col, f in zip(COLUMNS, fields):
            try:
                v = float(f)
            except ValueError:
                raise bad(line_no, f"{col} = {f!r} is not a number") from None
            if not math.isfinite(v):
                raise bad(line_no, f"{col} = {f} is not finite; valid is a finite number")
            values.append(v)
        w, hd, amp, ph = values
        if w <= 0.0:
            raise bad(line_no, f"omega_rad_s = {w:g}; valid is omega_rad_s > 0")
        if amp < 0.0:
            raise bad(line_no, f"roll_amplitude_rad_per_m = {amp:g}; valid is an amplitude >= 0")
        rows.append((line_no, w, hd, amp, ph))
    if not header_seen:
        raise RaoTableError(name, shown, f"has no header line; valid is a CSV file starting "
                            f"{','.join(COLUMNS)}")
    # blocks of one heading each, in file order
    blocks: list[list[tuple]] = []
    for row in rows:
        if blocks and blocks[-1][0][2] == row[2]:
            blocks[-1].append(row)
        else:
            blocks.append([row])
    if not blocks:
        raise RaoTableError(name, shown, "has no rows; valid is at least 2 frequencies per heading")
    for b, prev in zip(blocks[1:], blocks):
        if not b[0][2] > prev[0][2]:
            raise bad(b[0][0], f"heading_deg = {b[0][2]:g} after {prev[0][2]:g}: the headings are "
                      f"not strictly ascending from block to block (valid: one block of rows per "
                      f"heading, headings ascending)")
    for b in blocks:
        for row, prev in zip(b[1:], b):
            if not row[1] > prev[1]:
                raise bad(row[0], f"omega_rad_s = {row[1]:g} after {prev[1]:g} (heading {row[2]:g} "
                          f"deg): the frequencies are not strictly ascending")
        if len(b) < 2:
            raise bad(b[0][0], f"heading {b[0][2]:g} deg has 1 frequency; valid is at least 2")
    omega = np.array([r[1] for r in blocks[0]])
    for b in blocks[1:]:
        w = np.array([r[1] for r in b])
        if len(w) != len(omega) or not np.array_equal(w, omega):
            raise bad(b[0][0], f"heading {b[0][2]:g} deg has other frequencies than heading "
                      f"{blocks[0][0][2]:g} deg; valid is a full grid (every heading on the same "
                      f"frequencies)")
    amplitude = np.array([[r[3] for r in b] for b in blocks])
    phase = np.unwrap(np.radians(np.array([[r[4] for r in b] for b in blocks])), axis=1)
    heading = np.array([b[0][2] for b in blocks])
    return RaoTable(omega, heading, amplitude, phase, shown, name)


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


def check_band(table: RaoTable, spectrum_fn, omega_p: float, omega_min: float,
               omega_max: float) -> tuple[float, float]:
    """Refuse a table that does not cover the sea's band (see :data:`ENERGY_OUTSIDE`, :data:`MAX_GAP`);
    return the band checked."""
    lo, hi = energy_band(spectrum_fn, omega_p)
    lo, hi = max(lo, omega_min), min(hi, omega_max)
    what = (f"the band {lo:.4g} to {hi:.4g} rad/s where the sea holds all but {ENERGY_OUTSIDE:g} "
            f"of its energy (inside omega_min..omega_max)")
    if lo >= hi:
        return lo, hi  # the components lie outside the sea's band: nothing to cover
    w = table.omega
    if w[0] > lo or w[-1] < hi:
        raise RaoTableError(table.name, table.source, f"its frequencies {w[0]:.4g} to {w[-1]:.4g} rad/s "
                            f"do not cover {what}")
    inside = (w[1:] > lo) & (w[:-1] < hi)
    gaps = np.diff(w)
    limit = MAX_GAP * omega_p
    if np.any(inside & (gaps > limit)):
        i = int(np.argmax(np.where(inside, gaps, -1.0)))
        raise RaoTableError(table.name, table.source, f"it has no frequency between {w[i]:.4g} and "
                            f"{w[i + 1]:.4g} rad/s, a gap of {gaps[i]:.3g} rad/s inside {what}; valid "
                            f"is at most {MAX_GAP:g} wp = {limit:.3g} rad/s between frequencies there")
    return lo, hi
