"""What a sweep keeps in its ``--out`` folder and reads back: ``sweep.csv`` (a row per finished case,
rewritten atomically after each), ``sweep.json`` (the sweep's definition, from the start), the lock
that keeps two sweeps out of one folder, and the resume of an earlier run's rows (docs/sweeps.md)."""
from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from pathlib import Path

from ..errors import RockisoError
from ..files import LOCK_SUFFIX, TEMP_SUFFIX, check_writable_folder, clean_stale_beside, glob_escape
from ..scenario.values import parse_double, value_as_number
from .cases import SweepAxis

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows: no lock there
    fcntl = None

__all__ = ["SWEEP_FILES", "FIGURES_COLUMN", "CHECK_COLUMN", "MAX_ERROR_CHARS", "sweep_bytes", "check_out",
           "resume_rows", "lock_out", "fingerprint", "axis_text", "csv_line", "figure_count", "row_check",
           "error_cell"]


def axis_text(value: str) -> str:
    """An axis value as sweep.csv holds it: a number as repr(float) (an Integer's 2 as 2.0, as
    before), anything else (true, false) as given."""
    try:
        return repr(parse_double(value))
    except ValueError:
        return str(value).strip()


def same_value(a: str | None, b: str) -> bool:
    """Whether two texts of an axis value are the same value (150 and 150.0, true and TRUE)."""
    if a is None:
        return False
    x, y = value_as_number(a), value_as_number(b)
    if math.isnan(x) or math.isnan(y):
        return a.strip() == b.strip()
    return x == y


def finite(text: str | None) -> float | None:
    """A figure of sweep.csv as a finite float (an xs:double, as every number rockiso reads), None
    when it is missing, not a number or not finite."""
    try:
        return parse_double(text)
    except (TypeError, ValueError):
        return None



#: sweep.csv's column (before ``error``) that says how many figures each row holds.
FIGURES_COLUMN = "figures"


#: sweep.csv's column (after FIGURES_COLUMN, before ``error``) that holds each row's check: a digest
#: of the row's other cells and the sweep's fingerprint, so that a row edited or damaged since it was
#: written (or copied from another sweep's file) is run again, not trusted.
CHECK_COLUMN = "check"
#: the longest error text a row keeps (a case's message is one line; the csv module reads no field
#: over 128 KiB, so a longer one would make the sweep's own file unreadable)
MAX_ERROR_CHARS = 2000


def figure_count(row: dict, axes) -> int:
    return sum(1 for k in row if k not in ("case", "error", FIGURES_COLUMN, CHECK_COLUMN) and k not in axes)


def row_check(fingerprint: str, cells) -> str:
    """The check of one row of sweep.csv: the first 32 hex digits of the SHA-256 of the sweep's
    fingerprint and the row's other cells (as written, in column order)."""
    h = hashlib.sha256(fingerprint.encode())
    for cell in cells:
        h.update(b"\0" + str(cell).encode())
    return h.hexdigest()[:32]


def error_cell(text: str) -> str:
    """A row's error as sweep.csv keeps it: one line of at most MAX_ERROR_CHARS characters."""
    text = " ".join(str(text).split("\n"))
    return text if len(text) <= MAX_ERROR_CHARS else text[:MAX_ERROR_CHARS - 20] + f"... ({len(text)} chars)"


def csv_line(fields) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(fields)
    return buf.getvalue()



SWEEP_FILES = ("sweep.csv", "sweep.json", "sweep.png", ".sweep.lock")


#: The room a sweep's files take: the plots and reports (sweep.png 35 kB measured; assess's and
#: design's own files are of the same kind) and, per case and per Real output of the scenario, its
#: figures in sweep.csv and sweep.json (measured: 3.9 kB a case for paper-T3-A3's 11 outputs, 360
#: bytes an output; twice that here).
SWEEP_FIXED_BYTES = 2 << 20
SWEEP_BYTES_PER_CASE_OUTPUT = 800


