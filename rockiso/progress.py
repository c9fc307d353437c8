"""The one progress bar of rockiso (runs count macro steps, sweeps count cases): on stderr, only when
stderr is a terminal, at most ten redraws a second."""
from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

__all__ = ["progress_bar"]


def progress_bar(total: int, unit: str = "steps", stream: TextIO | None = None,
                 width: int = 30) -> Callable[[int], None] | None:
    """A callback ``show(done)`` drawing ``[####....]  42.0% (420/1000 steps)``, or None when the
    stream is not a terminal (a log file or a pipe gets no bar)."""
    out = stream or sys.stderr
    if not out.isatty() or total <= 0:
        return None
    last = [-1.0]

    def show(done: int) -> None:
        now = time.monotonic()
        if done < total and now - last[0] < 0.1:
            return
        last[0] = now
        frac = min(done / total, 1.0)
        filled = int(width * frac)
        out.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * frac:5.1f}% ({done}/{total} {unit})")
        if done >= total:
            out.write("\n")
        out.flush()
    return show
