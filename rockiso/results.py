"""Results of a scenario run: its rows (in memory, or streamed into results.csv), a summary and a
plot, computed in one pass over the rows (:class:`RunFigures`) in memory that does not grow with the
run's length.

Two kinds of results, one interface (``columns``, ``summary()``, ``plot()``, ``plot_png()``,
``results["isolator.phi"]``, ``time``, ``units``, ...):

- :class:`Results`: every row in memory, a structured numpy array in fmpy's conventions (what
  ``rockiso.run_scenario`` returns; sweeps and tests use it);
- :class:`ResultsFile`: a run streamed into a folder's results.csv as it ran (``rockiso run``,
  :func:`rockiso.run.run_to_folder`); the rows are read back from the file only when asked for.

Summary conventions: ``rms`` and ``peak`` (max |x|) are over the whole run; the steady state is the
second half of the run, ``steady_amplitude`` = (max - min)/2 there and ``steady_rms`` the rms about
zero there. For the platform angles (``*.phi``, ``*.phi_measured``) the reduction against the base
angle (the output feeding the isolator's ``theta``) is ``reduction = 1 - A_phi / A_theta`` with the
steady amplitudes, and ``rms_reduction = 1 - rms_phi / rms_theta`` with the steady rms (the fitting
figure for an irregular sea). The rms is accumulated scaled by the running max |x| (as LAPACK's
dnrm2 does), so that it cannot overflow for finite values.

The plot shows every row up to :data:`MAX_PLOT_POINTS` rows, else the min/max envelope of the rows
in :data:`MAX_PLOT_POINTS`/2 equal bins (what a line through every row would cover); the spectrum is
the Hann-windowed FFT of the whole steady state up to :data:`SPECTRUM_SEGMENT` samples, else Welch's
average over consecutive segments of that many (its frequency resolution is then 1/(segment dt)).

Every file is written atomically; :func:`write_outputs` writes the three files into a staging folder
beside the target and swaps it in whole (rockiso.files.swap_in).
"""
from __future__ import annotations

import csv
import io
import os
import shutil
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Protocol

import numpy as np
from fmpy.util import read_csv
from scipy.fft import next_fast_len, rfft

from .engines.common import CHUNK_ROWS, RowSink
from .engines.coupling import CouplingSpec, CouplingMonitor
from .files import atomic_write_bytes, atomic_write_files, json_bytes, release_temp, staging_folder, swap_in
from .quantities import display, is_angle, is_platform_angle
from .errors import RockisoError
from .models.ensemble_stats import drift_fraction
from .plots import png, run_figure

__all__ = ["Results", "ResultsFile", "RunInfo", "RunFigures", "CsvSink", "CommandResult", "FiguresSink", "PlotData", "write_outputs",
           "check_result_folder", "fill_staging", "RESULT_FILES",
           "format_summary", "coupling_warning", "adaptive_warning", "plot_columns", "csv_header", "csv_rows", "MAX_PLOT_POINTS",
           "SPECTRUM_SEGMENT"]

#: Rows drawn one by one at most; longer runs are drawn as their min/max envelope.
MAX_PLOT_POINTS = 20_000
#: Steady-state samples in one FFT at most (655 s at 10 ms); longer steady states are Welch-averaged.
SPECTRUM_SEGMENT = 2 ** 16
RESULT_FILES = ("results.csv", "summary.json", "plot.png")


def plot_columns(columns: list[str], reference: str | None) -> list[str]:
    """What the plot shows: the base angle (the reference), then the platform angles."""
    cols = [reference] if reference in columns else []
    cols += [c for c in columns[1:] if is_platform_angle(c) and c not in cols]
    return cols or list(columns[1:4])


# ------------------------------------------------------------------------------------------ CSV

def csv_header(columns: list[str]) -> bytes:
    """fmpy's CSV header: quoted names, ``time`` first, written by the csv module (a quote in a
    component's name doubled, as RFC 4180 says, so that every reader finds the same columns)."""
    buf = io.StringIO()
    csv.writer(buf, quoting=csv.QUOTE_ALL, lineterminator="\n").writerow(columns)
    return buf.getvalue().encode()