def sweep_bytes(n_cases: int, base) -> int:
    """The bytes a sweep of ``n_cases`` over the bound scenario ``base`` writes, at most."""
    outputs = sum(1 for c in base.components for v in c.outputs() if v.type == "Real")
    return SWEEP_FIXED_BYTES + n_cases * SWEEP_BYTES_PER_CASE_OUTPUT * max(outputs, 1)


def check_out(out: Path, own_files: tuple[str, ...] = ()) -> None:
    """``out`` must be new, empty, or a folder of an earlier run of a sweep (its sweep.json a sweep's
    and nothing in it but the files of a sweep and ``own_files``, those of the command that runs the
    sweep: assess, design), and writable with room: a sweep overwrites its sweep.json and sweep.png,
    which must not be someone else's."""
    if out.exists() and not out.is_dir():
        raise RockisoError(f"--out {out}: exists and is not a folder")
    for name in ("sweep.csv", "sweep.json", "sweep.png"):
        if (out / name).is_dir():
            raise RockisoError(f"--out {out}: {out / name} is a folder")
    if out.is_dir():
        own = set(SWEEP_FILES) | set(own_files)
        entries = [p.name for p in out.iterdir()]
        others = sorted(n for n in entries if n not in own and not _temporary_of(n, own))
        mine = [n for n in entries if n in own and n != ".sweep.lock"]
        why = ""
        if others:
            why = f"it holds other files than a sweep's ({', '.join(others[:5])}{', ...' if len(others) > 5 else ''})"
        elif mine and not _is_sweep_json(out / "sweep.json"):
            why = "its sweep.json is not a sweep's" if (out / "sweep.json").exists() else \
                f"it holds {', '.join(sorted(mine)[:3])} but no sweep.json of a sweep"
        if why:
            raise RockisoError(f"--out {out}: not a sweep's folder: {why}; a sweep writes into a new folder or "
                               f"one of its own earlier runs: choose another --out")
    check_writable_folder(out, f"--out {out}")


def _temporary_of(name: str, own: set[str]) -> bool:
    """``.<own name>.<random>.part`` or ``.lock``: a temporary item of an atomic write of one of ours."""
    if not (name.startswith(".") and name.endswith((TEMP_SUFFIX, LOCK_SUFFIX))):
        return False
    return any(name.startswith(f".{o}.") for o in own)


def _is_sweep_json(path: Path) -> bool:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and isinstance(data.get("definition"), dict) and "fingerprint" in data["definition"]


def _differences(old: dict, new: dict) -> list[str]:
    why = []
    if old.get("axes") != new["axes"]:
        fmt = lambda axes: "; ".join(f"{k}={','.join(v)}" for k, v in (axes or {}).items())  # noqa: E731
        why.append(f"its axes are {fmt(old.get('axes'))}, this sweep's {fmt(new['axes'])}")
    if old.get("mode") != new["mode"]:
        why.append(f"it is a {old.get('mode')} sweep, this one {new['mode']}")
    if old.get("case_function") != new.get("case_function"):
        why.append(f"its cases computed {old.get('case_function') or 'run summaries'}, this sweep's "
                   f"{new.get('case_function') or 'run summaries'}")
    if old.get("fingerprint") != new["fingerprint"]:
        why.append("its scenario differs (content, parameters, --set, --stop-time, --step or the FMUs)")
    return why


