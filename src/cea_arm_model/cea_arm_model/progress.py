"""A tiny text progress bar for long sweeps, written to stderr (no dependency).

On a terminal it rewrites one line with ``\\r`` (percentage, bar, elapsed time, ETA);
otherwise (a log file, a pipe, CI) it writes a few plain lines, one per quarter.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress of ``total`` work units; call ``update(done)`` then ``close()``.

    Also a context manager: ``with Progress(n, "grid") as bar: ... bar.update(k)``.
    """

    def __init__(self, total: int, label: str = "", *, stream=None, width: int = 30, min_interval: float = 0.1):
        if total < 0:
            raise ValueError(f"total: must be >= 0, got {total!r}")
        self.total = int(total)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.min_interval = min_interval
        isatty = getattr(self.stream, "isatty", None)
        self.interactive = bool(isatty and isatty())
        self._start = time.perf_counter()
        self._last_draw = -float("inf")
        self._next_quarter = 0  # non-interactive: next quarter (0..4) to report
        self.done = 0
        self._closed = False

    def _line(self) -> str:
        frac = 1.0 if self.total == 0 else min(1.0, self.done / self.total)
        elapsed = time.perf_counter() - self._start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        eta_text = "?" if eta != eta else f"{eta:.1f} s"
        prefix = f"{self.label}: " if self.label else ""
        return f"{prefix}{100 * frac:5.1f}% [{bar}] {self.done}/{self.total} elapsed {elapsed:.1f} s ETA {eta_text}"

    def update(self, done: int) -> None:
        """Set the number of units done so far (monotone)."""
        self.done = int(done)
        if self.interactive:
            now = time.perf_counter()
            if now - self._last_draw >= self.min_interval or self.done >= self.total:
                self.stream.write("\r" + self._line())
                self.stream.flush()
                self._last_draw = now
            return
        frac = 1.0 if self.total == 0 else self.done / self.total
        while self._next_quarter <= 4 and frac >= self._next_quarter / 4:
            self.stream.write(self._line() + "\n")
            self.stream.flush()
            self._next_quarter += 1

    def close(self) -> None:
        """Draw the final state and end the line."""
        if self._closed:
            return
        self._closed = True
        if self.interactive:
            self.stream.write("\r" + self._line() + "\n")
            self.stream.flush()

    def __enter__(self) -> "Progress":
        self.update(0)
        return self

    def __exit__(self, *exc) -> None:
        self.close()