def csv_rows(rows: np.ndarray) -> bytes:
    """Rows as CSV lines whose values round-trip exactly (%.17g)."""
    k, n = rows.shape
    if not k:
        return b""
    line = ",".join(["%.17g"] * n) + "\n"
    return ((line * k) % tuple(rows.ravel().tolist())).encode()


# ---------------------------------------------------------------------------------- the figures

class ScaledSumSquares:
    """Per column, the sum of squares as (scale, sum of (x/scale)^2), scale the running max |x| (as
    LAPACK's dnrm2 does): the rms of finite values cannot overflow."""

    def __init__(self, n_columns: int):
        self.scale = np.zeros(n_columns)
        self.sum = np.zeros(n_columns)

    def add(self, x: np.ndarray) -> None:
        if not len(x):
            return
        new = np.maximum(self.scale, np.max(np.abs(x), axis=0))
        safe = np.where(new > 0, new, 1.0)
        ratio = np.where(new > 0, self.scale / safe, 0.0)
        self.sum = self.sum * ratio * ratio + np.sum((x / safe) ** 2, axis=0)
        self.scale = new

    def rms(self, j: int, count: int) -> float:
        return float(self.scale[j] * np.sqrt(self.sum[j] / count)) if count else float("nan")


class WholeRun:
    """rms and peak (max |x|) of every output over the whole run."""

    def __init__(self, n_columns: int):
        self.count = 0
        self.sumsq = ScaledSumSquares(n_columns)
        self.peak = np.zeros(n_columns)

    def add(self, x: np.ndarray) -> None:
        self.sumsq.add(x)
        self.peak = np.maximum(self.peak, np.max(np.abs(x), axis=0))
        self.count += len(x)


class SteadyState:
    """min, max and rms of every output over the steady state (t >= ``t_from``), and its first and
    last time."""

    def __init__(self, n_columns: int, t_from: float):
        self.t_from = t_from
        self.count = 0
        self.min, self.max = np.full(n_columns, np.inf), np.full(n_columns, -np.inf)
        self.sumsq = ScaledSumSquares(n_columns)
        self.first_time: float | None = None
        self.last_time: float | None = None

    def mask(self, t: np.ndarray) -> np.ndarray:
        return t >= self.t_from

    def add(self, t: np.ndarray, x: np.ndarray) -> None:
        if not len(x):
            return
        if self.first_time is None:
            self.first_time = float(t[0])
        self.last_time = float(t[-1])
        self.count += len(x)
        self.min = np.minimum(self.min, x.min(axis=0))
        self.max = np.maximum(self.max, x.max(axis=0))
        self.sumsq.add(x)

    def amplitude(self, j: int) -> float:
        return float(0.5 * (self.max[j] - self.min[j])) if self.count else float("nan")


class PlotRows:
    """Every row of the plotted columns (a run of at most MAX_PLOT_POINTS rows)."""

    envelope = False

    def __init__(self, n_rows: int, n_plotted: int):
        self.rows = np.empty((n_rows, 1 + n_plotted))

    def add(self, first: int, t: np.ndarray, y: np.ndarray) -> None:
        k = len(t)
        self.rows[first:first + k, 0] = t
        self.rows[first:first + k, 1:] = y

    def data(self, count: int) -> tuple[np.ndarray, list[np.ndarray]]:
        return self.rows[:count, 0].copy(), [self.rows[:count, 1 + i].copy()
                                             for i in range(self.rows.shape[1] - 1)]


class PlotEnvelope:
    """The min/max of the plotted columns in ``bins`` equal bins of rows, and each bin's first and
    last time: what a line through every row would cover."""

    envelope = True

    def __init__(self, n_rows: int, n_plotted: int, bins: int):
        self.n_rows, self.bins = n_rows, max(1, bins)
        self.min = np.full((self.bins, n_plotted), np.inf)
        self.max = np.full((self.bins, n_plotted), -np.inf)
        self.t_first = np.full(self.bins, np.inf)
        self.t_last = np.full(self.bins, -np.inf)

    def add(self, first: int, t: np.ndarray, y: np.ndarray) -> None:
        k = len(t)
        b = (np.arange(first, first + k) * self.bins) // self.n_rows
        starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        ub = b[starts]
        self.min[ub] = np.minimum(self.min[ub], np.minimum.reduceat(y, starts, axis=0))
        self.max[ub] = np.maximum(self.max[ub], np.maximum.reduceat(y, starts, axis=0))
        self.t_first[ub] = np.minimum(self.t_first[ub], t[starts])
        ends = np.r_[starts[1:], k] - 1
        self.t_last[ub] = np.maximum(self.t_last[ub], t[ends])

    def data(self, count: int) -> tuple[np.ndarray, list[np.ndarray]]:
        used = self.t_first <= self.t_last
        t = np.column_stack([self.t_first[used], self.t_last[used]]).ravel()
        return t, [np.column_stack([self.min[used, i], self.max[used, i]]).ravel()
                   for i in range(self.min.shape[1])]


