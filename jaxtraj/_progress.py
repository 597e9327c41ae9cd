"""Progress of long work (``study``, ``levels``): completed of total, failures and the time left.

On a terminal it is a tqdm bar on standard error; otherwise (a log file, CI) one plain line per
finished step, so that a log reads top to bottom without carriage returns.
"""

from __future__ import annotations

import sys
import time
from typing import IO

__all__ = ["Progress", "format_duration", "time_left"]


def format_duration(seconds: float) -> str:
    """``seconds`` as ``h:mm:ss`` (or ``m:ss`` under an hour)."""
    s = max(int(round(seconds)), 0)
    h, m, s = s // 3600, (s % 3600) // 60, s % 60
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def time_left(elapsed_s: float, done: int, left: int) -> float:
    """Seconds for ``left`` more steps at the mean pace of ``done`` steps in ``elapsed_s``
    (``inf`` before the first)."""
    return elapsed_s / done * left if done else float("inf")


class Progress:
    """``total`` steps, ``initial`` of them done before (a resumed study); :meth:`step` after each."""

    def __init__(self, total: int, *, desc: str, unit: str, initial: int = 0, failures: int = 0,
                 stream: IO[str] | None = None) -> None:  # fmt: skip
        self.total, self.done, self.failures = total, initial, failures
        self.desc, self.unit = desc, unit
        self.stream = sys.stderr if stream is None else stream
        self.started, self.initial = time.perf_counter(), initial
        self.bar = None
        if self.stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit=unit, desc=desc, file=self.stream, smoothing=0.1)
            self.bar.set_postfix(failures=failures, refresh=False)

    def eta_s(self) -> float:
        """Seconds left at the mean pace of the steps done here (``inf`` before the first)."""
        return time_left(time.perf_counter() - self.started, self.done - self.initial, self.total - self.done)

    def step(self, *, failed: bool = False, label: str = "") -> None:
        """One step done (``failed``: it did not succeed); ``label`` names it on a plain line."""
        self.done += 1
        self.failures += int(failed)
        if self.bar is not None:
            self.bar.set_postfix(failures=self.failures, refresh=False)
            self.bar.update(1)
            return
        elapsed = format_duration(time.perf_counter() - self.started)
        print(f"{self.desc}: {self.done}/{self.total} {self.unit}s, {self.failures} failed, {elapsed} elapsed, "
              f"ETA {format_duration(self.eta_s())}" + (f" ({label})" if label else ""),
              file=self.stream, flush=True)  # fmt: skip

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
