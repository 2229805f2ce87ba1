"""Progress of a batch: recordings done, failed, rate and ETA.

On a terminal one line is redrawn in place (a bar); otherwise (logs, CI, pipes) plain lines
are printed, at most one every ``interval`` seconds, plus one line per failure and a final
line.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _hms(s: float) -> str:
    if s != s or s == float("inf"):
        return "--:--"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m:02d}:{sec:02d}"


class Progress:
    """Counts and shows the progress of ``total`` recordings (``skipped`` already done)."""

    def __init__(self, total: int, *, skipped: int = 0, stream: TextIO | None = None,
                 enabled: bool = True, tty: bool | None = None, interval: float = 2.0,
                 width: int = 28) -> None:
        self.total, self.skipped = total, skipped
        self.done = self.failed = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.interval, self.width = interval, width
        self.t0 = time.monotonic()
        self._last = -1e9

    @property
    def todo(self) -> int:
        """Recordings this run has to process."""
        return self.total - self.skipped

    def line(self) -> str:
        """The status text."""
        el = time.monotonic() - self.t0
        rate = self.done / el if el > 0 else 0.0
        left = self.todo - self.done
        eta = left / rate if rate > 0 else float("inf")
        n = self.skipped + self.done
        frac = n / self.total if self.total else 1.0
        fill = int(round(frac * self.width))
        bar = "#" * fill + "." * (self.width - fill)
        skip = f", {self.skipped} skipped" if self.skipped else ""
        return (f"[{bar}] {n}/{self.total} done, {self.failed} failed{skip}, "
                f"{rate:.2f} rec/s, elapsed {_hms(el)}, ETA {_hms(eta if left else 0.0)}")

    def start(self) -> None:
        """Show the initial state."""
        self._show(force=True)

    def update(self, ok: bool, name: str = "", error: str | None = None) -> None:
        """One recording finished."""
        self.done += 1
        if not ok:
            self.failed += 1
            if self.enabled:
                if self.tty:
                    self.stream.write("\r\x1b[2K")
                self.stream.write(f"failed: {name}: {error}\n")
        self._show(force=self.done == self.todo)

    def _show(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            self.stream.write("\r\x1b[2K" + self.line())
            if self.done == self.todo:
                self.stream.write("\n")
        elif force or now - self._last >= self.interval:
            self.stream.write(self.line() + "\n")
            self._last = now
        self.stream.flush()

    def close(self) -> None:
        """End the line on a terminal."""
        if self.enabled and self.tty and self.done != self.todo:
            self.stream.write("\n")
            self.stream.flush()