class Spectrum:
    """The steady state's amplitude spectrum: one Hann-windowed FFT of up to ``segment`` samples,
    else Welch's average power over consecutive full segments."""

    def __init__(self, segment: int, n_rows: int, n_plotted: int):
        self.segment = int(segment)
        self.buffer = np.empty((min(self.segment, max(n_rows, 1)), n_plotted))
        self.filled = 0          # samples in the buffer
        self.segments = 0        # full segments folded into power
        self.power: np.ndarray | None = None

    def add(self, y: np.ndarray) -> None:
        i = 0
        while i < len(y):
            if self.filled == self.segment:  # a full segment and more to come: Welch
                self._fold()
            take = min(len(y) - i, self.segment - self.filled)
            self.buffer[self.filled:self.filled + take] = y[i:i + take]
            self.filled += take
            i += take

    @staticmethod
    def amplitudes(x: np.ndarray) -> np.ndarray:
        """2 |FFT((x - mean) w)| / sum(w) per column, Hann window w."""
        w = np.hanning(len(x))
        return 2.0 * np.abs(np.fft.rfft((x - x.mean(axis=0)) * w[:, None], axis=0)) / w.sum()

    def _fold(self) -> None:
        amp = self.amplitudes(self.buffer[:self.filled])
        self.power = amp * amp if self.power is None else self.power + amp * amp
        self.segments += 1
        self.filled = 0

    def column(self, i: int) -> tuple[np.ndarray, int]:
        """(amplitudes of column ``i`` alone, samples per FFT): what :meth:`result` gives for that
        column, with the temporaries of one column only (the summary's drift fraction needs two or
        three columns of a run that may be hours long)."""
        if self.segments:
            return np.sqrt(self.power[:, i] / self.segments), self.segment

        x = self.buffer[:self.filled, i] - self.buffer[:self.filled, i].mean()  # the one copy
        w = np.hanning(len(x))
        x *= w
        # zero-padded to a length of small prime factors: an FFT of a length such as 54,001 goes
        # through Bluestein's algorithm, whose work arrays grew a 3-hour run's peak memory by 9 MB
        n = next_fast_len(len(x), real=True)
        amp = np.abs(rfft(x, n))
        amp *= 2.0 / w.sum()
        return amp, n

    def result(self) -> tuple[np.ndarray, int, int]:
        """(amplitudes (bins, columns), samples per FFT, segments averaged)."""
        if self.segments:
            return np.sqrt(self.power / self.segments), self.segment, self.segments
        return self.amplitudes(self.buffer[:self.filled]), self.filled, 1


@dataclass
class PlotData:
    """What the run's figure draws (values in the outputs' own units)."""

    columns: list[str]
    t: np.ndarray
    series: dict[str, np.ndarray]
    envelope: bool                     # t/series are min/max pairs per bin, not every row
    f: np.ndarray | None               # spectrum frequencies, Hz (0 excluded); None: too short
    spectra: dict[str, np.ndarray]
    n_steady: int                      # steady-state samples
    segments: int                      # 1: one FFT of the whole steady state; more: Welch