def resume_rows(out: Path, definition: dict, cases: list[dict], axes: list[SweepAxis],
                untrusted: list | None = None) -> dict[int, dict]:
    """The finished rows of an earlier run of this sweep in ``out`` (index -> row), or {}. A row whose
    check (CHECK_COLUMN) does not match its cells is left out, to be run again, and its case appended
    to ``untrusted``; so is every row of a file without checks."""
    csv_path, json_path = out / "sweep.csv", out / "sweep.json"
    if not csv_path.is_file():
        return {}
    hint = "use --restart to replace it, or another --out"
    try:
        old = json.loads(json_path.read_text()).get("definition")
    except (OSError, ValueError, AttributeError):
        old = None
    if not isinstance(old, dict):
        raise RockisoError(f"--out {out}: it holds a sweep.csv without the sweep.json that says which sweep "
                           f"it is: {hint}")
    why = _differences(old, definition)
    if why:
        raise RockisoError(f"--out {out}: its sweep.csv is of another sweep ({'; '.join(why)}): {hint}")
    names = [a.name for a in axes]
    rows: dict[int, dict] = {}
    try:
        with csv_path.open(newline="") as f:
            reader = csv.DictReader(f)
            head = reader.fieldnames or []
            if head[:1 + len(names)] != ["case", *names] or head[-1:] != ["error"]:
                raise ValueError(f"its columns are {', '.join(head)}")
            checked = CHECK_COLUMN in head
            for rec in reader:
                if None in rec.values() or None in rec:  # a line cut short (or too long): run it again
                    continue
                if not checked or rec[CHECK_COLUMN] != row_check(definition["fingerprint"],
                                                                 [rec[c] for c in head if c != CHECK_COLUMN]):
                    if untrusted is not None:
                        untrusted.append(rec["case"])
                    continue  # edited or damaged since it was written: run again, never trusted
                i = int(rec["case"])
                if not 0 <= i < len(cases) or any(not same_value(rec[n], cases[i][n]) for n in names):
                    raise ValueError(f"case {rec['case']} does not match this sweep's case")
                row = {"case": i, **cases[i], "error": rec["error"] or ""}
                complete = True
                # the row's own figure count (files without it: every column is the row's)
                declared = rec.get(FIGURES_COLUMN)
                for k, v in rec.items():
                    if k in ("case", "error", FIGURES_COLUMN, CHECK_COLUMN, *names) or (declared is not None and v == ""):
                        continue  # an empty cell is a figure this case does not have, when the row says how many
                    number = finite(v)
                    if number is None:
                        complete = False  # empty, cut off, nan, inf or 1e999: run it again
                    else:
                        row[k] = number
                if declared is not None and declared != str(figure_count(row, names)):
                    complete = False  # a cell emptied (or a count edited): run it again
                if complete or row["error"]:
                    rows[i] = row
    except (OSError, ValueError, KeyError, TypeError, csv.Error) as exc:  # csv.Error: a field over 128 KiB
        where = f"line {reader.line_num}: " if isinstance(exc, csv.Error) else ""
        raise RockisoError(f"--out {out}: cannot resume from its sweep.csv ({where}{exc}): {hint}") from None
    return rows


def lock_out(out: Path, own_files: tuple[str, ...] = ()):
    """Hold ``out/.sweep.lock`` (an advisory lock the system drops when the process ends, however it
    ends) so that two sweeps never write into one folder at once; remove the temporary files a killed
    sweep (or the command around it: ``own_files``) left there, with their locks. The open lock file
    is returned: the lock lasts as long as it is open."""
    if fcntl is None:  # pragma: no cover - not on Windows
        return None
    try:
        out.mkdir(parents=True, exist_ok=True)
        f = open(out / ".sweep.lock", "a")
    except OSError as exc:
        raise RockisoError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise RockisoError(f"--out {out}: another sweep is writing there; wait for it, or choose another "
                           f"--out") from None
    for name in ("sweep.csv", "sweep.json", "sweep.png", *own_files):
        clean_stale_beside(out / name)  # .<name>.*.part and its .lock, unless a live process holds it
        # one without a lock (an older rockiso's, or killed before it took one): whoever writes here
        # holds a lock on it, so it is a leftover, however recent
        for stale in out.glob(f".{glob_escape(name)}.*{TEMP_SUFFIX}"):
            if not Path(str(stale)[:-len(TEMP_SUFFIX)] + LOCK_SUFFIX).exists() and stale.is_file():
                stale.unlink(missing_ok=True)
    return f


def fingerprint(members: list[tuple[str, bytes]]) -> str:
    h = hashlib.sha256()
    for name, data in members:
        h.update(name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


