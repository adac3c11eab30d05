"""A program's progress, written to a stream (no dependency): stamped lines and a bar.

``progress("text")`` writes ``[label   12.34 s] text``: the wall time since the ``Progress``
was made, one line an event (the demo's steps). For counted work, ``update(done)`` draws a
bar of ``total`` units: on a terminal it rewrites one line with ``\\r`` (percentage, bar,
elapsed time, ETA); otherwise (a log file, a pipe, CI) it writes a few plain lines, one per
quarter.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress on ``stream`` (default stderr): ``progress(text)`` for a stamped line; with a
    ``total``, ``update(done)`` then ``close()`` for a bar.

    Also a context manager: ``with Progress(n, "grid") as bar: ... bar.update(k)``.
    """

    def __init__(self, total: int | None = None, label: str = "", *, stream=None, width: int = 30,
                 min_interval: float = 0.1):
        if total is not None and total < 0:
            raise ValueError(f"total: must be >= 0, got {total!r}")
        self.total = None if total is None else int(total)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self.min_interval = min_interval
        isatty = getattr(self.stream, "isatty", None)
        self.interactive = bool(isatty and isatty())
        self._start = time.perf_counter()
        self._last_draw = -float("inf")
        self._next_quarter = 0  # non-interactive: next quarter (0..4) to report
        self._bar_open = False  # interactive: the bar's line is on screen, not ended
        self.done = 0
        self._closed = False

    @property
    def elapsed(self) -> float:
        """Wall time [s] since this Progress was made."""
        return time.perf_counter() - self._start

    def __call__(self, text: str) -> None:
        """One line, ``[label elapsed s] text`` (an open bar line is ended first, then redrawn)."""
        prefix = f"{self.label} " if self.label else ""
        self.stream.write(("\n" if self._bar_open else "") + f"[{prefix}{self.elapsed:7.2f} s] {text}\n")
        self.stream.flush()
        self._bar_open = False
        self._last_draw = -float("inf")

    def _line(self) -> str:
        frac = 1.0 if self.total == 0 else min(1.0, self.done / self.total)
        elapsed = self.elapsed
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        eta_text = "?" if eta != eta else f"{eta:.1f} s"
        prefix = f"{self.label}: " if self.label else ""
        return f"{prefix}{100 * frac:5.1f}% [{bar}] {self.done}/{self.total} elapsed {elapsed:.1f} s ETA {eta_text}"

    def update(self, done: int) -> None:
        """Set the number of units done so far (monotone)."""
        if self.total is None:
            raise ValueError("update: this Progress has no total (it writes stamped lines only)")
        self.done = int(done)
        if self.interactive:
            now = time.perf_counter()
            if now - self._last_draw >= self.min_interval or self.done >= self.total:
                self.stream.write("\r" + self._line())
                self.stream.flush()
                self._last_draw = now
                self._bar_open = True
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
        if self.interactive and self.total is not None:
            self.stream.write("\r" + self._line() + "\n")
            self.stream.flush()
            self._bar_open = False

    def __enter__(self) -> "Progress":
        if self.total is not None:
            self.update(0)
        return self

    def __exit__(self, *exc) -> None:
        self.close()