class RunFigures:
    """The summary statistics and the plot data of a run, accumulated from its rows chunk by chunk
    by named accumulators: :class:`WholeRun` (rms, peak), :class:`SteadyState`, the plotted rows
    (:class:`PlotRows`, or :class:`PlotEnvelope` beyond ``max_points`` rows), the steady state's
    :class:`Spectrum`, and the coupling-error estimates (:class:`~rockiso.engines.coupling.CouplingMonitor`)
    when ``coupling`` specs are given.

    ``columns`` (time first), ``n_rows``, the first and last row's times (the steady state is
    t >= t_first + (t_last - t_first)/2) and the plotted columns are known before the first row."""

    def __init__(self, columns: list[str], n_rows: int, t_first: float, t_last: float,
                 plotted: list[str], max_points: int = MAX_PLOT_POINTS,
                 segment: int = SPECTRUM_SEGMENT, coupling: list[CouplingSpec] | None = None):
        self.columns, self.n_rows = list(columns), int(n_rows)
        self.t_first, self.t_last = float(t_first), float(t_last)
        n_outputs = len(columns) - 1
        self.whole = WholeRun(n_outputs)
        self.steady = SteadyState(n_outputs, self.t_first + 0.5 * (self.t_last - self.t_first))
        self.plotted = list(plotted)
        self._plotted_index = [self.columns.index(c) for c in self.plotted]
        self.plot = PlotEnvelope(self.n_rows, len(self.plotted), max_points // 2) \
            if self.n_rows > max_points else PlotRows(self.n_rows, len(self.plotted))
        self.spectrum = Spectrum(segment, self.n_rows, len(self.plotted))
        self.coupling = CouplingMonitor(coupling) if coupling is not None else None

    @property
    def n(self) -> int:
        """Rows accounted for so far."""
        return self.whole.count

    # ------------------------------------------------------------------------------------ add
    def add(self, rows: np.ndarray) -> None:
        """Account for the next rows (k, len(columns)), in time order."""
        if not len(rows):
            return
        t, x = rows[:, 0], rows[:, 1:]
        first = self.whole.count
        self.whole.add(x)
        ss = self.steady.mask(t)
        if ss.any():
            self.steady.add(t[ss], x[ss])
            self.spectrum.add(rows[ss][:, self._plotted_index])
        self.plot.add(first, t, rows[:, self._plotted_index])
        if self.coupling is not None:
            self.coupling.add(rows)

    # ----------------------------------------------------------------------------------- read
    def statistics(self) -> dict[str, dict[str, float]]:
        """Per output: rms, peak, steady_amplitude, steady_rms (see the module docstring)."""
        w, ss = self.whole, self.steady
        return {name: {"rms": w.sumsq.rms(j, w.count), "peak": float(w.peak[j]),
                       "steady_amplitude": ss.amplitude(j), "steady_rms": ss.sumsq.rms(j, ss.count)}
                for j, name in enumerate(self.columns[1:])}

    def steady_state_from(self) -> float:
        return self.steady.first_time if self.steady.first_time is not None else self.t_last

    def coupling_report(self) -> dict | None:
        return self.coupling.report() if self.coupling is not None else None

    def spectra_of(self, names) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
        """(frequencies, name -> steady-state amplitude spectrum) of the plotted columns ``names``,
        as :meth:`plot_data` gives them, computed one column at a time; (None, {}) when the steady
        state is too short for a spectrum."""
        n_ss = self.steady.count
        if n_ss < 8:
            return None, {}
        dt = (self.steady.last_time - self.steady.first_time) / (n_ss - 1)
        out, n = {}, None
        for name in names:
            if name in self.plotted:
                amp, n = self.spectrum.column(self.plotted.index(name))
                out[name] = amp[1:]
        return (np.fft.rfftfreq(n, dt)[1:] if n is not None else None), out

    def plot_data(self) -> PlotData:
        t, series = self.plot.data(self.n)
        series = dict(zip(self.plotted, series))
        n_ss = self.steady.count
        f, spectra, segments = None, {}, 0
        if n_ss >= 8:
            dt = (self.steady.last_time - self.steady.first_time) / (n_ss - 1)
            amp, n, segments = self.spectrum.result()
            f = np.fft.rfftfreq(n, dt)[1:]
            spectra = {c: amp[1:, i] for i, c in enumerate(self.plotted)}
        return PlotData(self.plotted, t, series, self.plot.envelope, f, spectra, n_ss, segments)


class FiguresSink(RowSink):
    """A :class:`~rockiso.engines.common.RowSink` that keeps only a run's :class:`RunFigures` (no
    rows, no file): what an ensemble needs from each run. ``figures`` after the run."""

    def __init__(self, t_first: float, t_last: float, reference: str | None = None,
                 coupling: list[CouplingSpec] | None = None):
        self.t_first, self.t_last, self.reference = t_first, t_last, reference
        self.coupling = coupling
        self.figures: RunFigures | None = None

    def begin(self, columns: list[str], n_rows: int) -> None:
        self.figures = RunFigures(columns, n_rows, self.t_first, self.t_last,
                                  plot_columns(columns, self.reference), coupling=self.coupling)

    def write(self, rows: np.ndarray) -> None:
        self.figures.add(rows)


# ------------------------------------------------------------------------------ the two results

@dataclass
class RunInfo:
    """What produced a run and how it ran, beside its rows: what both kinds of results carry (as
    their attributes: ``results.scenario``, ``results.units``, ...) and what a summary reports."""

    scenario: str = ""
    engine: str = ""
    algorithm: str = ""
    step_size: float = float("nan")
    units: dict[str, str] = field(default_factory=dict)
    reference: str | None = None          # the base angle column, e.g. "wave.theta"
    us_per_step: float | None = None
    coupling: dict | None = None   # the run's coupling-error estimates (CouplingMonitor.report)
    output_interval: float | None = None  # s between rows when coarser than the step
    adaptive: dict | None = None  # an error-controlled step: tolerance, steps, rejected, ...
    provenance: dict | None = None  # what produced the run (rockiso.provenance), set by rockiso.run

    def run_info(self) -> "RunInfo":
        """These fields alone, as a RunInfo of their own (``units`` copied)."""
        info = RunInfo(**{f.name: getattr(self, f.name) for f in fields(RunInfo)})
        info.units = dict(info.units)
        return info

    def _take(self, info: "RunInfo | None") -> None:
        """The fields of ``info`` (None: the defaults) as this result's own (``units`` copied)."""
        info = info if info is not None else RunInfo()
        for f in fields(RunInfo):
            setattr(self, f.name, getattr(info, f.name))
        self.units = dict(self.units or {})


class CommandResult(Protocol):
    """What the result of every command offers (``run``'s Results and ResultsFile, ``sweep``'s
    SweepResult, ``assess``'s Assessment, ``design``'s Design, ``frf``'s FrfResult, ``linear``'s
    LinearComparison, ``calibrate``'s Calibration, ``paper``'s PaperReproduction):

    - ``summary()``: a dict of plain values, what ``--json`` prints (strict JSON through
      :func:`rockiso.files.json_bytes`) and the result set's JSON file holds;
    - ``markdown()``: the report a person reads, what the command prints;
    - ``plot()``: its figure (a matplotlib Figure);
    - ``write(out)``: the whole result set written into the folder ``out`` (atomically), -> the paths.
    """

    def summary(self) -> dict: ...

    def markdown(self) -> str: ...

    def plot(self): ...

    def write(self, out) -> dict[str, Path]: ...


class _Figures:
    """summary(), markdown(), plot() and write() from :meth:`figures` (a RunFigures), shared by both
    kinds of results."""

    def figures(self) -> RunFigures:  # pragma: no cover - the interface
        raise NotImplementedError

    def plot_columns(self) -> list[str]:
        return plot_columns(self.columns, self.reference)

    def summary(self) -> dict:
        fig = self.figures()
        outputs = {}
        for name, stats in fig.statistics().items():
            outputs[name] = {"unit": self.units.get(name, ""), **stats}
        ref = self.reference if self.reference in outputs else None
        if ref:
            a_ref, r_ref = outputs[ref]["steady_amplitude"], outputs[ref]["steady_rms"]
            for name, o in outputs.items():
                if is_platform_angle(name):
                    o["reduction"] = float(1.0 - o["steady_amplitude"] / a_ref) if a_ref > 0 else None
                    o["rms_reduction"] = float(1.0 - o["steady_rms"] / r_ref) if r_ref > 0 else None
            _drift_fractions(fig, ref, outputs)
        return {
            "scenario": self.scenario,
            "engine": self.engine,
            "algorithm": self.algorithm,
            "start_time": fig.t_first,
            "stop_time": fig.t_last,
            "step_size": self.step_size,
            "output_interval": self.output_interval,
            "adaptive_step": self.adaptive,
            "n_steps": fig.n_rows - 1 if not self.output_interval else
            round((fig.t_last - fig.t_first) / self.step_size),
            "us_per_step": self.us_per_step,
            "steady_state_from": fig.steady_state_from(),
            "reference": ref,
            "outputs": outputs,
            "coupling": self.coupling if self.coupling is not None else fig.coupling_report(),
            **({"provenance": self.provenance} if self.provenance is not None else {}),
        }

    def markdown(self) -> str:
        """The run's summary as ``rockiso run`` prints it: a table of every output's figures."""
        return format_summary(self.summary())

    def write(self, out) -> dict[str, Path]:
        """results.csv, summary.json and plot.png, written atomically together into ``out``."""
        return atomic_write_files(out, {"results.csv": self.csv_bytes(), "summary.json": self.summary_json(),
                                        "plot.png": self.plot_png()})

    def summary_json(self) -> bytes:
        """summary() as strict JSON (a non-finite figure would be null, never NaN or Infinity)."""
        return json_bytes(self.summary())

    def plot_data(self) -> PlotData:
        return self.figures().plot_data()

    def plot(self, ax=None):
        """A matplotlib Figure of the run (time series and spectra; into ``ax`` if given: time series)."""
        return run_figure(self, ax)

    def plot_png(self) -> bytes:
        return png(self.plot())


class Results(RunInfo, _Figures):
    """A run's trajectories in memory. ``array`` is structured: ``time`` then ``component.variable``
    (float64); ``info`` what produced it (its fields become the result's attributes)."""

    def __init__(self, array: np.ndarray, info: RunInfo | None = None):
        self._take(info)
        self.array = array

    def __repr__(self) -> str:
        return (f"Results({self.scenario!r}, engine={self.engine!r}, {len(self.array)} rows x "
                f"{len(self.columns)} columns)")

    @classmethod
    def from_columns(cls, columns: list[str], data: np.ndarray, **info) -> "Results":
        """Results of a plain 2-D ``data`` array whose columns are named ``columns``; ``info``: the
        :class:`RunInfo` fields (``scenario=``, ``units=``, ``reference=``, ...)."""
        dtype = np.dtype([(c, np.float64) for c in columns])
        arr = np.ascontiguousarray(data, dtype=np.float64).view(dtype).reshape(-1)
        return cls(arr, RunInfo(**info))

    @property
    def columns(self) -> list[str]:
        return list(self.array.dtype.names)

    @property
    def time(self) -> np.ndarray:
        return self.array["time"]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.array[name]

    def matrix(self) -> np.ndarray:
        return self.array.view(np.float64).reshape(len(self.array), -1)

    def steady_mask(self) -> np.ndarray:
        t = self.time
        return t >= t[0] + 0.5 * (t[-1] - t[0])

    def figures(self) -> RunFigures:
        m = self.matrix()
        fig = RunFigures(self.columns, len(m), m[0, 0], m[-1, 0], self.plot_columns())
        for i in range(0, len(m), CHUNK_ROWS):
            fig.add(m[i:i + CHUNK_ROWS])
        return fig

    # ----------------------------------------------------------------------------------- CSV
    def csv_bytes(self) -> bytes:
        """fmpy's CSV format: quoted header, ``time`` first, values round-trip exact (%.17g)."""
        return csv_header(self.columns) + csv_rows(self.matrix())

    def write_csv(self, path: str | os.PathLike) -> Path:
        return atomic_write_bytes(path, self.csv_bytes())

    def _write_csv_into(self, path: Path) -> None:
        m = self.matrix()
        with open(path, "wb") as f:
            f.write(csv_header(self.columns))
            for i in range(0, len(m), CHUNK_ROWS):
                f.write(csv_rows(m[i:i + CHUNK_ROWS]))


class ResultsFile(RunInfo, _Figures):
    """A run that was streamed into ``path`` (results.csv) as it ran: its summary and plot come from
    the figures accumulated on the way; ``array`` (and ``results[name]``, ``time``) read the file."""

    def __init__(self, path: str | os.PathLike, figures: RunFigures, info: RunInfo | None = None):
        self._take(info)
        self.path = Path(path)
        self._figures = figures
        self._array = None

    @property
    def columns(self) -> list[str]:
        return list(self._figures.columns)

    def figures(self) -> RunFigures:
        return self._figures

    @property
    def array(self) -> np.ndarray:
        if self._array is None:
            self._array = read_csv(str(self.path))
        return self._array

    @property
    def time(self) -> np.ndarray:
        return self.array["time"]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.array[name]

    def csv_bytes(self) -> bytes:
        return self.path.read_bytes()

    def in_memory(self) -> Results:
        return Results(self.array, self.run_info())


class CsvSink(RowSink):
    """A :class:`~rockiso.engines.common.RowSink` that writes the rows into a CSV file as they come
    and accumulates the run's :class:`RunFigures`: memory bounded whatever the run's length."""

    def __init__(self, path: str | os.PathLike, t_first: float, t_last: float, reference: str | None):
        self.path = Path(path)
        self.t_first, self.t_last, self.reference = t_first, t_last, reference
        self.figures: RunFigures | None = None
        self._file = None

    def begin(self, columns: list[str], n_rows: int) -> None:
        self.figures = RunFigures(columns, n_rows, self.t_first, self.t_last,
                                  plot_columns(columns, self.reference))
        self._file = open(self.path, "wb")
        self._file.write(csv_header(columns))

    def write(self, rows: np.ndarray) -> None:
        self._file.write(csv_rows(rows))
        self.figures.add(rows)

    def end(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())
        self.close()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


#: A platform angle with at least this share of its variance below the sea's band drifts slowly: its
#: figures are those of this run's length only (docs/physics.md, "The slow drift"; rockiso assess).
DRIFT_FLAG = 0.5
DRIFT_MESSAGE = "slow drift: a longer run will differ"


def _drift_fractions(fig: "RunFigures", ref: str, outputs: dict) -> None:
    """Each platform angle's ``drift_fraction``: the share of its steady-state variance below the
    band of the base angle ``ref`` (rockiso.models.ensemble_stats.drift_fraction, on the run's
    steady-state spectra); None when the run is too short for a spectrum."""
    angles = [n for n in outputs if is_platform_angle(n)]
    f, spectra = fig.spectra_of([ref, *angles]) if angles else (None, {})
    for name, o in outputs.items():
        if not is_platform_angle(name):
            continue
        o["drift_fraction"] = None
        if f is not None and ref in spectra and name in spectra:
            d = drift_fraction(f, spectra[ref] ** 2, spectra[name] ** 2)
            o["drift_fraction"] = d if np.isfinite(d) else None


def format_summary(summary: dict) -> str:
    """The summary as the few lines ``rockiso run`` prints (angles in degrees)."""
    s = summary
    speed = f", {s['us_per_step']:.0f} us/step" if s.get("us_per_step") else ""
    a = s.get("adaptive_step")
    if a:
        step = (f"h = auto ({a['steps']} steps of {a['smallest_step']:.4g} to {a['largest_step']:.4g} s, "
                f"tolerance {a['tolerance']:g}, {a['rejected']} intervals redone{speed}), rows every "
                f"{a['output_interval']:g} s")
    else:
        every = f", rows every {s['output_interval']:g} s" if s.get("output_interval") else ""
        step = f"h = {s['step_size']:g} s ({s['n_steps']} steps{speed}{every})"
    lines = [f"scenario {s['scenario']}: engine {s['engine']}, {s['algorithm']}, "
             f"t = {s['start_time']:g}..{s['stop_time']:g} s, {step}; steady state from "
             f"t = {s['steady_state_from']:g} s",
             f"{'output':22s} {'rms':>10s} {'':6s} {'peak':>10s} {'':6s} {'steady amp.':>10s} {'':6s} "
             f"{'reduction':>10s} {'rms red.':>9s}"]

    def fmt(v, unit):
        shown, shown_unit = display(v, unit)
        return f"{shown:10.4f} {shown_unit:6s}" if is_angle(unit) else f"{shown:10.4g} {shown_unit:6s}"

    for name, o in s["outputs"].items():
        red = "" if o.get("reduction") is None else f"{100 * o['reduction']:.1f} %"
        rred = "" if o.get("rms_reduction") is None else f"{100 * o['rms_reduction']:.1f} %"
        lines.append(f"{name:22s} {fmt(o['rms'], o['unit'])} {fmt(o['peak'], o['unit'])} "
                     f"{fmt(o['steady_amplitude'], o['unit'])} {red:>10s} {rred:>9s}".rstrip())
    if any(o.get("rms_reduction") is not None for o in s["outputs"].values()):
        lines.append(f"reductions: this one run's steady state, t = {s['steady_state_from']:g}..{s['stop_time']:g} s; "
                     f"a whole sea state (3 h, several seeds): rockiso assess")
    for warning in (coupling_warning(s), adaptive_warning(s)):
        if warning:
            lines.append(warning)
    for name, o in s["outputs"].items():
        d = o.get("drift_fraction")
        if d is not None and d >= DRIFT_FLAG:
            lines.append(f"{name}: {DRIFT_MESSAGE} ({100 * d:.0f} % of its variance is below the sea's band; "
                         f"rockiso assess runs a whole sea state)")
    return "\n".join(lines)


def adaptive_warning(summary: dict) -> str | None:
    """The line saying that ``--step auto`` did not meet its tolerance somewhere, or None."""
    a = summary.get("adaptive_step")
    if not a or a.get("tolerance_met", True):
        return None
    return (f"warning: --step auto did not meet --tolerance {a['tolerance']:g} in {a['intervals_over_tolerance']} "
            f"of {a['intervals']} intervals: their coupling-error estimate stayed up to "
            f"{a['largest_estimate_over_tolerance']:.3g} times the tolerance at the limit of "
            f"{a['max_steps_per_interval']} steps an interval")


def coupling_warning(summary: dict) -> str | None:
    """One line when a connection's coupling error is above the threshold: the worst connection,
    its error (relative to the signal's rms), its time, and the step suggested."""
    c = summary.get("coupling")
    if not c or c.get("suggested_step") is None:
        return None
    name, worst = max(((n, e) for n, e in c["connections"].items() if e["flagged"]),
                      key=lambda ne: ne[1]["relative"])
    unit = summary.get("outputs", {}).get(name.split(" -> ")[0], {}).get("unit", "")
    n_flagged = sum(e["flagged"] for e in c["connections"].values())
    more = f" (and {n_flagged - 1} more connection{'s' if n_flagged > 2 else ''})" if n_flagged > 1 else ""
    return (f"warning: coupling error of {name} up to {worst['max']:.3g}{' ' + unit if unit else ''} at "
            f"t = {worst['t_max']:.6g} s, {100 * worst['relative']:.3g} % of its rms (threshold "
            f"{100 * c['threshold']:g} %){more}: try --step {c['suggested_step']:g}")


def check_result_folder(out_dir: str | os.PathLike, option: str = "") -> Path:
    """The folder a result set replaces, resolved (a symlink's target), after checking that it is
    a folder holding nothing but a result set (it is replaced whole, so nothing else may be lost).
    RockisoError otherwise, naming ``option`` (e.g. "--out DIR")."""
    out_dir = Path(out_dir)
    what = option or str(out_dir)
    resolved = out_dir.resolve()
    if resolved.exists():
        if not resolved.is_dir():
            raise RockisoError(f"{what}: exists and is not a folder")
        others = sorted(p.name for p in resolved.iterdir() if p.name not in RESULT_FILES)
        if others:
            shown = ", ".join(others[:5]) + (", ..." if len(others) > 5 else "")
            raise RockisoError(f"{what}: the folder holds other files than a result set ({shown}); a run "
                               f"replaces the whole folder: choose a new or a results folder")
        if resolved == Path(resolved.anchor):
            raise RockisoError(f"{what}: cannot replace the root folder")
    return resolved


def write_outputs(results: Results | ResultsFile, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write results.csv, summary.json and plot.png as ``out_dir``: into a staging folder beside it,
    swapped in whole at the end (rockiso.files.swap_in), so ``out_dir`` holds the complete old set
    or the complete new one. ``out_dir`` must hold nothing but a previous result set
    (:func:`check_result_folder`)."""
    given = Path(out_dir)
    out_dir = check_result_folder(out_dir)
    staging = staging_folder(out_dir)
    try:
        if isinstance(results, ResultsFile):
            shutil.copyfile(results.path, staging / "results.csv")
        else:
            results._write_csv_into(staging / "results.csv")
        fill_staging(results, staging)
        swap_in(staging, out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        release_temp(staging)
        raise
    return {name: given / name for name in RESULT_FILES}


def fill_staging(results: Results | ResultsFile, staging: Path) -> None:
    """summary.json and plot.png into ``staging`` (beside its results.csv), synced to disk."""
    for name, data in (("summary.json", results.summary_json()), ("plot.png", results.plot_png())):
        with open(staging / name, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
